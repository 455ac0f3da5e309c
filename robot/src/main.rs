//! `dcoach-robot`: the D-COACH agent on the robot or, with `--sim`, on a
//! simulated HAL with a simulated teacher.

use dcoach_agent::alloc_count::CountingAllocator;
use dcoach_agent::offload::LearnerMode;
use dcoach_agent::session::{DeskSession, ResumeMode};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};

#[cfg(feature = "desk")]
mod desk_cli;

/// Set by SIGTERM/SIGINT; the tick loop checks it.
static STOP: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_sig: libc::c_int) {
    STOP.store(true, Ordering::SeqCst);
}

/// SIGTERM and SIGINT set [`STOP`]; the handler resets itself, so a second
/// signal ends the process at once.
fn install_signals() -> &'static AtomicBool {
    // SAFETY: the handler only stores to an atomic (async-signal-safe).
    unsafe {
        let mut sa: libc::sigaction = std::mem::zeroed();
        sa.sa_sigaction = on_signal as *const () as usize;
        sa.sa_flags = libc::SA_RESETHAND;
        libc::sigemptyset(&mut sa.sa_mask);
        libc::sigaction(libc::SIGTERM, &sa, std::ptr::null_mut());
        libc::sigaction(libc::SIGINT, &sa, std::ptr::null_mut());
    }
    &STOP
}

#[global_allocator]
static ALLOC: CountingAllocator = CountingAllocator;

const USAGE: &str = "\
dcoach-robot: teach a D-COACH policy from corrective feedback.

USAGE:
    dcoach-robot [--sim duckie] [--teacher simulated] [OPTIONS]   a desk run
    dcoach-robot --config robot.toml [OPTIONS]                  the real robot
    dcoach-robot --record-frames FILE.npy [--config robot.toml] [--frames N]
    dcoach-robot bench [--json FILE] [--quick]   time each preset's steps on this CPU

With no arguments: Duckie Racing on the lane simulator (right lane, the
shipped encoder), the simulated teacher, 10 simulated minutes; the policy is
saved to runs/duckie-policy.dcm and the summary to runs/duckie-summary.json.

