//! Desk runs: the agent on a simulated HAL with a simulated teacher, through
//! the same runtime as on the robot (feature `desk`).

use crate::learner::LearnerConfig;
use crate::mapping::FeedbackMapping;
use crate::model;
use crate::preset::cartpole;
use crate::runtime::{
    EpisodeRecord, Hal, RunConfig, RunReport, StateObserver, TickSink, WorkStats,
};
use crate::session_log::end_name;
use dcoach_hw::Clock;
use dcoach_sims::cartpole::{
    CartPole, CartPoleActuator, CartPoleMonitor, CartPoleParams, CartPoleSensor, CartPoleTeacher,
};
use dcoach_sims::{FeedbackSettings, SimClock};
use serde_json::{json, Value};
use sha2::{Digest, Sha256};
use std::cell::RefCell;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};

/// Which simulated world.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SimKind {
    /// Continuous Cart-Pole.
    CartPole,
    /// Car Racing from pixels (needs an encoder).
    CarRacing,
    /// Duckie Racing: the lane simulator's camera (encoder shipped).
    Duckie,
}

impl SimKind {
    /// Parses a `--sim` value.
    pub fn parse(s: &str) -> Result<Self, String> {
        match s {
            "cartpole" | "cart-pole" => Ok(SimKind::CartPole),
            "car-racing" | "car_racing" | "carracing" => Ok(SimKind::CarRacing),
            "duckie" => Ok(SimKind::Duckie),
            other => Err(format!(
                "--sim: unknown world \"{other}\"; expected one of: cartpole, car-racing, duckie"
            )),
        }
    }
    /// Action dimensions of this world's policy.
    pub fn action_dim(self) -> usize {
        match self {
            SimKind::CartPole => crate::preset::cartpole::A,
            SimKind::CarRacing => crate::preset::car_racing::A,
            SimKind::Duckie => crate::duckie::A,
        }
    }
    /// The name used in summaries.
    pub fn name(self) -> &'static str {
        match self {
            SimKind::CartPole => "cartpole",
            SimKind::CarRacing => "car-racing",
            SimKind::Duckie => "duckie",
        }
    }
}

