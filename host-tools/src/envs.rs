//! World and driver names shared by the simulation subcommands.

use dcoach_sims::World;

/// Refuses a world other than Car Racing for `command`, which drives
/// Car Racing only (Cart-Pole and Duckie policies are scored by
/// `dcoach-robot --sim WORLD --eval-episodes N`).
pub fn car_racing_only(env: World, command: &str) -> Result<(), String> {
    if env == World::CarRacing {
        return Ok(());
    }
    Err(format!(
        "--env {env}: `dcoach {command}` drives car-racing only; use --env car-racing"
    ))
}

/// Who drives.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Driver {
    /// The privileged path follower (pure pursuit on the centreline).
    Teacher,
    /// No input at all (zero action).
    Zero,
}
