//! `dcoach teach`: a person teaches a simulated world in a window, with the
//! arrow keys (or a gamepad) as corrections, through the robot's runtime.
//!
//! Threads: the control loop (`agent::runtime::run` with the real clock at
//! the paper's rate) runs on a thread of its own; the window and its event
//! loop stay on the main thread (X11 wants that). Keys go to the control
//! thread through atomics ([`keys::KeyState`]); each tick's picture and HUD
//! numbers come back through a lock-free triple buffer that the tick's sink
//! fills without allocating. A third thread prints episode lines and writes
//! checkpoints.

mod draw;
pub mod keys;
mod sink;
mod triple;
mod view;

use dcoach_agent::clock::RealClock;
use dcoach_agent::duckie;
use dcoach_agent::encoder::Encoder;
use dcoach_agent::encoder::EncoderWeights;
use dcoach_agent::files::write_atomic;
use dcoach_agent::gray_observer::{Features, GrayObserver};
use dcoach_agent::learner::{Learner, LearnerConfig};
use dcoach_agent::mapping::{FeedbackMapping, MAX_DIMS};
use dcoach_agent::model::{self, Shape, TrainedFor};
use dcoach_agent::preset::{car_racing, cartpole};
use dcoach_agent::rgb96_observer::{load_encoder_for, PixelObserver};
use dcoach_agent::runtime::{
    EpisodeRecord, Hal, Observer, RunConfig, RunReport, StateObserver, StopReason, WorkStats,
};
use dcoach_agent::session::{
    self, DeskSession, ResumeMode, SessionOptions, SessionStats, StartPoint,
};
use dcoach_agent::session_log::end_name;
use dcoach_hw::gamepad::{Gamepad, GamepadConfig};
use dcoach_hw::joystick::{defaults, AxisMap, GamepadMapping};
use dcoach_hw::{
    Camera, ControlEvents, EpisodeMonitor, ErrorKind, ErrorType, FrameFormat, Kinematics, Stamp,
};
use dcoach_sims::car_racing::{
    CarRacing, CarRacingActuator, CarRacingCamera, CarRacingConfig, CarRacingMonitor,
};
use dcoach_sims::cartpole::{
    CartPole, CartPoleActuator, CartPoleMonitor, CartPoleParams, CartPoleSensor,
};
use dcoach_sims::duckie::{
    actuator as duckie_actuator, CameraModel, DuckieCamera, DuckieConfig, DuckieMonitor,
    DuckieWorld,
};
use dcoach_sims::World;
use keys::{ArrowMap, KeyState, KeyboardInput};
use serde_json::json;
use sink::{Capture, PolicySnap, TeachSink};
use std::cell::RefCell;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use view::{Layout, Scene, Snapshot};

/// Arguments of `dcoach teach`.
#[derive(clap::Args)]
pub struct Args {
    /// World: cartpole, car-racing or duckie.
    #[arg(long, default_value = "cartpole")]
    env: String,
    /// A gamepad (Linux joystick device), read through the robot's mapping.
    #[arg(long, value_name = "/dev/input/jsN")]
    gamepad: Option<PathBuf>,
    /// Resume from this checkpoint (the whole learner: weights, optimiser,
    /// buffer, counters), as written here or by `dcoach-robot`.
    #[arg(long, value_name = "CHECKPOINT")]
    resume: Option<PathBuf>,
    /// Checkpoint directory: S and Esc write the whole learner here (default teach-ENV/checkpoints).
    #[arg(long, value_name = "DIR")]
    checkpoint_dir: Option<PathBuf>,
    /// Session log directory, every tick (default teach-ENV/log).
    #[arg(long, value_name = "DIR")]
    log: Option<PathBuf>,
    /// The deployable policy file S and Esc also write (default teach-ENV/policy.dcm).
    #[arg(long, value_name = "PATH")]
    save: Option<PathBuf>,
    /// Seed of the weights, the mini-batches and the world's episodes.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Stop by itself after this many minutes (saving, as Esc does).
    #[arg(long)]
    minutes: Option<f64>,
    /// Write a JSON summary (episodes, corrections, frame timing) here.
    #[arg(long, value_name = "PATH")]
    summary: Option<PathBuf>,
    /// Start with learning paused (P toggles).
    #[arg(long)]
    paused: bool,
    /// Start each episode at once instead of holding the world still until
    /// Enter (or the gamepad's A, START), as the robot does.
    #[arg(long)]
    no_wait: bool,
    /// Car Racing / Duckie: the frozen encoder (`dcoach train-encoder`;
    /// Duckie defaults to the robot's built-in one, Car Racing to
    /// models/encoder-car-racing.dcm when it exists); the policy file is then
    /// the robot's encoder + head bundle. Without one Car Racing sees a 16×16
    /// gray stand-in observation.
    #[arg(long, value_name = "MODEL")]
    encoder: Option<PathBuf>,
}

