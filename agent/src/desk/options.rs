//! The options of a desk run and what every world's run shares: the
//! flags applied to a preset's learner and teacher, the session log's start
//! record, the desk clock.

use crate::learner::LearnerConfig;
pub use crate::offload::LearnerMode;
use dcoach_hw::Clock;
pub use dcoach_sims::World;
use dcoach_sims::{FeedbackSettings, SimClock};
use serde_json::{json, Value};
use std::path::PathBuf;

/// Options of one desk run (the `dcoach-robot --sim ...` flags), grouped:
/// the world, the run, the learner's and the teacher's overrides, the
/// session.
#[derive(Debug, Clone, Default)]
pub struct DeskOptions {
    /// The world and how it is run and scored.
    pub world: WorldOptions,
    /// Teaching time, seed, the files written.
    pub run: RunOptions,
    /// Overrides of the preset's learner settings.
    pub learner: LearnerOverrides,
    /// Overrides of the simulated teacher's settings.
    pub teacher: TeacherOverrides,
    /// Checkpoints, session log, resume and the stop flag.
    pub session: crate::session::DeskSession,
}

/// The world and how it is run and scored (`--sim`, `--encoder`, `--realtime`, ...).
#[derive(Debug, Clone)]
pub struct WorldOptions {
    /// The world.
    pub sim: World,
    /// The frozen encoder model (worlds seen through a camera).
    pub encoder: Option<PathBuf>,
    /// Pace ticks with the real clock instead of the simulated one.
    pub realtime: bool,
    /// Episodes to evaluate the final policy without teacher.
    pub eval_episodes: u32,
    /// Threads for the final teacher-free evaluation.
    pub eval_threads: usize,
    /// Score the policy alone every this many minutes of run time while it
    /// is taught (and at the start); 0: not during the run.
    pub score_every: f64,
    /// Episodes (tracks) per score during the run (`None`: the world's
    /// default, `alone::default_episodes`).
    pub score_episodes: Option<u32>,
    /// Car Racing: end an episode after this many steps without a new tile
    /// (the authors' experiment option; `None`: Gymnasium's rules).
    pub no_progress_steps: Option<u32>,
    /// Car Racing: each teaching episode drives the hardest of this many
    /// candidate tracks (None: the settings' own; 1 = a random track, as Gymnasium).
    pub teaching_tracks: Option<u32>,
    /// Duckie: which task (free driving or the right lane).
    pub task: dcoach_sims::duckie::DuckieTask,
    /// Duckie: one layout index for every episode (`None`: drawn per episode).
    pub track: Option<usize>,
    /// Car Racing: this project's refined settings instead of the paper's
    /// (see `preset::car_racing::refined`).
    pub refined: bool,
}

impl Default for WorldOptions {
    fn default() -> Self {
        WorldOptions {
            sim: World::CartPole,
            encoder: None,
            realtime: false,
            eval_episodes: 10,
            eval_threads: 1,
            score_every: 1.0,
            score_episodes: None,
            no_progress_steps: None,
            teaching_tracks: None,
            task: dcoach_sims::duckie::DuckieTask::RightLane,
            track: None,
            refined: false,
        }
    }
}

/// Teaching time, seed and the files and lines a run writes.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Simulated (or, with `realtime`, real) minutes to teach.
    pub minutes: f64,
    /// Seed of every random stream of the run.
    pub seed: u64,
    /// Print one line per episode.
    pub print_episodes: bool,
    /// Write the summary JSON here.
    pub summary: Option<PathBuf>,
    /// Write the learned policy here.
    pub save: Option<PathBuf>,
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            minutes: 10.0,
            seed: 0,
            print_episodes: true,
            summary: None,
            save: None,
        }
    }
}

/// Overrides of the preset's learner settings (`None`: the preset's).
#[derive(Debug, Clone)]
pub struct LearnerOverrides {
    /// Learning rate (None: the preset's).
    pub lr: Option<f32>,
    /// Use the correction buffer (false: the paper's ablation).
    pub use_buffer: bool,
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
    pub mode: Option<LearnerMode>,
    /// With [`LearnerMode::Offload`], ticks between drawing a mini-batch
    /// step and adding its change (None: [`crate::learner::DEFAULT_BATCH_DELAY`]).
    pub batch_delay: Option<u32>,
    /// How far below the lower action bound a label may go, action units;
    /// one value for every dimension or one per dimension (None: the
    /// preset's; the paper's is 0).
    pub label_low_slack: Option<Vec<f32>>,
    /// Car Racing: each correction also teaches its left–right mirror
    /// (None: on with the refined settings, off with the paper's).
    pub mirror: Option<bool>,
    /// Car Racing: the heads also see the view's motion, the latent's change
    /// over the last frames (`--motion on|off`; None: on with `--settings
    /// refined`).
    pub motion: Option<bool>,
}

