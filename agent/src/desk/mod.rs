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

pub use options::{DeskClock, DeskOptions, LearnerMode, World};
pub use summary::DeskResult;

/// Runs one desk session and writes the summary and policy files asked for.
pub fn run(opts: &DeskOptions) -> Result<DeskResult, String> {
    match opts.sim {
        World::CartPole => cartpole::run_cartpole(opts),
        World::CarRacing => car_racing::run_car_racing(opts),
        World::Duckie => duckie::run_duckie(opts),
    }
}

#[cfg(test)]
mod tests {
    use super::World;
    use crate::preset::{car_racing, cartpole};

    #[test]
    fn the_presets_fit_the_worlds_they_teach() {
        assert_eq!(World::CartPole.action_dim(), cartpole::A);
        assert_eq!(World::CarRacing.action_dim(), car_racing::A);
        assert_eq!(World::Duckie.action_dim(), crate::duckie::A);
        // The refined settings' twins join the immediate step after six
        // simulated minutes of Car Racing, counted in its control ticks.
        assert_eq!(
            car_racing::REFINED_TWIN_IMMEDIATE_AFTER,
            (6.0 * 60.0 * World::CarRacing.tick_rate_hz()) as u32
        );
    }
}