/// Options of one desk run (the `dcoach-robot --sim ...` flags).
#[derive(Debug, Clone)]
pub struct DeskOptions {
    /// The world.
    pub sim: SimKind,
    /// Simulated (or, with `realtime`, real) minutes to teach.
    pub minutes: f64,
    /// Seed of every random stream of the run.
    pub seed: u64,
    /// Probability that a correction is wrong.
    pub p_err: f64,
    /// Feedback schedule `alpha` (None: the preset's).
    pub alpha: Option<f64>,
    /// Feedback schedule `tau` per step (None: the preset's).
    pub tau: Option<f64>,
    /// Use the correction buffer (false: the paper's ablation).
    pub use_buffer: bool,
    /// Learning rate (None: the preset's).
    pub lr: Option<f32>,
    /// Pace ticks with the real clock instead of the simulated one.
    pub realtime: bool,
    /// Episodes to evaluate the final policy without teacher.
    pub eval_episodes: u32,
    /// Print one line per episode.
    pub print_episodes: bool,
    /// Write the summary JSON here.
    pub summary: Option<PathBuf>,
    /// Write the learned policy here.
    pub save: Option<PathBuf>,
    /// The frozen encoder model (worlds seen through a camera).
    pub encoder: Option<PathBuf>,
    /// The optimiser instead of the preset's (`--adam`, `--sgd`; None: the preset's).
    pub optimizer: Option<crate::optim::OptimizerKind>,
    /// Error magnitude `e` (None: the preset's).
    pub error_magnitude: Option<f32>,
    /// Correction buffer capacity in pairs (None: the preset's).
    pub buffer_capacity: Option<u32>,
    /// Replay a mini-batch every this many control steps (None: the preset's `b`).
    pub replay_interval: Option<u32>,
    /// Weight of Algorithm 1's immediate step on each new pair (None: the preset's).
    pub single_step: Option<f32>,
    /// Weight average over about this many control steps (None: the preset's; 0 off).
    pub average_ticks: Option<u32>,
    /// Control steps before mirror twins join the immediate step (None: the preset's).
    pub twin_immediate_after: Option<u32>,
    /// Heads learning the same corrections, deployed as the mean of their
    /// outputs (None: the preset's; Car Racing holds up to 3).
    pub heads: Option<u8>,
    /// With several heads, episodes each drives in turn while teaching
    /// (None: the preset's; 0: the first head always drives).
    pub turn_episodes: Option<u32>,
    /// Where the mini-batch steps are taken (None: the world's default,
    /// [`LearnerMode::default_for`]).
    pub learner: Option<LearnerMode>,
    /// With [`LearnerMode::Offload`], ticks between drawing a mini-batch
    /// step and adding its change (None: [`crate::learner::DEFAULT_BATCH_DELAY`]).
    pub batch_delay: Option<u32>,
    /// How far below the lower action bound a label may go, action units;
    /// one value for every dimension or one per dimension (None: the
    /// preset's; the paper's is 0).
    pub label_low_slack: Option<Vec<f32>>,
    /// Simulated teacher: silent on a dimension while `|a_teacher - a|` is at
    /// most this, action units; one value for every dimension or one per
    /// dimension (None: the preset's; the paper's is 0).
    pub dead_zone: Option<Vec<f64>>,
    /// Car Racing: the simulated teacher's allowed lateral acceleration in
    /// bends, m/s² (None: the settings' own).
    pub teacher_lateral_accel: Option<f64>,
    /// Car Racing: the simulated teacher's gas per m/s below its speed
    /// target, 1/(m/s), 0 = full gas (None: the settings' own).
    pub teacher_gas_gain: Option<f64>,
    /// Car Racing: the farthest bend the simulated teacher slows down for,
    /// metres, 0 = no limit (None: the settings' own).
    pub teacher_horizon_max: Option<f64>,
    /// Car Racing: this project's refined settings instead of the paper's
    /// (see `preset::car_racing::refined`).
    pub refined: bool,
    /// Car Racing: each correction also teaches its left–right mirror
    /// (None: on with the refined settings, off with the paper's).
    pub mirror: Option<bool>,
    /// Car Racing: the heads also see the view's motion, the latent's change
    /// over the last frames (`--motion on|off`; None: on with `--settings
    /// refined`).
    pub motion: Option<bool>,
    /// Car Racing: end an episode after this many steps without a new tile
    /// (the authors' experiment option; `None`: Gymnasium's rules).
    pub no_progress_steps: Option<u32>,
    /// Car Racing: each teaching episode drives the hardest of this many
    /// candidate tracks (None: the settings' own; 1 = a random track, as Gymnasium).
    pub teaching_tracks: Option<u32>,
    /// Threads for the final teacher-free evaluation.
    pub eval_threads: usize,
    /// Duckie: which task (free driving or the right lane).
    pub task: dcoach_sims::duckie::DuckieTask,
    /// Duckie: one layout index for every episode (`None`: drawn per episode).
    pub track: Option<usize>,
    /// Checkpoints, session log, resume and the stop flag.
    pub session: crate::session::DeskSession,
}

impl Default for DeskOptions {
    fn default() -> Self {
        DeskOptions {
            sim: SimKind::CartPole,
            minutes: 10.0,
            seed: 0,
            p_err: 0.0,
            alpha: None,
            tau: None,
            use_buffer: true,
            lr: None,
            realtime: false,
            eval_episodes: 10,
            print_episodes: true,
            summary: None,
            save: None,
            encoder: None,
            optimizer: None,
            error_magnitude: None,
            buffer_capacity: None,
            replay_interval: None,
            single_step: None,
            average_ticks: None,
            twin_immediate_after: None,
            heads: None,
            turn_episodes: None,
            learner: None,
            batch_delay: None,
            label_low_slack: None,
            dead_zone: None,
            teacher_lateral_accel: None,
            teacher_gas_gain: None,
            teacher_horizon_max: None,
            refined: false,
            mirror: None,
            motion: None,
            no_progress_steps: None,
            teaching_tracks: None,
            eval_threads: 1,
            task: dcoach_sims::duckie::DuckieTask::RightLane,
            track: None,
            session: Default::default(),
        }
    }
}

/// The outcome of a desk run.
#[derive(Debug, Clone)]
pub struct DeskResult {
    /// The summary as written to `--summary`.
    pub summary: Value,
    /// The runtime's report.
    pub report: RunReport,
    /// Returns of the final policy without teacher.
    pub final_returns: Vec<f64>,
    /// SHA-256 of the final policy parameters (little-endian f32).
    pub weights_sha256: String,
}

/// SHA-256 of a parameter slice (little-endian f32), hex.
pub fn params_sha256(params: &[f32]) -> String {
    sha256_hex([params])
}