/// Car Racing for a human teacher when no encoder is given or shipped: the
/// 96×96 RGB frame averaged to 16×16 gray (256 values in [0, 1], the size of
/// the encoder's latent) → 300 tanh → 300 tanh → (steer, gas, brake), the
/// authors' buffer settings (K 1000, N 100, b 10, replay from 20) and their
/// human-teacher learning rate 0.001.
pub mod car_racing_standin {
    use super::*;
    /// Observation values.
    pub const S: usize = 256;
    /// Hidden widths.
    pub const H: usize = 300;
    /// Action dimensions.
    pub const A: usize = 3;
    /// Buffer capacity.
    pub const K: usize = 1000;
    /// The learner type.
    pub type Learner = super::Learner<S, H, H, A, K>;

    /// Algorithm 1 settings: the Car Racing preset's (bounds, N, b, replay
    /// minimum, K 1000) with the human-teacher learning rate 0.001.
    pub const fn config() -> LearnerConfig {
        let mut c = car_racing::config();
        c.optimizer.lr = 0.001;
        c
    }
}

/// The 16×16 gray stand-in observer over the Car Racing camera.
struct GrayBlocks<'a> {
    camera: CarRacingCamera<'a>,
    frame: Vec<u8>,
}

impl Observer<{ car_racing_standin::S }> for GrayBlocks<'_> {
    fn observe(&mut self, out: &mut [f32; car_racing_standin::S]) -> Result<Stamp, ErrorKind> {
        let stamp = self
            .camera
            .capture(&mut self.frame)
            .map_err(|e| match e {})?;
        const B: usize = 6; // 96 / 16
        for by in 0..16 {
            for bx in 0..16 {
                let mut sum = 0u32;
                for y in by * B..(by + 1) * B {
                    let row = &self.frame[(y * 96 + bx * B) * 3..(y * 96 + (bx + 1) * B) * 3];
                    sum += row.iter().map(|v| *v as u32).sum::<u32>();
                }
                out[by * 16 + bx] = sum as f32 / (B * B * 3 * 255) as f32;
            }
        }
        Ok(stamp)
    }
}

/// The Duckie camera, keeping a copy of each frame for the window.
struct TeeCamera<'a> {
    camera: DuckieCamera<'a>,
    last: &'a RefCell<Vec<u8>>,
}

impl ErrorType for TeeCamera<'_> {
    type Error = core::convert::Infallible;
}

impl Camera for TeeCamera<'_> {
    fn format(&self) -> FrameFormat {
        self.camera.format()
    }
    fn capture(&mut self, out: &mut [u8]) -> Result<Stamp, Self::Error> {
        let st = self.camera.capture(out)?;
        let mut last = self.last.borrow_mut();
        let n = last.len().min(out.len());
        last[..n].copy_from_slice(&out[..n]);
        Ok(st)
    }
}

/// The Duckie camera's last gray frame as RGB.
struct GrayCapture<'a>(&'a RefCell<Vec<u8>>);
impl Capture for GrayCapture<'_> {
    fn capture(&self, snap: &mut Snapshot) {
        let g = self.0.borrow();
        for (px, v) in snap.pixels.chunks_exact_mut(3).zip(g.iter()) {
            px.fill(*v);
        }
    }
}

struct CartPoleCapture<'a>(&'a RefCell<CartPole>);
impl Capture for CartPoleCapture<'_> {
    fn capture(&self, snap: &mut Snapshot) {
        let w = self.0.borrow();
        snap.world[..4].copy_from_slice(&w.state);
    }
}

struct CarRacingCapture<'a>(&'a RefCell<CarRacing>);
impl Capture for CarRacingCapture<'_> {
    fn capture(&self, snap: &mut Snapshot) {
        let w = self.0.borrow();
        let f = w.frame();
        let n = f.len().min(snap.pixels.len());
        snap.pixels[..n].copy_from_slice(&f[..n]);
        snap.world[0] = w.car.speed();
    }
}

fn layout(env: World) -> Layout {
    let mut low = [0.0f32; MAX_DIMS];
    let mut high = [0.0f32; MAX_DIMS];
    match env {
        World::CartPole => {
            low[0] = -1.0;
            high[0] = 1.0;
            Layout {
                title: "CART-POLE",
                dims: &["FORCE"],
                low,
                high,
                arrows: ArrowMap::CART_POLE,
                rate_hz: World::CartPole.tick_rate_hz(),
                scene: Scene::CartPole,
            }
        }
        World::CarRacing => {
            low[..3].copy_from_slice(&[-1.0, 0.0, 0.0]);
            high[..3].copy_from_slice(&[1.0, 1.0, 1.0]);
            Layout {
                title: "CAR RACING",
                dims: &["STEER", "GAS", "BRAKE"],
                low,
                high,
                arrows: ArrowMap::CAR_RACING,
                rate_hz: World::CarRacing.tick_rate_hz(),
                scene: Scene::Frame { w: 96, h: 96 },
            }
        }
        World::Duckie => {
            low[..2].copy_from_slice(&duckie::ACTION_LOW);
            high[..2].copy_from_slice(&duckie::ACTION_HIGH);
            let cam = CameraModel::default();
            Layout {
                title: "DUCKIE",
                dims: &["SPEED", "STEER"],
                low,
                high,
                arrows: ArrowMap::DUCKIE,
                rate_hz: World::Duckie.tick_rate_hz(),
                scene: Scene::Frame {
                    w: cam.width as usize,
                    h: cam.height_px as usize,
                },
            }
        }
    }
}

