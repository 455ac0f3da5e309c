//! The Cart-Pole desk run: the paper's continuous Cart-Pole, its privileged
//! teacher in the paper's feedback model, through the runtime.

use super::options::*;
use super::summary::*;
use crate::console::with_printer;
use crate::files::{params_sha256, write_atomic};
use crate::learner::LearnerConfig;
use crate::mapping::FeedbackMapping;
use crate::model;
use crate::preset::cartpole;
use crate::runtime::{Hal, RunConfig, StateObserver};
use dcoach_sims::cartpole::{
    CartPole, CartPoleActuator, CartPoleMonitor, CartPoleParams, CartPoleSensor, CartPoleTeacher,
};
use dcoach_sims::FeedbackSettings;
use std::cell::RefCell;

/// The Cart-Pole learner settings for these options.
pub fn cartpole_learner_config(opts: &DeskOptions) -> LearnerConfig {
    let mut cfg = cartpole::config();
    apply_learner_flags(&mut cfg, opts);
    cfg
}

/// Teaches Cart-Pole for `opts`, scores the policy alone, writes the files asked for.
pub fn run_cartpole(opts: &DeskOptions) -> Result<DeskResult, String> {
    check_buffer_capacity(opts, cartpole::K, "cartpole")?;
    let rate = dcoach_sims::World::CartPole.tick_rate_hz();
    let ticks = (opts.run.minutes * 60.0 * rate).round() as u64;
    let params = CartPoleParams::default();
    let settings = feedback_settings(opts, FeedbackSettings::CART_POLE);
    let lcfg = cartpole_learner_config(opts);
    let mut learner = Box::new(cartpole::Learner::new(lcfg, opts.run.seed));
    // Simulated time has no deadline: wait for the I/O thread rather than drop.
    let mut dsess = opts.session.clone();
    dsess.opts.wait_when_full = !opts.world.realtime;
    let start = crate::session::prepare(&dsess, "cartpole", &mut learner, opts.run.seed)?;
    let lcfg = *learner.config();
    let world_seed = crate::session::resumed_seed(opts.run.seed, start.tick);
    let record = start_record(
        "cartpole",
        [
            cartpole::S,
            cartpole::H1,
            cartpole::H2,
            cartpole::A,
            cartpole::K,
        ],
        opts,
        world_seed,
        rate,
        &lcfg,
        &settings,
        ticks,
    )?;
    let run_cfg = RunConfig {
        rate_hz: rate,
        max_ticks: Some(ticks.saturating_sub(start.tick)),
        mapping: FeedbackMapping::decoupled(cartpole::A),
        learning: true,
        episode_capacity: ticks as usize + 1,
    };
    let (report, session_stats, given, wrong) = std::thread::scope(|scope| {
        let learner = &mut learner;
        let start_ref = &start;
        let handle = std::thread::Builder::new()
            .name("dcoach-tick".into())
            .stack_size(64 << 20)
            .spawn_scoped(scope, move || {
                // The world lives on the control thread; the HAL handles borrow it.
                let world = RefCell::new(CartPole::new(params, world_seed));
                let teacher =
                    CartPoleTeacher::new(&world, settings, world_seed).starting_at(start_ref.tick);
                let mut hal = Hal {
                    observer: StateObserver(CartPoleSensor(&world)),
                    actuator: CartPoleActuator(&world),
                    input: teacher,
                    monitor: CartPoleMonitor(&world),
                    clock: DeskClock::new(opts.world.realtime),
                };
                let (r, st) = with_printer(opts.run.print_episodes, |sink| {
                    crate::session::run_session(
                        learner, &mut hal, &run_cfg, &dsess, "cartpole", record, start_ref, sink,
                    )
                })?;
                Ok::<_, String>((r, st, hal.input.feedback.given, hal.input.feedback.wrong))
            })
            .map_err(|e| format!("cannot start the control thread: {e}"))?;
        handle
            .join()
            .map_err(|_| "the control thread panicked (motors were stopped)".to_string())?
    })?;

    // The final policy, without teacher, from fresh random starts.
    let mut eval_world = CartPole::new(params, opts.run.seed ^ 0xE7A1_0000_0000_0000);
    let mut final_returns = Vec::with_capacity(opts.world.eval_episodes as usize);
    for _ in 0..opts.world.eval_episodes {
        eval_world.reset();
        let mut ret = 0.0;
        loop {
            let mut a = [0.0f32; 1];
            learner.act_deployed(&eval_world.observation(), &mut a);
            let out = eval_world.step(a[0]);
            ret += out.reward;
            if out.end.is_some() {
                break;
            }
        }
        final_returns.push(ret);
    }
    let sha = params_sha256(learner.policy.params());
    if let Some(path) = &opts.run.save {
        let shape = cartpole::shape();
        let mut buf = vec![0u8; shape.file_len(cartpole::Policy::PARAMS)];
        let n = model::write_model(&shape, learner.deployed().params(), &mut buf)
            .map_err(|e| e.to_string())?;
        write_atomic(path, &buf[..n]).map_err(|e| format!("--save {}: {e}", path.display()))?;
    }
    let summary = summary_json(&SummaryParts {
        opts,
        rate_hz: rate,
        learner: &lcfg,
        buffer_capacity: learner.buffer.capacity(),
        stats: &learner.stats,
        feedback: &settings,
        given,
        wrong,
        report: &report,
        final_returns: &final_returns,
        sha: &sha,
        start: &start,
        session: &session_stats,
        track_fraction: false,
    });
    write_summary(opts, &summary)?;
    Ok(DeskResult {
        summary,
        report,
        final_returns,
        weights_sha256: sha,
    })
}
