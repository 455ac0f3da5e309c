//! Desk runs: the agent on a simulated HAL with a simulated teacher, through
//! the same runtime as on the robot (feature `desk`).
//!
//! Layers, each importing only those below it: [`options`] (the flags, the
//! desk clock) and [`summary`] (the one summary builder), then one module
//! per world ([`cartpole`], [`car_racing`], [`duckie`]), then [`run`] here,
//! which dispatches to them.

pub mod car_racing;
pub mod cartpole;
pub mod duckie;
pub mod options;
pub mod summary;

pub use options::{DeskClock, DeskOptions, LearnerMode, SimKind};
pub use summary::DeskResult;

/// Runs one desk session and writes the summary and policy files asked for.
pub fn run(opts: &DeskOptions) -> Result<DeskResult, String> {
    match opts.sim {
        SimKind::CartPole => cartpole::run_cartpole(opts),
        SimKind::CarRacing => car_racing::run_car_racing(opts),
        SimKind::Duckie => duckie::run_duckie(opts),
    }
}