/// The robot's gamepad mapping for `env`: Car Racing and Duckie use the
/// robot default (left stick vertical → signals 0/1, right stick horizontal
/// → 2/3); Cart-Pole maps the right stick right → 0 (+1), left → 1 (−1).
fn gamepad_mapping(env: World) -> GamepadMapping {
    let mut m = GamepadMapping::default();
    if env == World::CartPole {
        m.axes.clear();
        let _ = m.axes.push(AxisMap {
            axis: defaults::STEER_AXIS,
            negative: Some(1),
            positive: Some(0),
        });
    }
    m
}

/// Everything the window thread and the control thread share.
struct Plumbing {
    keys: Arc<KeyState>,
    done: AtomicBool,
}

/// What the control thread hands back.
struct ControlResult {
    session: SessionStats,
    start: serde_json::Value,
    report: RunReport,
    params: Vec<f32>,
    corrections_learner: u64,
    single_updates: u64,
    batch_updates: u64,
    tick_interval: WorkStats,
    corrections_ticks: u64,
    saves: u32,
    episodes_dropped: u64,
}

/// The control thread's ends of the window's channels: the frame and policy
/// snapshots and the episode queue.
struct SinkEnds<'q> {
    frames: triple::Writer<Snapshot>,
    policy: triple::Writer<PolicySnap>,
    episodes: heapless::spsc::Producer<'q, EpisodeRecord>,
}

/// Runs one teaching session through the robot's session layer
/// (prepare or resume, checkpoints, log), with `capture` feeding the window,
/// and gathers what the window thread reports.
#[allow(clippy::too_many_arguments)]
fn teach_session<
    const S: usize,
    const H1: usize,
    const H2: usize,
    const A: usize,
    const K: usize,
    const X: usize,
    O: Observer<S>,
    M: dcoach_hw::Actuator,
    C: dcoach_hw::CorrectionInput,
    E: dcoach_hw::EpisodeMonitor,
    W: Capture,
>(
    learner: &mut Learner<S, H1, H2, A, K, X>,
    hal: &mut Hal<O, M, C, E, RealClock>,
    run_cfg: &RunConfig,
    dsess: &DeskSession,
    preset: &'static str,
    seed: u64,
    env: World,
    capture: W,
    ends: SinkEnds<'_>,
) -> Result<ControlResult, String> {
    let start = &session::prepare(dsess, preset, learner, seed)?;
    let sink = &mut TeachSink::new(
        capture,
        ends.frames,
        ends.policy,
        ends.episodes,
        run_cfg.rate_hz,
        run_cfg.learning,
    )
    .with_health(dsess.opts.health.clone());
    let record = start_record(preset, seed, env, start);
    let (report, session) = session::run_session(
        learner,
        hal,
        run_cfg,
        dsess,
        preset,
        record,
        start,
        sink,
        &mut (),
    )?;
    Ok(ControlResult {
        session,
        start: start.json(),
        report,
        params: learner.deployed().params().to_vec(),
        corrections_learner: learner.stats.corrections,
        single_updates: learner.stats.single_updates,
        batch_updates: learner.stats.batch_updates,
        tick_interval: sink.tick_interval.clone(),
        corrections_ticks: sink.corrections(),
        saves: sink.saves(),
        episodes_dropped: sink.episodes_dropped,
    })
}

/// The session log's start record.
fn start_record(preset: &str, seed: u64, env: World, start: &StartPoint) -> serde_json::Value {
    json!({
        "preset": preset,
        "seed": seed,
        "env": env.name(),
        "teacher": "person (dcoach teach: keyboard / gamepad)",
        "realtime": true,
        "start": start.json(),
    })
}

/// How the policy file is written: a plain model file, or (pixel presets)
/// the encoder followed by the head, as `dcoach-robot --save` writes it.
#[derive(Clone)]
enum PolicyFile {
    Plain(Shape),
    Bundle(Shape, Box<EncoderWeights>),
}

fn save_policy(path: &Path, file: &PolicyFile, params: &[f32]) -> Result<(), String> {
    let (buf, n) = match file {
        PolicyFile::Plain(shape) => {
            let mut buf = vec![0u8; shape.file_len(params.len())];
            let n = model::write_model(shape, params, &mut buf).map_err(|e| e.to_string())?;
            (buf, n)
        }
        PolicyFile::Bundle(shape, enc) => {
            let es = EncoderWeights::shape();
            let mut buf =
                vec![0u8; es.file_len(EncoderWeights::PARAMS) + shape.file_len(params.len())];
            let n = model::write_bundle(
                &es,
                enc.params(),
                shape,
                &[params],
                model::Deployment::Alone,
                &mut buf,
            )
            .map_err(|e| e.to_string())?;
            (buf, n)
        }
    };
    write_atomic(path, &buf[..n]).map_err(|e| format!("checkpoint {}: {e}", path.display()))
}

