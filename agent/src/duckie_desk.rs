//! Duckie Racing on a desk: the Duckie simulator's camera through the gray
//! preprocessing and the frozen encoder, the 256-300-300-2 head, the
//! lane-following teacher with the paper's feedback model, and the robot's
//! own actuator code (kinematics → wheels), through the same runtime as on
//! the robot (feature `desk`).

use crate::desk::{self, DeskOptions, DeskResult};
use crate::duckie as preset;
pub use crate::duckie_features::{policy_bytes, Features, GrayObserver};
use crate::encoder::{EncoderWeights, LATENT};
use crate::mapping::FeedbackMapping;
use crate::optim::OptimizerKind;
use crate::runtime::{Hal, Observer, RunConfig, RunReport, TickSink};
use dcoach_hw::{Clock, Kinematics};
use dcoach_sims::duckie::{
    self, DuckieCamera, DuckieConfig, DuckieMonitor, DuckieTask, DuckieTeacher, DuckieWorld,
    LAYOUTS,
};
use dcoach_sims::{FeedbackSettings, SimClock};
use serde_json::{json, Value};
use std::cell::RefCell;

/// The encoder the repository ships, trained on Duckie simulator frames
/// (`dcoach explore --sim duckie` + `dcoach train-encoder`).
pub const SHIPPED_ENCODER: &str = "models/encoder-duckie.dcm";

/// The Duckie learner settings for these options (lr 0.001 unless `--lr`).
pub fn learner_config(opts: &DeskOptions) -> crate::learner::LearnerConfig {
    let mut cfg = preset::config();
    cfg.use_buffer = opts.use_buffer;
    if opts.adam {
        cfg.optimizer.kind = OptimizerKind::Adam;
    }
    if let Some(lr) = opts.lr {
        cfg.optimizer.lr = lr;
    }
    cfg
}

/// The world settings of a desk run.
pub fn world_config(opts: &DeskOptions) -> DuckieConfig {
    DuckieConfig {
        task: opts.task,
        track: opts.track,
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
    crate::model::read_model(
        SHIPPED_ENCODER_BYTES,
        &EncoderWeights::shape(),
        w.params_mut(),
    )
    .map_err(|e| format!("the built-in {SHIPPED_ENCODER}: {e}"))?;
    Ok(w)
}

/// The features a run uses and their name for the summary: `--encoder FILE`
/// (or `pooled`, the fixed stand-in), else the shipped encoder.
pub fn features_for(opts: &DeskOptions) -> Result<(Features, String), String> {
    if let Some(p) = &opts.encoder {
        return Ok((Features::load(p)?, p.display().to_string()));
    }
    let w = shipped_encoder()?;
    Ok((
        Features::Encoder(Box::new(crate::encoder::Encoder::new(w))),
        format!("{SHIPPED_ENCODER} (built in)"),
    ))
}

/// The session parts a Duckie run hands to [`crate::session::run_session`].
pub type SessionArgs<'s> = (
    &'s crate::session::DeskSession,
    &'s crate::session::StartPoint,
    &'s Value,
);

/// One Duckie session through the runtime on `clock` (checkpoints, log and
/// stop flag from `session`); returns the report, the session's counters and
/// the teacher's counts of corrections given and wrong.
#[allow(clippy::too_many_arguments)]
pub fn duckie_session<CK: Clock>(
    learner: &mut preset::Learner,
    world: &RefCell<DuckieWorld>,
    features: Features,
    kinematics: Kinematics,
    teacher: DuckieTeacher<'_>,
    clock: CK,
    run_cfg: &RunConfig,
    sink: &mut dyn TickSink,
    session: SessionArgs<'_>,
) -> Result<(RunReport, crate::session::SessionStats, u64, u64), String> {
    let mut hal = Hal {
        observer: GrayObserver::new(DuckieCamera::new(world), features)?,
        actuator: duckie::actuator(world, kinematics),
        input: teacher,
        monitor: DuckieMonitor::new(world),
        clock,
    };
    let (sess, start, record) = session;
    let (r, st) = crate::session::run_session(
        learner,
        &mut hal,
        run_cfg,
        sess,
        "duckie",
        record.clone(),
        start,
        sink,
    )?;
    Ok((r, st, hal.input.feedback.given, hal.input.feedback.wrong))
}