OPTIONS:
    --sim WORLD        simulated world: duckie (default), cartpole, car-racing (pixels)
    --task TASK        duckie: right-lane (default) or free (anywhere on the road)
    --track NAME       duckie: all (default: a layout drawn per episode), ring, rect, ell
    --config FILE      run the real robot from robot.toml (V4L2 camera, motor
                       HAT or serial controller, gamepad); needs a build with
                       --features drivers. The robot waits for START (A);
                       B emergency stop, X pause/resume learning, RB end the
                       episode (also after 30 s), Back quit; SIGINT/SIGTERM stop
    --record-frames FILE
                       record encoder training frames (.npy, (N, 64, 64)) from
                       the robot's camera (with --config) or the Duckie
                       simulator's exploring driver; then `dcoach train-encoder`
    --frames N         frames to record (default 12000)
    --encoder MODEL    frozen encoder for worlds seen through a camera
                       (car-racing; duckie: default the shipped one, `pooled`
                       for the fixed stand-in; `dcoach train-encoder` writes one)
    --teacher KIND     simulated (default): the world's privileged controller
                       wrapped in the paper's feedback model
    --minutes M        teaching time, minutes (default 10)
    --seed S           seed of every random stream (default 0)
    --p-err P          probability that a correction is wrong (default 0)
    --alpha A          feedback probability at the start (default 0.6)
    --tau T            feedback decay per step (default: the preset's)
    --lr LR            learning rate (default: the preset's: 0.003 cartpole
                       and car-racing, 0.001 duckie, 3e-5 car-racing
                       --settings refined)
    --no-buffer        the paper's ablation: no correction buffer
    --adam, --sgd      Adam or plain SGD instead of the preset's optimiser
                       (SGD, Adam in car-racing --settings refined)
    --settings NAME    car-racing: paper (default: the authors' e 1, K 1000,
                       a teacher who corrects every difference) or refined
                       (e 0.2, K 8000, Adam lr 3e-5, two heads learning
                       the same corrections and taking turns at driving,
                       a track each, each averaged over 2000 steps,
                       their mean deployed, a teacher with dead
                       zone 0.05 on steer and 0.1 on gas who takes bends
                       at 140 m/s², slows only for bends within 20 m and
                       eases off the gas near its speed target, each
                       correction taught mirrored too; docs/results.md)
    --error-magnitude E
                       e in label = action + e*h (default: the preset's, 1)
    --buffer-capacity K
                       correction buffer size, pairs (default: the preset's)
    --replay-interval B
                       replay a mini-batch every B steps (default: the preset's)
    --single-step W    weight of Algorithm 1's immediate step on each new
                       correction, [0, 1] (default 1; 0 learns it through
                       replay only)
    --average-ticks N  score, save and deploy a running average of the
                       policy's weights over about N control steps (the
                       policy itself still acts while teaching; default:
                       the preset's, 0 = off)
    --learner MODE     where the mini-batch steps are taken: offload (a
                       worker thread takes those drawn at tick t, on tick
                       t's weights, and their change is added at t + D, D
                       = --batch-delay) or inline (in the tick itself, the
                       paper's Algorithm 1 to the letter); default offload
                       for duckie, the robot's task (its ticks are real
                       time), inline for cartpole and car-racing, the
                       paper's simulated-teacher experiments
    --batch-delay D    with --learner offload: ticks between drawing a
                       mini-batch step and adding its change (default 1: the
                       worker has one control period for a job)
    --heads N          car-racing: N policy heads (1 to 3) learn the same
                       corrections, each from its own initial weights and
                       mini-batches; the mean of all is scored, saved and
                       deployed (default 1, the paper's; --settings refined 2)
    --turn-episodes N  car-racing, with --heads 2 or more: the heads take
                       turns driving while teaching, N episodes (tracks)
                       each, so each is corrected on the states it drives
                       into (0: the first head always drives; default 0;
                       --settings refined 1)
    --twin-immediate-after N
                       with --mirror on: mirror twins join only the buffer,
                       not the immediate step, for the first N control steps
                       (default: the preset's; --settings refined 7380 = 6
                       simulated minutes of Car Racing)
    --label-low-slack S
                       labels may go up to S below an action's lower
                       bound (the action itself stays within it), so a
                       correction down on an action near its bound
                       teaches the output below it;
                       S1,S2,.. gives one per action dimension (default 0,
                       the paper's, also with --settings refined; car-racing
                       0,0,0.1 lets brake labels go to -0.1: docs/results.md)
    --dead-zone D      simulated teacher: no correction on a dimension while
                       |a_teacher - a| <= D (default 0, the paper's teacher);
                       D1,D2,.. gives one per action dimension
    --teacher-lateral-accel A
                       car-racing: lateral acceleration the simulated
                       teacher allows in bends, m/s² (its speed target is
                       sqrt(A / curvature); default 230, refined 140)
    --teacher-gas-gain G
                       car-racing: the simulated teacher's gas per m/s
                       below its speed target, 1/(m/s) (default 0: full
                       gas until the target; refined 0.1)
    --teacher-horizon-max M
                       car-racing: the farthest bend the simulated teacher
                       slows down for, metres (default 0: no limit;
                       refined 20, about what the camera shows ahead)
    --mirror on|off    car-racing: each correction also teaches the
                       left-right mirrored view with the steering label
                       negated (default: on with --settings refined, off
                       with the paper's)
    --motion on|off    car-racing: the heads also see the view's motion,
                       the latent's change over the last 4 frames, beside
                       the latent (512 inputs; default: on with --settings
                       refined, off with the paper's 256)
    --teaching-tracks N
                       car-racing: each teaching episode drives the
                       hardest of N candidate tracks (most kerbed bends,
                       roads closest side by side; Track::hardness), so
                       the hard bends come up more often; the evaluation
                       tracks stay random (default 1: a random track,
                       also with --settings refined)
    --no-progress-steps N
                       car-racing: end an episode after N steps without a
                       new tile (the authors' experiment option; default off)
    --realtime         pace ticks with the real clock (22.5 Hz for Cart-Pole)
    --eval-episodes N  episodes to score the final policy without teacher (default 10)
    --summary FILE     write a JSON summary of the run
    --save FILE        write the learned policy (dcoach model file)
    --quiet            no per-episode lines
    --checkpoint-dir DIR
                       save checkpoints here; a restart resumes from the
                       newest valid one (damaged ones are skipped, and said)
    --checkpoint-every S
                       seconds of run time between checkpoints (default 60;
                       0: only on the pad's save button and at exit)
    --keep N           checkpoints kept (default 3)
    --resume FILE      resume from this checkpoint file
    --fresh            start a new session even if DIR holds checkpoints
    --log DIR          write the session log (every tick) here
    --log-max-mb MB    size of one log segment file (default 64)
    --log-keep N       log segment files kept, oldest deleted (default 16)
    -h, --help         this text
    -V, --version      the version, the CPU architecture and the kernel in use

SIGTERM or SIGINT stops the motors, writes a checkpoint and exits; a second
signal exits at once.
";

/// This build's note under the usage text.
const BUILD: &str = if cfg!(feature = "desk") {
    ""
} else {
    "\nThis is the robot build (--no-default-features --features drivers): the\nsimulated worlds are not linked, so --sim and the desk flags are refused;\nrun them with the default build (`cargo run --release -- --help`).\n"
};

fn value<'a>(args: &'a [String], i: &mut usize, flag: &str) -> Result<&'a str, String> {
    *i += 1;
    args.get(*i)
        .map(|s| s.as_str())
        .ok_or_else(|| format!("{flag} needs a value (see --help)"))
}

fn number<T: std::str::FromStr>(s: &str, flag: &str, what: &str) -> Result<T, String> {
    s.parse()
        .map_err(|_| format!("{flag}: \"{s}\" is not {what}"))
}

/// The flags of every build: the run, the session, the learner's schedule and
/// the robot's own modes; the desk flags are left to `desk_cli`.
pub(crate) struct Common {
    /// `--help` was given.
    help: bool,
    /// `--config`: the robot's `robot.toml`.
    config: Option<PathBuf>,
    /// `--record-frames`: the encoder's training frames go here.
    record: Option<PathBuf>,
    /// `--frames`: frames to record.
    frames: usize,
    /// `--seed`.
    pub(crate) seed: u64,
    /// `--minutes`, simulated (desk) or real (robot) minutes.
    pub(crate) minutes: f64,
    /// `--minutes` was given (the robot runs until QUIT otherwise).
    minutes_given: bool,
    /// `--save`: the learned policy's file.
    pub(crate) save: Option<PathBuf>,
    /// `--summary`: the run's JSON summary.
    pub(crate) summary: Option<PathBuf>,
    /// Not `--quiet`: one line per episode.
    pub(crate) print_episodes: bool,
    /// Checkpoints, log and resume.
    pub(crate) session: DeskSession,
    /// `--learner`.
    pub(crate) learner: Option<LearnerMode>,
    /// `--batch-delay`, control steps.
    pub(crate) batch_delay: Option<u32>,
}

impl Default for Common {
    fn default() -> Self {
        Common {
            help: false,
            config: None,
            record: None,
            frames: 12_000,
            seed: 0,
            minutes: 10.0,
            minutes_given: false,
            save: None,
            summary: None,
            print_episodes: true,
            session: DeskSession::default(),
            learner: None,
            batch_delay: None,
        }
    }
}

/// Takes the flags of every build out of `args`; returns them and the rest,
/// in order, for the desk parser.
fn parse_common(args: &[String]) -> Result<(Common, Vec<String>), String> {
    let mut o = Common::default();
    let mut rest = Vec::with_capacity(args.len());
    let mut i = 0;
    while i < args.len() {
        let a = args[i].as_str();
        match a {
            "-h" | "--help" => o.help = true,
            "--config" => o.config = Some(PathBuf::from(value(args, &mut i, a)?)),
            "--record-frames" => o.record = Some(PathBuf::from(value(args, &mut i, a)?)),
            "--frames" => {
                o.frames = number(value(args, &mut i, a)?, a, "a whole number")?;
                if o.frames == 0 {
                    return Err("--frames must be positive".into());
                }
            }
            "--minutes" => {
                o.minutes = number(value(args, &mut i, a)?, a, "a number of minutes")?;
                o.minutes_given = true;
            }
            "--seed" => o.seed = number(value(args, &mut i, a)?, a, "a whole number")?,
            "--learner" => o.learner = Some(LearnerMode::parse(value(args, &mut i, a)?)?),
            "--batch-delay" => {
                let d: u32 = number(
                    value(args, &mut i, a)?,
                    a,
                    "a whole number of control steps",
                )?;
                if d == 0 {
                    return Err("--batch-delay: 0 ticks; use --learner inline to take the mini-batch steps in the tick".into());
                }
                o.batch_delay = Some(d);
            }
            "--summary" => o.summary = Some(PathBuf::from(value(args, &mut i, a)?)),
            "--save" => o.save = Some(PathBuf::from(value(args, &mut i, a)?)),
            "--quiet" => o.print_episodes = false,
            "--checkpoint-dir" => {
                o.session.opts.checkpoint_dir = Some(PathBuf::from(value(args, &mut i, a)?))
            }
            "--checkpoint-every" => {
                o.session.opts.checkpoint_every_s =
                    number(value(args, &mut i, a)?, a, "a number of seconds")?;
                let e = o.session.opts.checkpoint_every_s;
                if e.is_nan() || e < 0.0 {
                    return Err("--checkpoint-every must be 0 or more seconds".into());
                }
            }
            "--keep" => {
                o.session.opts.keep = number(value(args, &mut i, a)?, a, "a whole number")?;
                if o.session.opts.keep == 0 {
                    return Err("--keep must be at least 1".into());
                }
            }
            "--resume" => {
                o.session.resume = ResumeMode::From(PathBuf::from(value(args, &mut i, a)?))
            }
            "--fresh" => o.session.resume = ResumeMode::Fresh,
            "--log" => o.session.opts.log_dir = Some(PathBuf::from(value(args, &mut i, a)?)),
            "--log-max-mb" => {
                let mb: f64 = number(value(args, &mut i, a)?, a, "a number of megabytes")?;
                if mb.is_nan() || mb < 0.0625 {
                    return Err("--log-max-mb must be at least 0.0625 (64 KiB)".into());
                }
                o.session.opts.log_segment_bytes = (mb * 1048576.0) as u64;
            }
            "--log-keep" => {
                o.session.opts.log_keep_segments =
                    number(value(args, &mut i, a)?, a, "a whole number")?
            }
            _ => rest.push(args[i].clone()),
        }
        i += 1;
    }
    if o.minutes.is_nan() || o.minutes <= 0.0 {
        return Err("--minutes must be positive".into());
    }
    if o.learner == Some(LearnerMode::Inline) && o.batch_delay.is_some() {
        return Err("--batch-delay is for --learner offload; drop one of the two".into());
    }
    Ok((o, rest))
}

/// `--config` and `--record-frames`: the robot's own modes.
fn robot_main(r: &Common) -> ExitCode {
    let result = if let Some(out) = &r.record {
        match &r.config {
            Some(cfg) => record_robot_frames(cfg, out, r.frames),
            None => record_sim_frames(r, out),
        }
        .map(|()| eprintln!("dcoach-robot: {} frames written to {}; train with `dcoach train-encoder --data {}`", r.frames, out.display(), out.display()))
    } else {
        run_robot(r.config.as_deref().unwrap_or(std::path::Path::new("")), r)
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("dcoach-robot: {e}");
            ExitCode::FAILURE
        }
    }
}

#[cfg(feature = "desk")]
fn record_sim_frames(r: &Common, out: &std::path::Path) -> Result<(), String> {
    eprintln!(
        "dcoach-robot: recording {} frames of the Duckie simulator's exploring driver to {}",
        r.frames,
        out.display()
    );
    dcoach_robot::frames::record_sim(r.frames, r.seed, out)
}

#[cfg(not(feature = "desk"))]
fn record_sim_frames(_r: &Common, _out: &std::path::Path) -> Result<(), String> {
    Err("--record-frames without --config records the Duckie simulator, which this robot build does not link; add --config robot.toml to record the robot's camera".into())
}

#[cfg(all(feature = "camera-v4l", feature = "gamepad"))]
fn run_robot(cfg: &std::path::Path, c: &Common) -> Result<(), String> {
    let ro = dcoach_robot::robot::RobotOptions {
        seed: c.seed,
        minutes: c.minutes_given.then_some(c.minutes),
        save: c.save.clone(),
        stop: Some(install_signals()),
        session: c.session.clone(),
        batch_delay: LearnerMode::batch_delay(c.learner, c.batch_delay, LearnerMode::Offload),
        ..Default::default()
    };
    dcoach_robot::robot::run_robot(cfg, &ro)
}

#[cfg(not(all(feature = "camera-v4l", feature = "gamepad")))]
fn run_robot(_cfg: &std::path::Path, _c: &Common) -> Result<(), String> {
    Err("--config: this dcoach-robot was built without the robot drivers; build it with `cargo build --release -p dcoach-robot --no-default-features --features drivers` (README: On the robot)".into())
}

#[cfg(feature = "camera-v4l")]
fn record_robot_frames(
    cfg: &std::path::Path,
    out: &std::path::Path,
    frames: usize,
) -> Result<(), String> {
    let c = dcoach_robot::config::load(cfg).map_err(|e| e.to_string())?;
    let cam = c.camera.ok_or_else(|| {
        format!(
            "{}: --record-frames needs a [camera] section",
            cfg.display()
        )
    })?;
    let camera = dcoach_hw::camera::V4lCamera::open(&cam).map_err(|e| e.to_string())?;
    eprintln!("dcoach-robot: recording {frames} frames (every second one) from {}; drive the robot around the track meanwhile", cam.device);
    let errors = dcoach_robot::frames::record_camera(camera, frames, 2, out, true)?;
    if errors > 0 {
        eprintln!("dcoach-robot: {errors} captures failed and were skipped");
    }
    Ok(())
}

#[cfg(not(feature = "camera-v4l"))]
fn record_robot_frames(
    _cfg: &std::path::Path,
    _out: &std::path::Path,
    _frames: usize,
) -> Result<(), String> {
    Err("--record-frames --config: this dcoach-robot was built without the camera driver; build it with --features drivers".into())
}

/// A desk run (the default build) or, in the robot build, the refusal
/// naming the first desk flag.
#[cfg(feature = "desk")]
fn desk_main(c: &Common, rest: &[String]) -> ExitCode {
    match desk_cli::parse(rest, c) {
        Ok(opts) => desk_cli::run(opts, install_signals()),
        Err(e) => {
            eprintln!("dcoach-robot: {e}");
            ExitCode::from(2)
        }
    }
}

#[cfg(not(feature = "desk"))]
fn desk_main(_c: &Common, rest: &[String]) -> ExitCode {
    match rest.first() {
        Some(a) if a.starts_with("--") => eprintln!("dcoach-robot: {a}: this is the robot build, without the simulated worlds; desk runs need the default build (`cargo run --release -- {a} ...`)"),
        Some(a) => eprintln!("dcoach-robot: unknown argument \"{a}\" (see --help)"),
        None => eprintln!("dcoach-robot: this is the robot build, without the simulated worlds: give --config robot.toml (see --help)"),
    }
    ExitCode::from(2)
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if matches!(args.first().map(String::as_str), Some("-V" | "--version")) {
        println!(
            "dcoach-robot {} ({}, kernel {:?}{})",
            env!("CARGO_PKG_VERSION"),
            std::env::consts::ARCH,
            dcoach_agent::gemm::kernel(),
            if cfg!(feature = "desk") {
                ""
            } else {
                ", robot build"
            }
        );
        return ExitCode::SUCCESS;
    }
    if args.first().map(String::as_str) == Some("bench") {
        return match dcoach_agent::bench::main_with(&args[1..]) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("dcoach-robot: {e}");
                ExitCode::from(2)
            }
        };
    }
    let (common, rest) = match parse_common(&args) {
        Ok(x) => x,
        Err(e) => {
            eprintln!("dcoach-robot: {e}");
            return ExitCode::from(2);
        }
    };
    if common.help {
        print!("{USAGE}{BUILD}");
        return ExitCode::SUCCESS;
    }
    if common.config.is_some() || common.record.is_some() {
        if let Some(a) = rest.first() {
            eprintln!("dcoach-robot: {a}: not a flag of a robot run (--config, --record-frames); see --help");
            return ExitCode::from(2);
        }
        return robot_main(&common);
    }
    desk_main(&common, &rest)
}
