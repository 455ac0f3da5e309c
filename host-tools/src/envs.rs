//! World and driver names shared by the simulation subcommands.

/// Simulated worlds.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Env {
    /// Gymnasium CarRacing-v3 re-implemented (sims::car_racing).
    CarRacing,
}

/// Who drives.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Driver {
    /// The privileged path follower (pure pursuit on the centreline).
    Teacher,
    /// No input at all (zero action).
    Zero,
}