/// Track fractions of the policy without teacher: `episodes` episodes
/// cycling through the layouts, on a world seeded apart from training.
pub fn evaluate(
    learner: &mut preset::Learner,
    features: &Features,
    cfg: DuckieConfig,
    seed: u64,
    episodes: u32,
) -> Result<Vec<f64>, String> {
    let world = RefCell::new(DuckieWorld::new(cfg, seed ^ 0xE7A1_D0C4_0000_0000));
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
            learner.act(&s, &mut a);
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
    let (features, enc_name) = features_for(opts)?;
    let enc_name = &enc_name;
    let rate = preset::RATE_HZ;
    let ticks = (opts.minutes * 60.0 * rate).round() as u64;
    let settings = FeedbackSettings {
        alpha: opts.alpha.unwrap_or(FeedbackSettings::DUCKIE.alpha),
        tau: opts.tau.unwrap_or(FeedbackSettings::DUCKIE.tau),
        p_err: opts.p_err,
    };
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
    dsess.opts.wait_when_full = !opts.realtime;
    let (learner, start, record, report, session_stats, given, wrong, rt) = std::thread::scope(
        |scope| {
            let features = features.clone();
            let dsess = &dsess;
            let handle = std::thread::Builder::new()
            .name("dcoach-tick".into())
            .stack_size(64 << 20)
            .spawn_scoped(scope, move || {
                let mut learner = Box::new(preset::Learner::new(lcfg, opts.seed));
                let start = crate::session::prepare(dsess, "duckie", &mut learner, opts.seed)?;
                let world_seed = crate::session::resumed_seed(opts.seed, start.tick);
                let record = json!({
                    "preset": "duckie",
                    "shape": [preset::S, preset::H1, preset::H2, preset::A, preset::K],
                    "seed": opts.seed,
                    "world_seed": world_seed,
                    "env": opts.sim.name(),
                    "task": opts.task.name(),
                    "rate_hz": rate,
                    "realtime": opts.realtime,
                    "learner_config": serde_json::to_value(*learner.config()).map_err(|e| e.to_string())?,
                    "feedback": {"alpha": settings.alpha, "tau": settings.tau, "p_err": settings.p_err},
                    "encoder": enc_name,
                    "target_ticks": ticks,
                    "arch": std::env::consts::ARCH,
                    "version": env!("CARGO_PKG_VERSION"),
                });
                let run_cfg = RunConfig {
                    max_ticks: Some(ticks.saturating_sub(start.tick)),
                    ..run_cfg
                };
                let world = RefCell::new(DuckieWorld::new(wcfg, world_seed));
                let mut teacher = DuckieTeacher::new(&world, kin, settings, world_seed);
                teacher.t = start.tick;
                let session = (dsess, &start, &record);
                // Real time: SCHED_FIFO and locked memory for this control thread, when permitted.
                let rt = opts.realtime.then(|| crate::rt::setup(50));
                if let Some(rt) = &rt {
                    eprintln!("dcoach-robot: control thread: {}", rt.describe());
                }
                let (report, st, given, wrong) = desk::with_printer(opts.print_episodes, |sink| {
                    if opts.realtime {
                        duckie_session(&mut learner, &world, features, kin, teacher, crate::clock::RealClock, &run_cfg, sink, session)
                    } else {
                        let mut clock = SimClock::new();
                        let _ = clock.now();
                        duckie_session(&mut learner, &world, features, kin, teacher, clock, &run_cfg, sink, session)
                    }
                })?;
                Ok::<_, String>((learner, start, record, report, st, given, wrong, rt))
            })
            .map_err(|e| format!("cannot start the control thread: {e}"))?;
            handle
                .join()
                .map_err(|_| "the control thread panicked (motors were stopped)".to_string())?
        },
    )?;
    let mut learner = learner;
    let _ = &record;
    let eval_cfg = DuckieConfig {
        track: opts.track,
        ..wcfg
    };
    let final_fracs = std::thread::scope(|scope| {
        std::thread::Builder::new()
            .stack_size(64 << 20)
            .spawn_scoped(scope, || {
                evaluate(
                    &mut learner,
                    &features,
                    eval_cfg,
                    opts.seed,
                    opts.eval_episodes,
                )
            })
            .map_err(|e| e.to_string())?
            .join()
            .map_err(|_| "evaluation panicked".to_string())?
    })?;
    let final_returns: Vec<f64> = final_fracs.iter().map(|f| 100.0 * f).collect();
    let sha = desk::params_sha256(learner.policy.params());
    if let Some(path) = &opts.save {
        let bytes = policy_bytes(features.weights(), &learner)?;
        desk::write_atomic(path, &bytes).map_err(|e| format!("--save {}: {e}", path.display()))?;
    }
    let mean = |v: &[f64]| {
        if v.is_empty() {
            0.0
        } else {
            v.iter().sum::<f64>() / v.len() as f64
        }
    };
    let episodes: Vec<Value> = report
        .episodes
        .iter()
        .map(|e| {
            json!({
                "return": e.ret,
                "steps": e.steps,
                "corrections": e.corrections,
                "end_minute": e.end_minute,
                "end": desk::end_name(e.end),
                "track_fraction": e.progress.max(0.0),
            })
        })
        .collect();
    let summary = json!({
        "env": opts.sim.name(),
        "task": opts.task.name(),
        "track": opts.track.map(|t| LAYOUTS[t % LAYOUTS.len()].0).unwrap_or("all"),
        "seed": opts.seed,
        "steps": report.ticks,
        "sim_minutes": report.run_seconds / 60.0,
        "realtime": opts.realtime,
        "rate_hz": rate,
        "config": {
            "optimizer": format!("{:?}", lcfg.optimizer.kind),
            "lr": lcfg.optimizer.lr,
            "buffer_capacity": preset::K,
            "batch_size": lcfg.batch_size,
            "buffer_update_interval": lcfg.buffer_update_interval,
            "min_replay": lcfg.min_replay,
            "error_magnitude": lcfg.error_magnitude,
            "use_buffer": lcfg.use_buffer,
            "alpha": settings.alpha,
            "tau": settings.tau,
            "p_err": settings.p_err,
            "encoder": enc_name,
        },
        "episodes": episodes,
        "corrections": learner.stats.corrections,
        "corrections_wrong": wrong,
        "feedback_given": given,
        "updates": {"single": learner.stats.single_updates, "batch": learner.stats.batch_updates},
        "tick_work_us": desk::stats_us(&report.work),
        "wake_lateness_us": desk::stats_us(&report.lateness),
        "deadline_overruns": report.deadline_overruns,
        "sense_failures": report.sense_failures,
        "allocations_during_ticks": report.allocations_during_ticks,
        "frees_during_ticks": report.frees_during_ticks,
        "allocation_counting": report.allocation_counting,
        "final_policy_returns": final_returns,
        "final_policy_mean": mean(&final_returns),
        "final_track_fraction": final_fracs,
        "final_track_fraction_mean": mean(&final_fracs),
        "realtime_setup": rt.map(|r| r.describe()),
        "session": crate::session::summary_json(&start, &session_stats, report.ticks, &report.stop),
        "weights_sha256": sha,
    });
    if let Some(path) = &opts.summary {
        let text = serde_json::to_string_pretty(&summary).map_err(|e| e.to_string())?;
        desk::write_atomic(path, text.as_bytes())
            .map_err(|e| format!("--summary {}: {e}", path.display()))?;
    }
    Ok(DeskResult {
        summary,
        report,
        final_returns,
        weights_sha256: sha,
    })
}

/// The task names `--task` accepts.
pub fn parse_task(s: &str) -> Result<DuckieTask, String> {
    DuckieTask::parse(s)
}