fn stats_ms(w: &WorkStats) -> serde_json::Value {
    json!({
        "count": w.count,
        "mean": w.mean_ns() / 1e6,
        "p99": w.quantile_ns(0.99) as f64 / 1e6,
        "max": w.max_ns as f64 / 1e6,
    })
}

/// Runs one teaching session.
pub fn run(a: Args) -> Result<(), String> {
    let env = World::parse(&a.env).map_err(|e| format!("--env: {e}"))?;
    let layout = layout(env);
    let base = PathBuf::from(format!("teach-{}", env.name()));
    let checkpoint = a.save.clone().unwrap_or_else(|| base.join("policy.dcm"));
    if let Some(d) = checkpoint.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(d).map_err(|e| format!("--save {}: {e}", checkpoint.display()))?;
    }
    let dsess = DeskSession {
        opts: SessionOptions {
            checkpoint_dir: Some(
                a.checkpoint_dir
                    .clone()
                    .unwrap_or_else(|| base.join("checkpoints")),
            ),
            // Only on S and at the end, as a person decides.
            checkpoint_every_s: 0.0,
            // A person teaching is told at once and the world waits.
            hold_when_unsaved: true,
            log_dir: Some(a.log.clone().unwrap_or_else(|| base.join("log"))),
            ..SessionOptions::default()
        },
        resume: match &a.resume {
            Some(p) => ResumeMode::From(p.clone()),
            None => ResumeMode::Fresh,
        },
        stop: None,
    };
    let gamepad = match &a.gamepad {
        Some(p) => Some(
            Gamepad::open(GamepadConfig {
                device: p.to_string_lossy().into_owned(),
                mapping: gamepad_mapping(env),
                ..GamepadConfig::default()
            })
            .map_err(|e| format!("--gamepad: {e}"))?,
        ),
        None => None,
    };
    let mut window = open_window(env)?;

    let plumbing = Plumbing {
        keys: Arc::new(KeyState::default()),
        done: AtomicBool::new(false),
    };
    let gray_len = match layout.scene {
        Scene::Frame { w, h } => w * h,
        Scene::CartPole => 0,
    };
    let pixels = match layout.scene {
        Scene::Frame { w, h } => w * h * 3,
        Scene::CartPole => 0,
    };
    let (frames_w, mut frames_r) = triple::triple(Snapshot::new(pixels));
    let (n_params, shape) = match env {
        World::CartPole => (cartpole::Policy::PARAMS, cartpole::shape()),
        // The stand-in has the pixel preset's head shape (256-300-300-3).
        World::CarRacing => (car_racing::Policy::PARAMS, car_racing::shape()),
        World::Duckie => (duckie::Policy::PARAMS, duckie::shape()),
    };
    let encoder = frozen_encoder(&a, env)?;
    let file = match encoder {
        Some(w) => PolicyFile::Bundle(shape, Box::new(w)),
        None => PolicyFile::Plain(shape),
    };
    if env != World::CartPole && encoder.is_none() {
        eprintln!(
            "teach: no --encoder: the policy sees a 16x16 gray stand-in of the frame, \
             not the robot's pixel preset (train an encoder with `dcoach train-encoder`)"
        );
    }
    let (policy_w, mut policy_r) = triple::triple(PolicySnap {
        seq: 0,
        tick: 0,
        params: vec![0.0; n_params],
    });
    let mut queue: heapless::spsc::Queue<EpisodeRecord, 1024> = heapless::spsc::Queue::new();
    let (producer, mut consumer) = queue.split();
    let input = KeyboardInput::new(plumbing.keys.clone(), gamepad);
    let ends = SinkEnds {
        frames: frames_w,
        policy: policy_w,
        episodes: producer,
    };
    let max_ticks = a
        .minutes
        .map(|m| (m * 60.0 * layout.rate_hz).round() as u64);
    let run_cfg = RunConfig {
        rate_hz: layout.rate_hz,
        max_ticks,
        mapping: match env {
            World::CartPole => FeedbackMapping::decoupled(1),
            World::CarRacing => FeedbackMapping::car_racing_coupled(),
            World::Duckie => FeedbackMapping::decoupled(2),
        },
        learning: !a.paused,
        episode_capacity: 100_000,
    };
    eprintln!(
        "teach: {} at {} Hz; {}arrows correct, Space ends the episode, P pauses learning, S saves to {}, Esc quits (saving)",
        env.name(),
        layout.rate_hz,
        if a.no_wait { "" } else { "Enter (or the pad's A) starts each episode, " },
        checkpoint.display()
    );
    let wait = !a.no_wait;

    let seed = a.seed;
    // Episode lines as the desk runs print them.
    let metric = dcoach_agent::desk::alone::metric(env);
    let mut shown = Shown::default();
    let mut save_errors = Vec::new();
    let result: Result<ControlResult, String> = std::thread::scope(|scope| {
        let plumbing = &plumbing;
        let checkpoint = &checkpoint;
        let dsess = &dsess;
        let file_io = file.clone();
        // I/O: episode lines and checkpoints, off the control thread.
        let io = scope.spawn(move || {
            let mut errors = Vec::new();
            loop {
                let finished = plumbing.done.load(Ordering::Acquire);
                while let Some(ep) = consumer.dequeue() {
                    dcoach_agent::console::print_episode(&ep, metric);
                }
                if policy_r.update() {
                    let p = policy_r.get();
                    match save_policy(checkpoint, &file_io, &p.params) {
                        Ok(()) => eprintln!(
                            "teach: saved checkpoint {} at tick {} (request {})",
                            checkpoint.display(),
                            p.tick,
                            p.seq
                        ),
                        Err(e) => {
                            eprintln!("teach: {e}");
                            errors.push(e);
                        }
                    }
                }
                if finished {
                    break;
                }
                std::thread::sleep(Duration::from_millis(5));
            }
            errors
        });
        let control = std::thread::Builder::new()
            .name("dcoach-tick".into())
            .stack_size(64 << 20)
            .spawn_scoped(scope, move || -> Result<ControlResult, String> {
                // Real-time priority where permitted, as on the robot.
                let rt = dcoach_agent::rt::setup(50);
                eprintln!("teach: control thread: {}", rt.describe());
                teach_world(
                    env, seed, encoder, gray_len, input, wait, &run_cfg, dsess, ends,
                )
            })
            .map_err(|e| format!("cannot start the control thread: {e}"))?;

        // The window loop on this (the main) thread.
        shown = show(&mut window, &layout, &plumbing.keys, &mut frames_r, || {
            control.is_finished()
        });
        let r = control
            .join()
            .map_err(|_| "the control thread panicked (the world was stopped)".to_string())
            .and_then(|r| r);
        plumbing.done.store(true, Ordering::Release);
        save_errors = io.join().unwrap_or_default();
        r
    });
    drop(window);
    let r = result?;
    // Esc / the time limit: save the final policy.
    save_policy(&checkpoint, &file, &r.params)?;
    report(
        &a,
        env,
        seed,
        &layout,
        &r,
        &checkpoint,
        &file,
        &shown,
        &save_errors,
        &dsess,
        encoder.is_some(),
    )
}