/// SHA-256 of the weights of every head in use, the learner's own first
/// (for one head, [`params_sha256`] of its policy).
pub fn learner_sha256<
    const S: usize,
    const H1: usize,
    const H2: usize,
    const A: usize,
    const K: usize,
    const X: usize,
>(
    learner: &crate::learner::Learner<S, H1, H2, A, K, X>,
) -> String {
    sha256_hex(learner.policies().map(|p| p.params()))
}

/// Lowercase hex SHA-256 of the little-endian bytes of `parts`, one after another.
fn sha256_hex<'a>(parts: impl IntoIterator<Item = &'a [f32]>) -> String {
    let mut h = Sha256::new();
    for p in parts.into_iter().flatten() {
        h.update(p.to_le_bytes());
    }
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

pub(crate) fn stats_us(w: &WorkStats) -> Value {
    json!({
        "p50": w.quantile_ns(0.5) as f64 / 1e3,
        "p99": w.quantile_ns(0.99) as f64 / 1e3,
        "max": w.max_ns as f64 / 1e3,
        "mean": w.mean_ns() / 1e3,
    })
}

/// Prints episodes from a fixed-capacity queue on a thread of its own, so
/// the control thread never does I/O.
struct EpisodeQueue<'q> {
    producer: heapless::spsc::Producer<'q, EpisodeRecord>,
    dropped: u64,
}

impl TickSink for EpisodeQueue<'_> {
    fn episode(&mut self, ep: &EpisodeRecord) {
        if self.producer.enqueue(*ep).is_err() {
            self.dropped += 1;
        }
    }
}

fn print_episode(ep: &EpisodeRecord) {
    if ep.progress >= 0.0 {
        println!(
            "episode {:4}  minute {:6.2}  track {:5.1} %  steps {:4}  corrections {:4}  end {}",
            ep.index,
            ep.end_minute,
            100.0 * ep.progress,
            ep.steps,
            ep.corrections,
            end_name(ep.end)
        );
        return;
    }
    println!(
        "episode {:4}  minute {:6.2}  return {:8.2}  steps {:4}  corrections {:4}  end {}",
        ep.index,
        ep.end_minute,
        ep.ret,
        ep.steps,
        ep.corrections,
        end_name(ep.end)
    );
}

/// Runs `f` with an episode sink that prints on a separate thread (or a
/// silent one).
pub(crate) fn with_printer<R>(print: bool, f: impl FnOnce(&mut dyn TickSink) -> R) -> R {
    if !print {
        return f(&mut ());
    }
    let mut queue: heapless::spsc::Queue<EpisodeRecord, 1024> = heapless::spsc::Queue::new();
    let (producer, mut consumer) = queue.split();
    let done = AtomicBool::new(false);
    std::thread::scope(|scope| {
        scope.spawn(|| loop {
            let finished = done.load(Ordering::Acquire);
            while let Some(ep) = consumer.dequeue() {
                print_episode(&ep);
            }
            if finished {
                break;
            }
            std::thread::sleep(std::time::Duration::from_millis(2));
        });
        let mut sink = EpisodeQueue {
            producer,
            dropped: 0,
        };
        let r = f(&mut sink);
        done.store(true, Ordering::Release);
        if sink.dropped > 0 {
            eprintln!(
                "note: {} episode lines were not printed (queue full)",
                sink.dropped
            );
        }
        r
    })
}

/// The clock of a desk run: the real one (`--realtime`) or simulated time,
/// so each world's session is written (and compiled) once for both.
#[derive(Debug, Clone, Copy)]
pub enum DeskClock {
    /// CLOCK_MONOTONIC, ticks paced at the world's rate.
    Real(crate::clock::RealClock),
    /// Simulated time from zero: waits return at once.
    Sim(SimClock),
}

impl DeskClock {
    /// The real clock when `realtime`, else simulated time.
    pub fn new(realtime: bool) -> Self {
        if realtime {
            DeskClock::Real(crate::clock::RealClock)
        } else {
            DeskClock::Sim(SimClock::new())
        }
    }
}

impl dcoach_hw::ErrorType for DeskClock {
    type Error = dcoach_hw::ErrorKind;
}

impl Clock for DeskClock {
    fn now(&mut self) -> dcoach_hw::Instant {
        match self {
            DeskClock::Real(c) => c.now(),
            DeskClock::Sim(c) => c.now(),
        }
    }

