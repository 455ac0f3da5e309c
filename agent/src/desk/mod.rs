//! Desk runs: the agent on a simulated HAL with a simulated teacher, through
//! the same runtime as on the robot (feature `desk`).
//!
//! Layers, each importing only those below it: [`options`] (the flags, the
//! desk clock) and [`summary`] (the one summary builder), then one module
//! per world ([`cartpole`], [`car_racing`], [`duckie`]), then [`run`] here,
//! which dispatches to them.

pub mod alone;
pub mod car_racing;
pub mod cartpole;
pub mod duckie;
pub mod options;
pub mod summary;

pub use options::{
    DeskClock, DeskOptions, LearnerMode, LearnerOverrides, RunOptions, TeacherOverrides, World,
    WorldOptions,
};
pub use summary::DeskResult;

/// Runs one desk session and writes the summary and policy files asked for.
pub fn run(opts: &DeskOptions) -> Result<DeskResult, String> {
    match opts.world.sim {
        World::CartPole => cartpole::run_cartpole(opts),
        World::CarRacing => car_racing::run_car_racing(opts),
        World::Duckie => duckie::run_duckie(opts),
    }
}

/// Every setting of the run `opts` asks for, each one left to the preset
/// filled in with the preset's value: what `dcoach-robot --print-settings`
/// writes. Running the result gives the same run as `opts`.
pub fn resolved(opts: &DeskOptions) -> DeskOptions {
    use dcoach_sims::FeedbackSettings;
    let (cfg, fb) = match opts.world.sim {
        World::CartPole => (
            cartpole::cartpole_learner_config(opts),
            options::feedback_settings(opts, FeedbackSettings::CART_POLE),
        ),
        World::CarRacing => {
            let s = car_racing::Settings::of(opts);
            (s.learner, s.feedback)
        }
        World::Duckie => (
            duckie::learner_config(opts),
            options::feedback_settings(opts, FeedbackSettings::DUCKIE),
        ),
    };
    let a = opts.world.sim.action_dim();
    let mut o = opts.clone();
    o.learner.lr = Some(cfg.optimizer.lr);
    o.learner.optimizer = Some(cfg.optimizer.kind);
    o.learner.use_buffer = cfg.use_buffer;
    o.learner.error_magnitude = Some(cfg.error_magnitude);
    // 0 stands for the buffer type's whole capacity: name it.
    let type_k = match opts.world.sim {
        World::CartPole => crate::preset::cartpole::K,
        World::CarRacing => crate::preset::car_racing::K,
        World::Duckie => crate::duckie::K,
    } as u32;
    o.learner.buffer_capacity = Some(match cfg.buffer_capacity {
        0 => type_k,
        k => k.min(type_k),
    });
    o.learner.replay_interval = Some(cfg.buffer_update_interval);
    o.learner.single_step = Some(cfg.single_step);
    o.learner.average_ticks = Some(cfg.average_ticks);
    o.learner.label_low_slack = Some(cfg.label_low_slack[..a].to_vec());
    o.learner.mode = Some(if cfg.batch_delay == 0 {
        LearnerMode::Inline
    } else {
        LearnerMode::Offload
    });
    o.learner.batch_delay = (cfg.batch_delay > 0).then_some(cfg.batch_delay);
    o.teacher.alpha = Some(fb.alpha);
    o.teacher.tau = Some(fb.tau);
    o.teacher.p_err = fb.p_err;
    o.teacher.dead_zone = Some(fb.dead_zone[..a].to_vec());
    if opts.world.sim == World::CarRacing {
        let s = car_racing::Settings::of(opts);
        let t = s.teacher;
        o.teacher.lateral_accel = Some(t.a_lat);
        o.teacher.gas_gain = Some(t.gas_gain);
        o.teacher.horizon_max = Some(t.horizon_max);
        o.learner.twin_immediate_after = Some(cfg.twin_immediate_after);
        o.learner.heads = Some(cfg.heads);
        o.learner.turn_episodes = Some(cfg.turn_episodes);
        o.learner.mirror = Some(s.mirror);
        o.learner.motion = Some(s.motion);
        o.world.teaching_tracks = Some(s.teaching_tracks);
    }
    o
}

#[cfg(test)]
mod tests {
    use super::*;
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

    #[test]
    fn resolving_twice_changes_nothing_and_keeps_what_was_given() {
        for sim in World::ALL {
            for refined in [false, true] {
                if refined && sim != World::CarRacing {
                    continue;
                }
                let o = DeskOptions {
                    world: WorldOptions {
                        sim,
                        refined,
                        ..Default::default()
                    },
                    learner: LearnerOverrides {
                        lr: Some(0.0007),
                        ..Default::default()
                    },
                    ..DeskOptions::default()
                };
                let r = resolved(&o);
                assert_eq!(r.learner.lr, Some(0.0007));
                let again = resolved(&r);
                assert_eq!(
                    format!("{again:?}"),
                    format!("{r:?}"),
                    "{sim} refined {refined}"
                );
                assert!(r.learner.buffer_capacity.is_some() && r.teacher.alpha.is_some());
                assert_eq!(r.learner.heads.is_some(), sim == World::CarRacing);
            }
        }
    }
}