/// The teaching window. Without a display there is nothing to teach with;
/// an X server that has just started (Xvfb, a session coming up) can refuse
/// the first connections: try for about two seconds.
fn open_window(env: World) -> Result<minifb::Window, String> {
    let title = format!("dcoach teach - {}", env.name());
    let open = || {
        minifb::Window::new(
            &title,
            view::WIN_W,
            view::WIN_H,
            minifb::WindowOptions::default(),
        )
    };
    let mut attempt = open();
    for _ in 0..10 {
        match &attempt {
            Err(e)
                if std::env::var_os("DISPLAY").is_some()
                    && e.to_string().contains("XOpenDisplay") =>
            {
                std::thread::sleep(Duration::from_millis(200));
                attempt = open();
            }
            _ => break,
        }
    }
    let mut window = attempt.map_err(|e| {
        format!(
            "cannot open a window ({e}); dcoach teach needs an X11 display: \
             check DISPLAY, or run it under `xvfb-run`"
        )
    })?;
    window.set_target_fps(0);
    Ok(window)
}

/// The frozen encoder: `--encoder`, else the world's shipped one, else none
/// (the stand-in).
fn frozen_encoder(a: &Args, env: World) -> Result<Option<EncoderWeights>, String> {
    Ok(match (&a.encoder, env) {
        (Some(_), World::CartPole) => {
            return Err("--encoder: Cart-Pole has no camera; drop --encoder".into())
        }
        (Some(e), World::Duckie) => Some(load_encoder_for(e, TrainedFor::Duckie)?),
        (Some(e), _) => Some(load_encoder_for(e, TrainedFor::CarRacing)?),
        (None, World::CartPole) => None,
        // The robot's built-in Duckie encoder (models/encoder-duckie.dcm).
        (None, World::Duckie) => Some(dcoach_agent::desk::duckie::shipped_encoder()?),
        // A trained Car Racing encoder in the repository (run from its root).
        (None, World::CarRacing) => {
            let shipped = PathBuf::from("models/encoder-car-racing.dcm");
            if shipped.exists() {
                eprintln!("teach: using the encoder {}", shipped.display());
                Some(load_encoder_for(&shipped, TrainedFor::CarRacing)?)
            } else {
                None
            }
        }
    })
}

/// A world's episode monitor that, with `wait`, holds the world still until
/// the teacher's START before each episode (Enter, or the pad's A), as the
/// robot's does; without, episodes follow each other at once.
struct StartGate<M> {
    monitor: M,
    wait: bool,
}

impl<M: ErrorType> ErrorType for StartGate<M> {
    type Error = M::Error;
}