    fn wait_until(&mut self, deadline: dcoach_hw::Instant) -> Result<(), Self::Error> {
        match self {
            DeskClock::Real(c) => c.wait_until(deadline),
            DeskClock::Sim(c) => match c.wait_until(deadline) {
                Ok(()) => Ok(()),
                Err(never) => match never {},
            },
        }
    }
}

/// Applies the learner flags every world shares (`--no-buffer`, `--adam`, `--sgd`,
/// `--lr`, `--error-magnitude`, `--buffer-capacity`, `--replay-interval`,
/// `--single-step`, `--average-ticks`, `--twin-immediate-after`,
/// `--label-low-slack`) to a preset's settings.
pub fn apply_learner_flags(cfg: &mut LearnerConfig, opts: &DeskOptions) {
    cfg.use_buffer = opts.use_buffer;
    if let Some(kind) = opts.optimizer {
        cfg.optimizer.kind = kind;
    }
    if let Some(lr) = opts.lr {
        cfg.optimizer.lr = lr;
    }
    if let Some(e) = opts.error_magnitude {
        cfg.error_magnitude = e;
    }
    if let Some(k) = opts.buffer_capacity {
        cfg.buffer_capacity = k;
    }
    if let Some(b) = opts.replay_interval {
        cfg.buffer_update_interval = b;
    }
    if let Some(w) = opts.single_step {
        cfg.single_step = w;
    }
    if let Some(n) = opts.average_ticks {
        cfg.average_ticks = n;
    }
    if let Some(n) = opts.twin_immediate_after {
        cfg.twin_immediate_after = n;
    }
    if let Some(n) = opts.heads {
        cfg.heads = n;
    }
    if let Some(n) = opts.turn_episodes {
        cfg.turn_episodes = n;
    }
    cfg.batch_delay = opts.batch_delay_for(opts.sim);
    if let Some(slack) = opts.label_low_slack.as_deref() {
        cfg.label_low_slack = per_dimension(slack);
    }
}

impl DeskOptions {
    /// `LearnerConfig::batch_delay` of a run of `sim` with these flags: 0
    /// with `--learner inline`, `--batch-delay` (or
    /// [`crate::learner::DEFAULT_BATCH_DELAY`]) with `--learner offload`;
    /// `--batch-delay` alone means offload; neither, the world's default
    /// ([`LearnerMode::default_for`]).
    pub fn batch_delay_for(&self, sim: SimKind) -> u32 {
        let mode = match (self.learner, self.batch_delay) {
            (Some(m), _) => m,
            (None, Some(_)) => LearnerMode::Offload,
            (None, None) => LearnerMode::default_for(sim),
        };
        match mode {
            LearnerMode::Inline => 0,
            LearnerMode::Offload => self
                .batch_delay
                .unwrap_or(crate::learner::DEFAULT_BATCH_DELAY),
        }
    }
}

/// Where Algorithm 1's mini-batch steps are taken (`--learner`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LearnerMode {
    /// In the tick that draws them: the paper's Algorithm 1 to the letter.
    Inline,
    /// On a worker thread, their change added `batch_delay` ticks later
    /// (`LearnerConfig::batch_delay`, [`crate::offload`]).
    Offload,
}

impl LearnerMode {
    /// The default of each world: offload for Duckie, the robot's task,
    /// whose ticks are real time on a small CPU; inline for Cart-Pole and
    /// Car Racing, the paper's simulated-teacher experiments, run as the
    /// paper ran them.
    pub fn default_for(sim: SimKind) -> Self {
        match sim {
            SimKind::Duckie => LearnerMode::Offload,
            _ => LearnerMode::Inline,
        }
    }

    /// The mode's name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            LearnerMode::Inline => "inline",
            LearnerMode::Offload => "offload",
        }
    }
}

/// A flag's values as one per action dimension: a single value for every
/// dimension, or one each (the rest 0).
fn per_dimension<T: Copy + Default, const N: usize>(values: &[T]) -> [T; N] {
    match values {
        [all] => [*all; N],
        per_dim => core::array::from_fn(|d| per_dim.get(d).copied().unwrap_or_default()),
    }
}

/// Refuses a `--buffer-capacity` larger than the preset's buffer type holds.
pub fn check_buffer_capacity(opts: &DeskOptions, max: usize, world: &str) -> Result<(), String> {
    match opts.buffer_capacity {
        Some(k) if k as usize > max || k == 0 => Err(format!(
            "--buffer-capacity {k}: the {world} preset holds 1 to {max} pairs; pick a value in that range"
        )),
        _ => Ok(()),
    }
}