impl Default for LearnerOverrides {
    fn default() -> Self {
        LearnerOverrides {
            lr: None,
            use_buffer: true,
            optimizer: None,
            error_magnitude: None,
            buffer_capacity: None,
            replay_interval: None,
            single_step: None,
            average_ticks: None,
            twin_immediate_after: None,
            heads: None,
            turn_episodes: None,
            mode: None,
            batch_delay: None,
            label_low_slack: None,
            mirror: None,
            motion: None,
        }
    }
}

/// Overrides of the simulated teacher's settings (`None`: the preset's).
#[derive(Debug, Clone)]
pub struct TeacherOverrides {
    /// Probability that a correction is wrong.
    pub p_err: f64,
    /// Feedback schedule `alpha` (None: the preset's).
    pub alpha: Option<f64>,
    /// Feedback schedule `tau` per step (None: the preset's).
    pub tau: Option<f64>,
    /// Simulated teacher: silent on a dimension while `|a_teacher - a|` is at
    /// most this, action units; one value for every dimension or one per
    /// dimension (None: the preset's; the paper's is 0).
    pub dead_zone: Option<Vec<f64>>,
    /// Car Racing: the simulated teacher's allowed lateral acceleration in
    /// bends, m/s² (None: the settings' own).
    pub lateral_accel: Option<f64>,
    /// Car Racing: the simulated teacher's gas per m/s below its speed
    /// target, 1/(m/s), 0 = full gas (None: the settings' own).
    pub gas_gain: Option<f64>,
    /// Car Racing: the farthest bend the simulated teacher slows down for,
    /// metres, 0 = no limit (None: the settings' own).
    pub horizon_max: Option<f64>,
}

impl Default for TeacherOverrides {
    fn default() -> Self {
        TeacherOverrides {
            p_err: 0.0,
            alpha: None,
            tau: None,
            dead_zone: None,
            lateral_accel: None,
            gas_gain: None,
            horizon_max: None,
        }
    }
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
    cfg.use_buffer = opts.learner.use_buffer;
    if let Some(kind) = opts.learner.optimizer {
        cfg.optimizer.kind = kind;
    }
    if let Some(lr) = opts.learner.lr {
        cfg.optimizer.lr = lr;
    }
    if let Some(e) = opts.learner.error_magnitude {
        cfg.error_magnitude = e;
    }
    if let Some(k) = opts.learner.buffer_capacity {
        cfg.buffer_capacity = k;
    }
    if let Some(b) = opts.learner.replay_interval {
        cfg.buffer_update_interval = b;
    }
    if let Some(w) = opts.learner.single_step {
        cfg.single_step = w;
    }
    if let Some(n) = opts.learner.average_ticks {
        cfg.average_ticks = n;
    }
    if let Some(n) = opts.learner.twin_immediate_after {
        cfg.twin_immediate_after = n;
    }
    if let Some(n) = opts.learner.heads {
        cfg.heads = n;
    }
    if let Some(n) = opts.learner.turn_episodes {
        cfg.turn_episodes = n;
    }
    cfg.batch_delay = opts.batch_delay_for(opts.world.sim);
    if let Some(slack) = opts.learner.label_low_slack.as_deref() {
        cfg.label_low_slack = per_dimension(slack);
    }
}

impl DeskOptions {
    /// `LearnerConfig::batch_delay` of a run of `sim` with these flags: 0
    /// with `--learner inline`, `--batch-delay` (or
    /// [`crate::learner::DEFAULT_BATCH_DELAY`]) with `--learner offload`;
    /// `--batch-delay` alone means offload; neither, the world's default
    /// ([`LearnerMode::default_for`]).
    pub fn batch_delay_for(&self, sim: World) -> u32 {
        LearnerMode::batch_delay(
            self.learner.mode,
            self.learner.batch_delay,
            LearnerMode::default_for(sim),
        )
    }
}

impl LearnerMode {
    /// The default of each world: offload for Duckie, the robot's task,
    /// whose ticks are real time on a small CPU; inline for Cart-Pole and
    /// Car Racing, the paper's simulated-teacher experiments, run as the
    /// paper ran them.
    pub fn default_for(sim: World) -> Self {
        match sim {
            World::Duckie => LearnerMode::Offload,
            _ => LearnerMode::Inline,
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
    match opts.learner.buffer_capacity {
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
        alpha: opts.teacher.alpha.unwrap_or(preset.alpha),
        tau: opts.teacher.tau.unwrap_or(preset.tau),
        p_err: opts.teacher.p_err,
        dead_zone: opts
            .teacher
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
        "seed": opts.run.seed,
        "world_seed": world_seed,
        "env": opts.world.sim.name(),
        "rate_hz": rate_hz,
        "realtime": opts.world.realtime,
        "learner_config": serde_json::to_value(learner).map_err(|e| e.to_string())?,
        "feedback": {"alpha": feedback.alpha, "tau": feedback.tau, "p_err": feedback.p_err, "dead_zone": &feedback.dead_zone[..opts.world.sim.action_dim()]},
        "target_ticks": target_ticks,
        "arch": std::env::consts::ARCH,
        "version": env!("CARGO_PKG_VERSION"),
    }))
}
