//! Duckie Racing on a desk: the Duckie simulator's camera through the gray
//! preprocessing and the frozen encoder, the 256-300-300-2 head, the
//! lane-following teacher with the paper's feedback model, and the robot's
//! own actuator code (kinematics → wheels), through the same runtime as on
//! the robot (feature `desk`).

use super::alone;
use super::options::{self, DeskOptions};
use super::summary::{self, DeskResult};
use crate::duckie as preset;
use crate::encoder::{EncoderWeights, LATENT};
pub use crate::gray_observer::{policy_bytes, Features, GrayObserver};
use crate::mapping::FeedbackMapping;
use crate::runtime::{Hal, Observer, RunConfig};
use dcoach_hw::Kinematics;
use dcoach_sims::duckie::{
    self, DuckieCamera, DuckieConfig, DuckieMonitor, DuckieTask, DuckieTeacher, DuckieWorld,
    LAYOUTS,
};
use dcoach_sims::FeedbackSettings;
use serde_json::json;
use std::cell::RefCell;

/// The encoder the repository ships, trained on Duckie simulator frames
/// (`dcoach explore --sim duckie` + `dcoach train-encoder`).
pub const SHIPPED_ENCODER: &str = "models/encoder-duckie.dcm";

/// The Duckie learner settings for these options (lr 0.001 unless `--lr`).
pub fn learner_config(opts: &DeskOptions) -> crate::learner::LearnerConfig {
    let mut cfg = preset::config();
    options::apply_learner_flags(&mut cfg, opts);
    cfg
}

/// The world settings of a desk run.
pub fn world_config(opts: &DeskOptions) -> DuckieConfig {
    DuckieConfig {
        task: opts.world.task,
        track: opts.world.track,
        ..DuckieConfig::default()
    }
}

/// The shipped encoder's bytes, built into the binary (6.5 KB; trained on
/// 6000 Duckie simulator frames of the exploring driver, seed 0: see
/// `models/README.md`).
pub const SHIPPED_ENCODER_BYTES: &[u8] = include_bytes!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../models/encoder-duckie.dcm"
));

/// The shipped encoder's weights.
pub fn shipped_encoder() -> Result<EncoderWeights, String> {
    let mut w: EncoderWeights = bytemuck::Zeroable::zeroed();
    crate::rgb96_observer::check_trained_for(
        crate::model::read_encoder(
            SHIPPED_ENCODER_BYTES,
            &EncoderWeights::shape(),
            w.params_mut(),
        ),
        crate::model::TrainedFor::Duckie,
    )
    .map_err(|e| format!("the built-in {SHIPPED_ENCODER}: {e}"))?;
    Ok(w)
}

/// The features a run uses and their name for the summary: `--encoder FILE`
/// (or `pooled`, the fixed stand-in), else the shipped encoder.
pub fn features_for(opts: &DeskOptions) -> Result<(Features, String), String> {
    if let Some(p) = &opts.world.encoder {
        return Ok((Features::load(p)?, p.display().to_string()));
    }
    let w = shipped_encoder()?;
    Ok((
        Features::Encoder(Box::new(crate::encoder::Encoder::new(w))),
        format!("{SHIPPED_ENCODER} (built in)"),
    ))
}

/// The world [`evaluate`] scores run `seed`'s policy on: seeded apart from
/// training, its episode `k` on layout `k % 3` when `cfg.track` is `None`
/// (`set_track(k)` then draws the start).
pub fn scoring_world(cfg: DuckieConfig, seed: u64) -> DuckieWorld {
    DuckieWorld::new(cfg, seed ^ 0xE7A1_D0C4_0000_0000)
}

/// Track fractions of the deployed policy (what `--save` writes and the
/// robot drives; with `--average-ticks` the weight average) without
/// teacher: `episodes` episodes cycling through the layouts, on a world
/// seeded apart from training.
pub fn evaluate(
    learner: &mut preset::Learner,
    features: &Features,
    cfg: DuckieConfig,
    seed: u64,
    episodes: u32,
) -> Result<Vec<f64>, String> {
    let world = RefCell::new(scoring_world(cfg, seed));
    let kin = Kinematics::DUCKIETOWN_DEFAULT;
    let mut obs = GrayObserver::new(DuckieCamera::new(&world), features.clone())?;
    let mut act = duckie::actuator(&world, kin);
    let mut s = [0.0f32; LATENT];
    let mut a = [0.0f32; preset::A];
    let mut out = Vec::with_capacity(episodes as usize);
    for k in 0..episodes {
        if cfg.track.is_none() {
            world.borrow_mut().set_track(k as usize % LAYOUTS.len());
        } else {
            world.borrow_mut().reset();
        }
        loop {
            obs.observe(&mut s).map_err(|e| format!("{e:?}"))?;
            learner.act_deployed(&s, &mut a);
            dcoach_hw::Actuator::command(&mut act, &a).ok();
            let last = world.borrow().last;
            if last.end.is_some() {
                out.push(last.progress);
                break;
            }
        }
    }
    Ok(out)
}