/// The simulated teacher's feedback settings: the preset's, overridden by
/// `--alpha`, `--tau`, `--p-err` and `--dead-zone`.
pub fn feedback_settings(opts: &DeskOptions, preset: FeedbackSettings) -> FeedbackSettings {
    FeedbackSettings {
        alpha: opts.alpha.unwrap_or(preset.alpha),
        tau: opts.tau.unwrap_or(preset.tau),
        p_err: opts.p_err,
        dead_zone: opts
            .dead_zone
            .as_deref()
            .map_or(preset.dead_zone, per_dimension),
    }
}

/// The session log's start record of a desk run (worlds add their own
/// fields): what `dcoach replay` needs to run the session again.
#[allow(clippy::too_many_arguments)]
pub fn start_record(
    preset: &str,
    shape: [usize; 5],
    opts: &DeskOptions,
    world_seed: u64,
    rate_hz: f64,
    learner: &LearnerConfig,
    feedback: &FeedbackSettings,
    target_ticks: u64,
) -> Result<Value, String> {
    Ok(json!({
        "preset": preset,
        "shape": shape,
        "seed": opts.seed,
        "world_seed": world_seed,
        "env": opts.sim.name(),
        "rate_hz": rate_hz,
        "realtime": opts.realtime,
        "learner_config": serde_json::to_value(learner).map_err(|e| e.to_string())?,
        "feedback": {"alpha": feedback.alpha, "tau": feedback.tau, "p_err": feedback.p_err, "dead_zone": &feedback.dead_zone[..opts.sim.action_dim()]},
        "target_ticks": target_ticks,
        "arch": std::env::consts::ARCH,
        "version": env!("CARGO_PKG_VERSION"),
    }))
}

/// The Cart-Pole learner settings for these options.
pub fn cartpole_learner_config(opts: &DeskOptions) -> LearnerConfig {
    let mut cfg = cartpole::config();
    apply_learner_flags(&mut cfg, opts);
    cfg
}

/// Runs one desk session and writes the summary and policy files asked for.
pub fn run(opts: &DeskOptions) -> Result<DeskResult, String> {
    match opts.sim {
        SimKind::CartPole => run_cartpole(opts),
        SimKind::CarRacing => crate::pixel_desk::run_car_racing(opts),
        SimKind::Duckie => crate::duckie_desk::run_duckie(opts),
    }
}

