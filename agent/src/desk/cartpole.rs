//! The Cart-Pole desk run: the paper's continuous Cart-Pole, its privileged
//! teacher in the paper's feedback model, through the runtime.

use super::options::*;
use super::summary::*;
use crate::console::with_printer;
use crate::files::params_sha256;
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

/// Returns of the deployed policy without teacher over `episodes` episodes
/// from random starts, on a world seeded apart from training.
pub fn evaluate(
    learner: &mut cartpole::Learner,
    params: CartPoleParams,
    seed: u64,
    episodes: u32,
) -> Vec<f64> {
    let mut world = CartPole::new(params, seed ^ 0xE7A1_0000_0000_0000);
    let mut returns = Vec::with_capacity(episodes as usize);
    for _ in 0..episodes {
        world.reset();
        let mut ret = 0.0;
        loop {
            let mut a = [0.0f32; 1];
            learner.act_deployed(&world.observation(), &mut a);
            let out = world.step(a[0]);
            ret += out.reward;
            if out.end.is_some() {
                break;
            }
        }
        returns.push(ret);
    }
    returns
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
    let plan = super::alone::schedule(opts, rate);
    let scores = super::alone::Report {
        print: opts.run.print_episodes,
        inbox: dsess.opts.log_dir.is_some().then(Default::default),
    };
    dsess.opts.inbox = scores.inbox.clone();
    let (report, session_stats, given, wrong, curve) = std::thread::scope(|scope| {
        let learner = &mut learner;
        let start_ref = &start;
        let (dsess, scores) = (&dsess, &scores);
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
                let seed = opts.run.seed;
                let (session, curve) = super::alone::with_scorer(
                    plan,
                    learner,
                    start_ref.tick,
                    rate,
                    dsess.opts.wait_when_full,
                    super::alone::Metric::Return,
                    scores,
                    |l, k| Ok(evaluate(l, params, seed, k)),
                    |learner, scorer| {
                        with_printer(
                            opts.run.print_episodes,
                            super::alone::Metric::Return,
                            |sink| {
                                crate::session::run_session(
                                    learner, &mut hal, &run_cfg, dsess, "cartpole", record,
                                    start_ref, sink, scorer,
                                )
                            },
                        )
                    },
                );
                let (r, st) = session?;
                let fb = &hal.input.feedback;
                Ok::<_, String>((r, st, fb.given, fb.wrong, curve))
            })
            .map_err(|e| format!("cannot start the control thread: {e}"))?;
        handle
            .join()
            .map_err(|_| "the control thread panicked (motors were stopped)".to_string())?
    })?;

    // The final policy, without teacher, from fresh random starts.
    let final_returns = evaluate(
        &mut learner,
        params,
        opts.run.seed,
        opts.world.eval_episodes,
    );
    let sha = params_sha256(learner.policy.params());
    let policy = || {
        let shape = cartpole::shape();
        let mut buf = vec![0u8; shape.file_len(cartpole::Policy::PARAMS)];
        let n = model::write_model(&shape, learner.deployed().params(), &mut buf)
            .map_err(|e| e.to_string())?;
        buf.truncate(n);
        Ok(buf)
    };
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
        alone: super::alone::summary_json(&curve, plan, super::alone::Metric::Return),
    });
    Ok(super::summary::finish(
        opts,
        policy,
        summary,
        report,
        final_returns,
        sha,
        &session_stats,
    ))
}