impl<M: EpisodeMonitor> EpisodeMonitor for StartGate<M> {
    fn outcome(&mut self) -> dcoach_hw::StepOutcome {
        self.monitor.outcome()
    }
    fn reset(&mut self) -> Result<(), Self::Error> {
        self.monitor.reset()
    }
    fn waits_for_start(&self) -> bool {
        self.wait
    }
}

/// Builds the world `env` names, its HAL and learner, and teaches it on this
/// (the control) thread until Esc or the time limit.
#[allow(clippy::too_many_arguments)]
fn teach_world(
    env: World,
    seed: u64,
    encoder: Option<EncoderWeights>,
    gray_len: usize,
    input: KeyboardInput,
    wait: bool,
    run_cfg: &RunConfig,
    dsess: &DeskSession,
    ends: SinkEnds<'_>,
) -> Result<ControlResult, String> {
    Ok(match env {
        World::CartPole => {
            let world = RefCell::new(CartPole::new(CartPoleParams::default(), seed));
            let mut learner = Box::new(cartpole::Learner::new(cartpole::config(), seed));
            let preset = "cartpole";
            let mut hal = Hal {
                observer: StateObserver(CartPoleSensor(&world)),
                actuator: CartPoleActuator(&world),
                input,
                monitor: StartGate {
                    monitor: CartPoleMonitor(&world),
                    wait,
                },
                clock: RealClock,
            };
            teach_session(
                &mut learner,
                &mut hal,
                run_cfg,
                dsess,
                preset,
                seed,
                env,
                CartPoleCapture(&world),
                ends,
            )?
        }
        World::Duckie => {
            let world = RefCell::new(DuckieWorld::new(DuckieConfig::default(), seed));
            let last = RefCell::new(vec![0u8; gray_len]);
            let mut learner = Box::new(duckie::Learner::new(duckie::config(), seed));
            let preset = "duckie";
            let features = match encoder {
                Some(w) => Features::Encoder(Box::new(Encoder::new(w))),
                None => Features::Pooled,
            };
            let camera = TeeCamera {
                camera: DuckieCamera::new(&world),
                last: &last,
            };
            let observer =
                GrayObserver::new(camera, features).expect("the Duckie camera is Gray8 64x64");
            let mut hal = Hal {
                observer,
                actuator: duckie_actuator(&world, Kinematics::DUCKIETOWN_DEFAULT),
                input,
                monitor: StartGate {
                    monitor: DuckieMonitor::new(&world),
                    wait,
                },
                clock: RealClock,
            };
            teach_session(
                &mut learner,
                &mut hal,
                run_cfg,
                dsess,
                preset,
                seed,
                env,
                GrayCapture(&last),
                ends,
            )?
        }
        World::CarRacing if encoder.is_some() => {
            let world = RefCell::new(CarRacing::with_run_seed(CarRacingConfig::default(), seed));
            let mut cfg = car_racing::config();
            // The paper's learning rate for a human Car Racing teacher.
            cfg.optimizer.lr = 0.001;
            let mut learner = Box::new(car_racing::Learner::new(cfg, seed));
            let preset = "car_racing";
            let weights = encoder.expect("checked by the match guard");
            let observer = PixelObserver::new(CarRacingCamera::new(&world), weights)
                .expect("the Car Racing camera is 96x96 RGB");
            let mut hal = Hal {
                observer,
                actuator: CarRacingActuator::new(&world),
                input,
                monitor: StartGate {
                    monitor: CarRacingMonitor::new(&world),
                    wait,
                },
                clock: RealClock,
            };
            teach_session(
                &mut learner,
                &mut hal,
                run_cfg,
                dsess,
                preset,
                seed,
                env,
                CarRacingCapture(&world),
                ends,
            )?
        }
        World::CarRacing => {
            let world = RefCell::new(CarRacing::with_run_seed(CarRacingConfig::default(), seed));
            let mut learner = Box::new(car_racing_standin::Learner::new(
                car_racing_standin::config(),
                seed,
            ));
            let preset = "car_racing_standin";
            let camera = CarRacingCamera::new(&world);
            let frame = vec![0u8; camera.format().len()];
            let mut hal = Hal {
                observer: GrayBlocks { camera, frame },
                actuator: CarRacingActuator::new(&world),
                input,
                monitor: StartGate {
                    monitor: CarRacingMonitor::new(&world),
                    wait,
                },
                clock: RealClock,
            };
            teach_session(
                &mut learner,
                &mut hal,
                run_cfg,
                dsess,
                preset,
                seed,
                env,
                CarRacingCapture(&world),
                ends,
            )?
        }
    })
}

/// What the window showed: the interval between frames and the ticks drawn
/// and left out.
#[derive(Default)]
struct Shown {
    /// Time between shown frames.
    display: WorkStats,
    /// Ticks never drawn (a newer one came first).
    skipped: u64,
    /// Frames drawn.
    frames: u64,
}