fn run_cartpole(opts: &DeskOptions) -> Result<DeskResult, String> {
    check_buffer_capacity(opts, cartpole::K, "cartpole")?;
    let rate = cartpole::RATE_HZ;
    let ticks = (opts.minutes * 60.0 * rate).round() as u64;
    let params = CartPoleParams::default();
    let settings = feedback_settings(opts, FeedbackSettings::CART_POLE);
    let lcfg = cartpole_learner_config(opts);
    let mut learner = Box::new(cartpole::Learner::new(lcfg, opts.seed));
    // Simulated time has no deadline: wait for the I/O thread rather than drop.
    let mut dsess = opts.session.clone();
    dsess.opts.wait_when_full = !opts.realtime;
    let start = crate::session::prepare(&dsess, "cartpole", &mut learner, opts.seed)?;
    let lcfg = *learner.config();
    let world_seed = crate::session::resumed_seed(opts.seed, start.tick);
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
                    clock: DeskClock::new(opts.realtime),
                };
                let (r, st) = with_printer(opts.print_episodes, |sink| {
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
    let mut eval_world = CartPole::new(params, opts.seed ^ 0xE7A1_0000_0000_0000);
    let mut final_returns = Vec::with_capacity(opts.eval_episodes as usize);
    for _ in 0..opts.eval_episodes {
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
    if let Some(path) = &opts.save {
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
        session: crate::session::summary_json(&start, &session_stats, report.ticks, &report.stop),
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

/// Mean of `v` (0 when empty).
pub(crate) fn mean(v: &[f64]) -> f64 {
    if v.is_empty() {
        0.0
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

/// What every desk run's summary reports, whatever the world.
pub(crate) struct SummaryParts<'a> {
    /// The run's options.
    pub opts: &'a DeskOptions,
    /// Control rate, ticks per second.
    pub rate_hz: f64,
    /// The learner's settings.
    pub learner: &'a LearnerConfig,
    /// Buffer capacity `K` of the preset.
    pub buffer_capacity: usize,
    /// The learner's counters at the end.
    pub stats: &'a crate::learner::LearnerStats,
    /// The teacher's feedback settings.
    pub feedback: &'a FeedbackSettings,
    /// Corrections the teacher gave.
    pub given: u64,
    /// Corrections with a wrong dimension.
    pub wrong: u64,
    /// The runtime's report.
    pub report: &'a RunReport,
    /// Returns of the final policy without teacher.
    pub final_returns: &'a [f64],
    /// SHA-256 of the final policy.
    pub sha: &'a str,
    /// The session block (checkpoints, log, resume).
    pub session: Value,
    /// Add each episode's `track_fraction` (worlds that measure progress).
    pub track_fraction: bool,
}

/// The summary JSON every desk run writes; callers add their world's fields.
pub(crate) fn summary_json(p: &SummaryParts<'_>) -> Value {
    let (l, f, r) = (p.learner, p.feedback, p.report);
    let episodes: Vec<Value> = r
        .episodes
        .iter()
        .map(|e| {
            let mut v = json!({
                "return": e.ret,
                "steps": e.steps,
                "corrections": e.corrections,
                "end_minute": e.end_minute,
                "end": end_name(e.end),
            });
            if p.track_fraction {
                v["track_fraction"] = json!(e.progress.max(0.0));
            }
            v
        })
        .collect();
    json!({
        "env": p.opts.sim.name(),
        "seed": p.opts.seed,
        "steps": r.ticks,
        "sim_minutes": r.run_seconds / 60.0,
        "realtime": p.opts.realtime,
        "rate_hz": p.rate_hz,
        "config": {
            "optimizer": format!("{:?}", l.optimizer.kind),
            "lr": l.optimizer.lr,
            "buffer_capacity": p.buffer_capacity,
            "batch_size": l.batch_size,
            "buffer_update_interval": l.buffer_update_interval,
            "min_replay": l.min_replay,
            "error_magnitude": l.error_magnitude,
            "use_buffer": l.use_buffer,
            "single_step": l.single_step,
            "average_ticks": l.average_ticks,
            "twin_immediate_after": l.twin_immediate_after,
            "heads": l.heads.max(1),
            "turn_episodes": l.turn_episodes,
            "learner": if l.batch_delay > 0 { "offload" } else { "inline" },
            "batch_delay": l.batch_delay,
            "label_low_slack": &l.label_low_slack[..p.opts.sim.action_dim()],
            "alpha": f.alpha,
            "tau": f.tau,
            "p_err": f.p_err,
            "dead_zone": &f.dead_zone[..p.opts.sim.action_dim()],
        },
        "episodes": episodes,
        "corrections": p.stats.corrections,
        "corrections_wrong": p.wrong,
        "feedback_given": p.given,
        "updates": {"single": p.stats.single_updates, "batch": p.stats.batch_updates},
        "tick_work_us": stats_us(&r.work),
        "wake_lateness_us": stats_us(&r.lateness),
        "sense_us": stats_us(&r.sense),
        "agent_work_us": stats_us(&r.agent_work),
        "deadline_overruns": r.deadline_overruns,
        "batch_overruns": r.batch_overruns,
        "batch_wait_us": r.batch_wait_ns as f64 / 1e3,
        "sense_failures": r.sense_failures,
        "allocations_during_ticks": r.allocations_during_ticks,
        "frees_during_ticks": r.frees_during_ticks,
        "allocation_counting": r.allocation_counting,
        "final_policy_returns": p.final_returns,
        "final_policy_mean": mean(p.final_returns),
        "weights_sha256": p.sha,
        "session": p.session,
    })
}

/// Writes the summary to `--summary` when asked.
pub(crate) fn write_summary(opts: &DeskOptions, summary: &Value) -> Result<(), String> {
    if let Some(path) = &opts.summary {
        let text = serde_json::to_string_pretty(summary).map_err(|e| e.to_string())?;
        write_atomic(path, text.as_bytes())
            .map_err(|e| format!("--summary {}: {e}", path.display()))?;
    }
    Ok(())
}

/// Writes `bytes` to `path` atomically: temporary file, fsync, rename, fsync
/// of the directory.
pub fn write_atomic(path: &std::path::Path, bytes: &[u8]) -> std::io::Result<()> {
    use std::io::Write;
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = dir.join(format!(".{name}.tmp{}", std::process::id()));
    {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
    }
    std::fs::rename(&tmp, path)?;
    if let Ok(d) = std::fs::File::open(&dir) {
        let _ = d.sync_all();
    }
    Ok(())
}