/// Runs one Duckie desk session (`--sim duckie`).
pub fn run_duckie(opts: &DeskOptions) -> Result<DeskResult, String> {
    options::check_buffer_capacity(opts, preset::K, "duckie")?;
    let (features, enc_name) = features_for(opts)?;
    let enc_name = &enc_name;
    let rate = dcoach_sims::World::Duckie.tick_rate_hz();
    let ticks = (opts.run.minutes * 60.0 * rate).round() as u64;
    let settings = options::feedback_settings(opts, FeedbackSettings::DUCKIE);
    let lcfg = learner_config(opts);
    let wcfg = world_config(opts);
    let kin = Kinematics::DUCKIETOWN_DEFAULT;
    let run_cfg = RunConfig {
        rate_hz: rate,
        max_ticks: Some(ticks),
        mapping: FeedbackMapping::decoupled(preset::A),
        learning: true,
        episode_capacity: ticks as usize + 1,
    };
    // Simulated time has no deadline: wait for the I/O thread rather than drop.
    let mut dsess = opts.session.clone();
    dsess.opts.wait_when_full = !opts.world.realtime;
    let plan = alone::schedule(opts, rate);
    let scores = alone::Report {
        print: opts.run.print_episodes,
        inbox: dsess.opts.log_dir.is_some().then(Default::default),
    };
    dsess.opts.inbox = scores.inbox.clone();
    let eval_cfg = DuckieConfig {
        track: opts.world.track,
        ..wcfg
    };
    let (learner, start, report, session_stats, given, wrong, rt, curve) =
        std::thread::scope(|scope| {
            let features = features.clone();
            let dsess = &dsess;
            let scores = &scores;
            let score_features = features.clone();
            let handle = std::thread::Builder::new()
                .name("dcoach-tick".into())
                .stack_size(64 << 20)
                .spawn_scoped(scope, move || {
                    let mut learner = Box::new(preset::Learner::new(lcfg, opts.run.seed));
                    let start =
                        crate::session::prepare(dsess, "duckie", &mut learner, opts.run.seed)?;
                    let world_seed = crate::session::resumed_seed(opts.run.seed, start.tick);
                    let mut record = options::start_record(
                        "duckie",
                        [preset::S, preset::H1, preset::H2, preset::A, preset::K],
                        opts,
                        world_seed,
                        rate,
                        learner.config(),
                        &settings,
                        ticks,
                    )?;
                    record["task"] = json!(opts.world.task.name());
                    record["encoder"] = json!(enc_name);
                    let run_cfg = RunConfig {
                        max_ticks: Some(ticks.saturating_sub(start.tick)),
                        ..run_cfg
                    };
                    let world = RefCell::new(DuckieWorld::new(wcfg, world_seed));
                    let mut teacher = DuckieTeacher::new(&world, kin, settings, world_seed);
                    teacher.t = start.tick;
                    // Real time: SCHED_FIFO and locked memory for this control thread, when permitted.
                    let rt = opts.world.realtime.then(|| crate::rt::setup(50));
                    if let Some(rt) = &rt {
                        eprintln!("dcoach-robot: control thread: {}", rt.describe());
                    }
                    let mut hal = Hal {
                        observer: GrayObserver::new(DuckieCamera::new(&world), features)?,
                        actuator: duckie::actuator(&world, kin),
                        input: teacher,
                        monitor: DuckieMonitor::new(&world),
                        clock: options::DeskClock::new(opts.world.realtime),
                    };
                    let score = |l: &mut preset::Learner, k: u32| {
                        evaluate(l, &score_features, eval_cfg, opts.run.seed, k)
                            .map(|v| v.iter().map(|f| 100.0 * f).collect())
                    };
                    let (session, curve) = alone::with_scorer(
                        plan,
                        &mut learner,
                        start.tick,
                        rate,
                        dsess.opts.wait_when_full,
                        alone::Metric::TrackPercent,
                        scores,
                        score,
                        |learner, scorer| {
                            crate::console::with_printer(
                                opts.run.print_episodes,
                                alone::Metric::TrackPercent,
                                |sink| {
                                    crate::session::run_session(
                                        learner, &mut hal, &run_cfg, dsess, "duckie", record,
                                        &start, sink, scorer,
                                    )
                                },
                            )
                        },
                    );
                    let (report, st) = session?;
                    let (given, wrong) = (hal.input.feedback.given, hal.input.feedback.wrong);
                    Ok::<_, String>((learner, start, report, st, given, wrong, rt, curve))
                })
                .map_err(|e| format!("cannot start the control thread: {e}"))?;
            handle
                .join()
                .map_err(|_| "the control thread panicked (motors were stopped)".to_string())?
        })?;
    let mut learner = learner;
    let final_fracs = std::thread::scope(|scope| {
        std::thread::Builder::new()
            .stack_size(64 << 20)
            .spawn_scoped(scope, || {
                evaluate(
                    &mut learner,
                    &features,
                    eval_cfg,
                    opts.run.seed,
                    opts.world.eval_episodes,
                )
            })
            .map_err(|e| e.to_string())?
            .join()
            .map_err(|_| "evaluation panicked".to_string())?
    })?;
    let final_returns: Vec<f64> = final_fracs.iter().map(|f| 100.0 * f).collect();
    let sha = crate::files::params_sha256(learner.policy.params());
    let policy = || policy_bytes(features.weights(), &learner);
    let mut summary = summary::summary_json(&summary::SummaryParts {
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
        track_fraction: true,
        alone: alone::summary_json(&curve, plan, alone::Metric::TrackPercent),
    });
    summary["task"] = json!(opts.world.task.name());
    summary["track"] = json!(opts
        .world
        .track
        .map(|t| LAYOUTS[t % LAYOUTS.len()].0)
        .unwrap_or("all"));
    summary["config"]["encoder"] = json!(enc_name);
    summary["final_track_fraction"] = json!(final_fracs);
    summary["final_track_fraction_mean"] = json!(summary::mean(&final_fracs));
    summary["realtime_setup"] = json!(rt.map(|r| r.describe()));
    Ok(summary::finish(
        opts,
        policy,
        summary,
        report,
        final_returns,
        sha,
        &session_stats,
    ))
}

/// The task names `--task` accepts.
pub fn parse_task(s: &str) -> Result<DuckieTask, String> {
    DuckieTask::parse(s)
}