/// The window loop, on the main thread until `finished`: the keys to the
/// control thread, the newest tick drawn.
fn show(
    window: &mut minifb::Window,
    layout: &Layout,
    keys: &KeyState,
    frames_r: &mut triple::Reader<Snapshot>,
    finished: impl Fn() -> bool,
) -> Shown {
    let mut shown = Shown::default();
    let mut buf = vec![0u32; view::WIN_W * view::WIN_H];
    let mut last_shown: Option<Instant> = None;
    let mut last_tick: Option<u64> = None;
    let mut quit_sent = false;
    let mut fps = 0.0f64;
    use minifb::{Key, KeyRepeat};
    while !finished() {
        if !quit_sent && (!window.is_open() || window.is_key_down(Key::Escape)) {
            keys.push(ControlEvents::QUIT);
            quit_sent = true;
        }
        keys.set_held(layout.arrows.held(
            window.is_key_down(Key::Up),
            window.is_key_down(Key::Down),
            window.is_key_down(Key::Left),
            window.is_key_down(Key::Right),
        ));
        for (k, e) in [
            (Key::Enter, ControlEvents::START),
            (Key::NumPadEnter, ControlEvents::START),
            (Key::Space, ControlEvents::END_EPISODE),
            (Key::P, ControlEvents::TOGGLE_PAUSE),
            (Key::S, ControlEvents::SAVE_CHECKPOINT),
        ] {
            if window.is_key_pressed(k, KeyRepeat::No) {
                keys.push(e);
            }
        }
        if frames_r.update() {
            let now = Instant::now();
            let snap = frames_r.get();
            if let Some(prev) = last_shown {
                let dt = now.duration_since(prev).as_nanos() as u64;
                shown.display.add(dt);
                fps = 0.9 * fps + 0.1 * (1e9 / dt.max(1) as f64);
            }
            if let Some(t) = last_tick {
                shown.skipped += snap.tick.saturating_sub(t + 1);
            }
            last_tick = Some(snap.tick);
            last_shown = Some(now);
            shown.frames += 1;
            view::draw(&mut buf, layout, snap, fps);
            if window
                .update_with_buffer(&buf, view::WIN_W, view::WIN_H)
                .is_err()
                && !quit_sent
            {
                keys.push(ControlEvents::QUIT);
                quit_sent = true;
            }
        } else {
            window.update();
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    shown
}

/// The closing lines of a teaching session and, with `--summary`, its JSON.
#[allow(clippy::too_many_arguments)]
fn report(
    a: &Args,
    env: World,
    seed: u64,
    layout: &Layout,
    r: &ControlResult,
    checkpoint: &Path,
    file: &PolicyFile,
    shown: &Shown,
    save_errors: &[String],
    dsess: &DeskSession,
    has_encoder: bool,
) -> Result<(), String> {
    let rep = &r.report;
    let stop = match rep.stop {
        StopReason::Quit => "quit",
        StopReason::TickLimit => "time limit",
        StopReason::ClockError => "clock error",
        // StopReason grows (a stop flag); any other reason is a stop from outside.
        #[allow(unreachable_patterns)]
        _ => "stopped",
    };
    println!(
        "done ({stop}): {} ticks, {:.2} minutes, {} episodes, {} corrections ({} learner), {} single + {} batch updates; checkpoint {}",
        rep.ticks,
        rep.run_seconds / 60.0,
        rep.episodes.len(),
        r.corrections_ticks,
        r.corrections_learner,
        r.single_updates,
        r.batch_updates,
        checkpoint.display()
    );
    let ti = &r.tick_interval;
    println!(
        "tick interval: mean {:.2} ms, worst {:.2} ms over {} ticks (period {:.2} ms); wake lateness mean {:.3} ms, worst {:.3} ms; {} deadline overruns",
        ti.mean_ns() / 1e6,
        ti.max_ns as f64 / 1e6,
        ti.count,
        1e3 / layout.rate_hz,
        rep.lateness.mean_ns() / 1e6,
        rep.lateness.max_ns as f64 / 1e6,
        rep.deadline_overruns
    );
    println!(
        "frame interval (window): mean {:.2} ms, worst {:.2} ms over {} frames; {} ticks not shown",
        shown.display.mean_ns() / 1e6,
        shown.display.max_ns as f64 / 1e6,
        shown.display.count,
        shown.skipped
    );
    let counted = rep.allocation_counting;
    println!(
        "allocations during ticks: {}{}",
        rep.allocations_during_ticks,
        if counted {
            ""
        } else {
            " (counting allocator not installed)"
        }
    );
    if r.episodes_dropped > 0 {
        eprintln!(
            "note: {} episode lines were not printed (queue full)",
            r.episodes_dropped
        );
    }
    if let Some(path) = &a.summary {
        let episodes: Vec<_> = rep
            .episodes
            .iter()
            .map(|e| {
                json!({"return": e.ret, "steps": e.steps, "corrections": e.corrections,
                       "end_minute": e.end_minute, "end": end_name(e.end)})
            })
            .collect();
        let doc = json!({
            "env": env.name(),
            "seed": seed,
            "rate_hz": layout.rate_hz,
            "stop": stop,
            "ticks": rep.ticks,
            "run_seconds": rep.run_seconds,
            "episodes": episodes,
            "corrections": r.corrections_ticks,
            "learner": {"corrections": r.corrections_learner, "single_updates": r.single_updates,
                        "batch_updates": r.batch_updates},
            "policy_file": checkpoint.display().to_string(),
            "session": {
                "start": r.start,
                "checkpoints_written": r.session.checkpoints_written,
                "last_checkpoint": r.session.last_checkpoint.as_ref().map(|p| p.display().to_string()),
                "checkpoint_dir": dsess.opts.checkpoint_dir.as_ref().map(|p| p.display().to_string()),
                "log_dir": dsess.opts.log_dir.as_ref().map(|p| p.display().to_string()),
                "log_records": r.session.log_records,
                "log_dropped": r.session.log_dropped,
                "errors": r.session.errors,
                "checkpoint_failures": r.session.checkpoint_failures,
                "last_checkpoint_tick": r.session.last_checkpoint_tick,
                "final_checkpoint_failed": r.session.final_checkpoint_failed,
            },
            "checkpoint_requests": r.saves,
            "checkpoint_errors": save_errors,
            "tick_interval_ms": stats_ms(&r.tick_interval),
            "frame_interval_ms": stats_ms(&shown.display),
            "frames_shown": shown.frames,
            "ticks_not_shown": shown.skipped,
            "wake_lateness_ms": stats_ms(&rep.lateness),
            "tick_work_ms": stats_ms(&rep.work),
            "deadline_overruns": rep.deadline_overruns,
            "allocations_during_ticks": rep.allocations_during_ticks,
            "frees_during_ticks": rep.frees_during_ticks,
            "allocation_counting": rep.allocation_counting,
            "observer": match env {
                World::CartPole => "state (x, x', theta, theta')",
                World::CarRacing if has_encoder => "pixels: 64x64 gray, frozen encoder, 256 latent",
                World::CarRacing => "stand-in: 16x16 gray blocks of the 96x96 frame (256 values)",
                World::Duckie if has_encoder => "camera: 64x64 gray, frozen encoder, 256 latent",
                World::Duckie => "camera: 64x64 gray, 16x16 pooled stand-in (256 values)",
            },
            "checkpoint_format": match file {
                PolicyFile::Plain(_) => "model",
                PolicyFile::Bundle(..) => "pixel-policy bundle (encoder + head)",
            },
        });
        let text = serde_json::to_string_pretty(&doc).map_err(|e| e.to_string())?;
        write_atomic(path, text.as_bytes())
            .map_err(|e| format!("--summary {}: {e}", path.display()))?;
    }
    if r.session.final_checkpoint_failed {
        // The policy file above holds the weights; the session (buffer,
        // optimiser, counters) is only as far as the newest checkpoint.
        return Err(format!(
            "{}; free space and resume with --resume",
            r.session.not_kept().join("; ")
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use dcoach_hw::joystick::JsEvent;
    use dcoach_hw::{CorrectionInput, TeacherSignals};
    use std::io::Write;

    /// A gamepad on a FIFO (as the robot reads /dev/input/jsN): Cart-Pole's
    /// right stick right holds signal 0 (h = +1), left signal 1; Car Racing
    /// keeps the robot's default (left stick up = signal 0, forward).
    #[test]
    fn gamepad_reaches_the_input_through_the_per_world_mapping() {
        let dir = std::env::temp_dir().join(format!("dcoach-teach-pad-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for (env, events, want) in [
            (
                World::CartPole,
                [JsEvent::axis(defaults::STEER_AXIS, 30000)],
                1u32 << 0,
            ),
            (
                World::CartPole,
                [JsEvent::axis(defaults::STEER_AXIS, -30000)],
                1 << 1,
            ),
            (
                World::CarRacing,
                [JsEvent::axis(defaults::SPEED_AXIS, -30000)],
                1 << 0,
            ),
            (
                World::CarRacing,
                [JsEvent::axis(defaults::STEER_AXIS, 30000)],
                1 << 3,
            ),
        ] {
            let fifo = dir.join("js");
            let _ = std::fs::remove_file(&fifo);
            let ok = std::process::Command::new("mkfifo")
                .arg(&fifo)
                .status()
                .unwrap()
                .success();
            assert!(ok, "mkfifo");
            let pad = Gamepad::open(GamepadConfig {
                device: fifo.to_string_lossy().into_owned(),
                mapping: gamepad_mapping(env),
                ..GamepadConfig::default()
            })
            .unwrap();
            let mut writer = std::fs::OpenOptions::new().write(true).open(&fifo).unwrap();
            let keys = Arc::new(KeyState::default());
            let mut input = KeyboardInput::new(keys.clone(), Some(pad));
            for e in events {
                writer.write_all(&e.to_bytes()).unwrap();
            }
            writer.flush().unwrap();
            let mut s = TeacherSignals::NONE;
            input.poll(&[0.0], &mut s).unwrap();
            assert_eq!(s.held, want, "{env:?}");
            // Keyboard and pad add up.
            keys.set_held(1 << 2);
            input.poll(&[0.0], &mut s).unwrap();
            assert_eq!(s.held, want | 1 << 2);
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
