//! `dcoach-robot`: the D-COACH agent on the robot or, with `--sim`, on a
//! simulated HAL with a simulated teacher.

use dcoach_agent::alloc_count::CountingAllocator;
use dcoach_agent::desk::{self, DeskOptions, SimKind};
use dcoach_agent::optim::OptimizerKind;
use dcoach_agent::session::ResumeMode;
use std::sync::atomic::{AtomicBool, Ordering};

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
use std::path::PathBuf;
use std::process::ExitCode;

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
                       --features robot-drivers. The robot waits for START (A);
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

fn value<'a>(args: &'a [String], i: &mut usize, flag: &str) -> Result<&'a str, String> {
    *i += 1;
    args.get(*i)
        .map(|s| s.as_str())
        .ok_or_else(|| format!("{flag} needs a value (see --help)"))
}

/// `on` or `off`, the value of `flag`.
fn on_off(s: &str, flag: &str) -> Result<bool, String> {
    match s {
        "on" => Ok(true),
        "off" => Ok(false),
        v => Err(format!("{flag}: \"{v}\" is neither on nor off")),
    }
}

fn number<T: std::str::FromStr>(s: &str, flag: &str, what: &str) -> Result<T, String> {
    s.parse()
        .map_err(|_| format!("{flag}: \"{s}\" is not {what}"))
}

/// A number for `flag` that `check` accepts (its message, after the flag's
/// name, when it does not).
fn checked(s: &str, flag: &str, check: fn(f64) -> Result<f64, String>) -> Result<f64, String> {
    let v: f64 = number(s, flag, "a number")?;
    check(v).map_err(|e| format!("{flag}: {e}"))
}

/// A comma-separated list of numbers for `flag`, each refused unless `ok`
/// (`range` names the allowed values in the message).
fn number_list<T: std::str::FromStr + Copy + std::fmt::Display>(
    s: &str,
    flag: &str,
    range: &str,
    ok: impl Fn(T) -> bool,
) -> Result<Vec<T>, String> {
    s.split(',')
        .map(|v| {
            let d: T = number(v, flag, "a number or a comma-separated list of numbers")?;
            if ok(d) {
                Ok(d)
            } else {
                Err(format!("{flag}: {d} is outside {range}"))
            }
        })
        .collect()
}

fn parse(args: &[String]) -> Result<Option<DeskOptions>, String> {
    let mut o = DeskOptions {
        sim: SimKind::Duckie,
        ..DeskOptions::default()
    };
    let mut i = 0;
    while i < args.len() {
        let a = args[i].as_str();
        match a {
            "-h" | "--help" => return Ok(None),
            "--sim" => o.sim = SimKind::parse(value(args, &mut i, a)?)?,
            "--task" => o.task = dcoach_sims::duckie::DuckieTask::parse(value(args, &mut i, a)?)?,
            "--track" => {
                let v = value(args, &mut i, a)?;
                let names: Vec<&str> = dcoach_sims::duckie::LAYOUTS.iter().map(|l| l.0).collect();
                o.track = if v == "all" {
                    None
                } else {
                    Some(names.iter().position(|n| *n == v).ok_or_else(|| {
                        format!(
                            "--track: unknown layout \"{v}\"; expected all, {}",
                            names.join(", ")
                        )
                    })?)
                };
            }
            "--teacher" => {
                let v = value(args, &mut i, a)?;
                if v != "simulated" {
                    return Err(format!(
                        "--teacher: \"{v}\" is not available on a desk run; expected: simulated"
                    ));
                }
            }
            "--minutes" => o.minutes = number(value(args, &mut i, a)?, a, "a number of minutes")?,
            "--seed" => o.seed = number(value(args, &mut i, a)?, a, "a whole number")?,
            "--p-err" => {
                o.p_err = number(value(args, &mut i, a)?, a, "a probability")?;
                if !(0.0..1.0).contains(&o.p_err) {
                    return Err(format!("--p-err: {} is outside [0, 1)", o.p_err));
                }
            }
            "--alpha" => o.alpha = Some(number(value(args, &mut i, a)?, a, "a probability")?),
            "--tau" => o.tau = Some(number(value(args, &mut i, a)?, a, "a number")?),
            "--lr" => o.lr = Some(number(value(args, &mut i, a)?, a, "a number")?),
            "--no-buffer" => o.use_buffer = false,
            "--encoder" => o.encoder = Some(PathBuf::from(value(args, &mut i, a)?)),
            "--adam" | "--sgd" => {
                let kind = if a == "--adam" {
                    OptimizerKind::Adam
                } else {
                    OptimizerKind::Sgd
                };
                if o.optimizer.is_some_and(|k| k != kind) {
                    return Err("--adam and --sgd: give one of them".into());
                }
                o.optimizer = Some(kind);
            }
            "--error-magnitude" => {
                let e: f32 = number(value(args, &mut i, a)?, a, "a number")?;
                if !(e > 0.0 && e <= 2.0) {
                    return Err(format!("--error-magnitude: {e} is outside (0, 2]"));
                }
                o.error_magnitude = Some(e);
            }
            "--buffer-capacity" => {
                o.buffer_capacity = Some(number(value(args, &mut i, a)?, a, "a whole number")?)
            }
            "--replay-interval" => {
                let b: u32 = number(value(args, &mut i, a)?, a, "a whole number")?;
                if b == 0 {
                    return Err("--replay-interval: 0 steps; give 1 or more".into());
                }
                o.replay_interval = Some(b);
            }
            "--single-step" => {
                let w: f32 = number(value(args, &mut i, a)?, a, "a number")?;
                if !(0.0..=1.0).contains(&w) {
                    return Err(format!("--single-step: {w} is outside [0, 1]"));
                }
                o.single_step = Some(w);
            }
            "--average-ticks" => {
                o.average_ticks = Some(number(value(args, &mut i, a)?, a, "a whole number")?)
            }
            "--heads" => {
                let max = dcoach_agent::preset::car_racing::Learner::MAX_HEADS;
                let n: u8 = number(value(args, &mut i, a)?, a, "a whole number")?;
                if !(1..=max).contains(&(n as usize)) {
                    return Err(format!(
                        "--heads: {n} heads; car-racing holds 1 to {max} (1: the paper's one policy)"
                    ));
                }
                o.heads = Some(n);
            }
            "--learner" => {
                o.learner = Some(match value(args, &mut i, a)? {
                    "inline" => dcoach_agent::desk::LearnerMode::Inline,
                    "offload" => dcoach_agent::desk::LearnerMode::Offload,
                    other => {
                        return Err(format!(
                            "--learner: \"{other}\" is not a mode; use offload or inline"
                        ))
                    }
                })
            }
            "--batch-delay" => {
                let d: u32 = number(value(args, &mut i, a)?, a, "a whole number of control steps")?;
                if d == 0 {
                    return Err("--batch-delay: 0 ticks; use --learner inline to take the mini-batch steps in the tick".into());
                }
                o.batch_delay = Some(d);
            }
            "--turn-episodes" => {
                o.turn_episodes = Some(number(value(args, &mut i, a)?, a, "a whole number of episodes")?)
            }
            "--twin-immediate-after" => {
                o.twin_immediate_after =
                    Some(number(value(args, &mut i, a)?, a, "a whole number of control steps")?)
            }
            "--label-low-slack" => {
                o.label_low_slack = Some(number_list(value(args, &mut i, a)?, a, "[0, 1]", |d| {
                    (0.0..=1.0).contains(&d)
                })?)
            }
            "--dead-zone" => {
                o.dead_zone = Some(number_list(value(args, &mut i, a)?, a, "[0, 2)", |d| {
                    (0.0..2.0).contains(&d)
                })?)
            }
            "--teacher-lateral-accel" => {
                o.teacher_lateral_accel = Some(checked(
                    value(args, &mut i, a)?,
                    a,
                    dcoach_sims::car_racing::check_lateral_accel,
                )?)
            }
            "--teacher-gas-gain" => {
                o.teacher_gas_gain = Some(checked(
                    value(args, &mut i, a)?,
                    a,
                    dcoach_sims::car_racing::check_gas_gain,
                )?)
            }
            "--teacher-horizon-max" => {
                o.teacher_horizon_max = Some(checked(
                    value(args, &mut i, a)?,
                    a,
                    dcoach_sims::car_racing::check_horizon_max,
                )?)
            }
            "--settings" => match value(args, &mut i, a)? {
                "paper" => o.refined = false,
                "refined" => o.refined = true,
                v => {
                    return Err(format!(
                        "--settings: \"{v}\" is not a settings name; expected: paper (default) or refined"
                    ))
                }
            },
            "--mirror" => o.mirror = Some(on_off(value(args, &mut i, a)?, a)?),
            "--motion" => o.motion = Some(on_off(value(args, &mut i, a)?, a)?),
            "--teaching-tracks" => {
                let n: u32 = number(value(args, &mut i, a)?, a, "a whole number from 1 to 16")?;
                if !(1..=16).contains(&n) {
                    return Err(format!("--teaching-tracks: {n} is not from 1 to 16 (1 = a random track per episode)"));
                }
                o.teaching_tracks = Some(n)
            }
            "--no-progress-steps" => {
                o.no_progress_steps = Some(number(value(args, &mut i, a)?, a, "a whole number")?)
            }
            "--realtime" => o.realtime = true,
            "--eval-episodes" => {
                o.eval_episodes = number(value(args, &mut i, a)?, a, "a whole number")?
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
            other => return Err(format!("unknown argument \"{other}\" (see --help)")),
        }
        i += 1;
    }
    o.eval_threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    if o.minutes.is_nan() || o.minutes <= 0.0 {
        return Err("--minutes must be positive".into());
    }
    let lens = [
        (o.dead_zone.as_ref().map(Vec::len), "--dead-zone"),
        (
            o.label_low_slack.as_ref().map(Vec::len),
            "--label-low-slack",
        ),
    ];
    for (len, flag) in lens {
        if let Some(n) = len.filter(|n| *n > 1 && *n != o.sim.action_dim()) {
            return Err(format!(
                "{flag}: {n} values, but --sim {} has {} action dimensions; give one value for all or one per dimension",
                o.sim.name(),
                o.sim.action_dim()
            ));
        }
    }
    for (set, flag) in [
        (o.teacher_lateral_accel.is_some(), "--teacher-lateral-accel"),
        (o.teacher_gas_gain.is_some(), "--teacher-gas-gain"),
        (o.teacher_horizon_max.is_some(), "--teacher-horizon-max"),
        (o.mirror.is_some(), "--mirror"),
        (o.motion.is_some(), "--motion"),
        (o.twin_immediate_after.is_some(), "--twin-immediate-after"),
        (o.heads.is_some(), "--heads"),
        (o.turn_episodes.is_some(), "--turn-episodes"),
        (o.teaching_tracks.is_some(), "--teaching-tracks"),
    ] {
        if set && o.sim != SimKind::CarRacing {
            return Err(format!(
                "{flag} is for --sim car-racing only (this run is --sim {}); drop the flag",
                o.sim.name()
            ));
        }
    }
    if o.learner == Some(dcoach_agent::desk::LearnerMode::Inline) && o.batch_delay.is_some() {
        return Err("--batch-delay is for --learner offload; drop one of the two".into());
    }
    if o.refined && o.sim != SimKind::CarRacing {
        return Err(format!(
            "--settings refined is defined for --sim car-racing only (this run is {}); drop the flag or set --error-magnitude/--buffer-capacity/--dead-zone yourself",
            o.sim.name()
        ));
    }
    Ok(Some(o))
}

/// The robot-only flags, taken out before the desk flags are parsed.
#[derive(Default)]
struct RobotArgs {
    config: Option<PathBuf>,
    record: Option<PathBuf>,
    frames: usize,
    minutes_given: bool,
}

fn split_robot_args(args: &[String]) -> Result<(RobotArgs, Vec<String>), String> {
    let mut r = RobotArgs {
        frames: 12_000,
        ..RobotArgs::default()
    };
    let mut rest = Vec::with_capacity(args.len());
    let mut i = 0;
    while i < args.len() {
        let a = args[i].as_str();
        match a {
            "--config" => r.config = Some(PathBuf::from(value(args, &mut i, a)?)),
            "--record-frames" => r.record = Some(PathBuf::from(value(args, &mut i, a)?)),
            "--frames" => {
                r.frames = number(value(args, &mut i, a)?, a, "a whole number")?;
                if r.frames == 0 {
                    return Err("--frames must be positive".into());
                }
            }
            _ => {
                r.minutes_given |= a == "--minutes";
                rest.push(args[i].clone());
            }
        }
        i += 1;
    }
    Ok((r, rest))
}

/// `--config` and `--record-frames`: the robot's own modes.
fn robot_main(r: RobotArgs, opts: &DeskOptions) -> ExitCode {
    let result = if let Some(out) = &r.record {
        match &r.config {
            Some(cfg) => record_robot_frames(cfg, out, r.frames),
            None => {
                eprintln!("dcoach-robot: recording {} frames of the Duckie simulator's exploring driver to {}", r.frames, out.display());
                dcoach_agent::frames::record_sim(r.frames, opts.seed, out)
            }
        }
        .map(|()| eprintln!("dcoach-robot: {} frames written to {}; train with `dcoach train-encoder --data {}`", r.frames, out.display(), out.display()))
    } else {
        run_robot(
            r.config.as_deref().unwrap_or(std::path::Path::new("")),
            opts,
            r.minutes_given,
        )
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("dcoach-robot: {e}");
            ExitCode::FAILURE
        }
    }
}

#[cfg(all(feature = "robot-config", feature = "camera-v4l", feature = "gamepad"))]
fn run_robot(cfg: &std::path::Path, opts: &DeskOptions, minutes_given: bool) -> Result<(), String> {
    let ro = dcoach_agent::robot::RobotOptions {
        seed: opts.seed,
        minutes: minutes_given.then_some(opts.minutes),
        save: opts.save.clone(),
        stop: Some(install_signals()),
        session: opts.session.clone(),
        batch_delay: opts.batch_delay_for(SimKind::Duckie),
        ..Default::default()
    };
    dcoach_agent::robot::run_robot(cfg, &ro)
}

#[cfg(not(all(feature = "robot-config", feature = "camera-v4l", feature = "gamepad")))]
fn run_robot(
    _cfg: &std::path::Path,
    _opts: &DeskOptions,
    _minutes_given: bool,
) -> Result<(), String> {
    Err("--config: this dcoach-robot was built without the robot drivers; build it with `cargo build --release -p dcoach-agent --bin dcoach-robot --features robot-drivers` (README: On the robot)".into())
}

#[cfg(all(feature = "robot-config", feature = "camera-v4l"))]
fn record_robot_frames(
    cfg: &std::path::Path,
    out: &std::path::Path,
    frames: usize,
) -> Result<(), String> {
    let c = dcoach_hw::config::load(cfg).map_err(|e| e.to_string())?;
    let cam = c.camera.ok_or_else(|| {
        format!(
            "{}: --record-frames needs a [camera] section",
            cfg.display()
        )
    })?;
    let camera = dcoach_hw::camera::V4lCamera::open(&cam).map_err(|e| e.to_string())?;
    eprintln!("dcoach-robot: recording {frames} frames (every second one) from {}; drive the robot around the track meanwhile", cam.device);
    let errors = dcoach_agent::frames::record_camera(camera, frames, 2, out, true)?;
    if errors > 0 {
        eprintln!("dcoach-robot: {errors} captures failed and were skipped");
    }
    Ok(())
}

#[cfg(not(all(feature = "robot-config", feature = "camera-v4l")))]
fn record_robot_frames(
    _cfg: &std::path::Path,
    _out: &std::path::Path,
    _frames: usize,
) -> Result<(), String> {
    Err("--record-frames --config: this dcoach-robot was built without the camera driver; build it with --features robot-drivers".into())
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if matches!(args.first().map(String::as_str), Some("-V" | "--version")) {
        println!(
            "dcoach-robot {} ({}, kernel {:?})",
            env!("CARGO_PKG_VERSION"),
            std::env::consts::ARCH,
            dcoach_agent::gemm::kernel()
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
    let (robot_args, args) = match split_robot_args(&args) {
        Ok(x) => x,
        Err(e) => {
            eprintln!("dcoach-robot: {e}");
            return ExitCode::from(2);
        }
    };
    let mut opts = match parse(&args) {
        Ok(Some(o)) => o,
        Ok(None) => {
            print!("{USAGE}");
            return ExitCode::SUCCESS;
        }
        Err(e) => {
            eprintln!("dcoach-robot: {e}");
            return ExitCode::from(2);
        }
    };
    if robot_args.config.is_some() || robot_args.record.is_some() {
        return robot_main(robot_args, &opts);
    }
    if opts.sim == SimKind::Duckie {
        // The main job keeps what it learned.
        if opts.save.is_none() {
            opts.save = Some(PathBuf::from("runs/duckie-policy.dcm"));
        }
        if opts.summary.is_none() {
            opts.summary = Some(PathBuf::from("runs/duckie-summary.json"));
        }
        for p in [&opts.save, &opts.summary].into_iter().flatten() {
            if let Some(d) = p.parent().filter(|d| !d.as_os_str().is_empty()) {
                let _ = std::fs::create_dir_all(d);
            }
        }
    }
    eprintln!(
        "dcoach-robot: {} with the simulated teacher, {} minutes, seed {}, p_err {}, buffer {}, {} clock",
        opts.sim.name(),
        opts.minutes,
        opts.seed,
        opts.p_err,
        if opts.use_buffer { "on" } else { "off" },
        if opts.realtime { "real" } else { "simulated" }
    );
    opts.session.stop = Some(install_signals());
    match desk::run(&opts) {
        Ok(r) => {
            let s = &r.summary;
            println!(
                "done: {} steps, {:.2} minutes, {} episodes, {} corrections; final policy {:.1} mean over {} episodes without teacher",
                s["steps"],
                r.report.run_seconds / 60.0,
                r.report.episodes.len(),
                s["corrections"],
                s["final_policy_mean"].as_f64().unwrap_or(0.0),
                r.final_returns.len()
            );
            println!(
                "tick work p50 {:.1} us, p99 {:.1} us, max {:.1} us; deadline overruns {}; allocations during ticks {}{}",
                s["tick_work_us"]["p50"].as_f64().unwrap_or(0.0),
                s["tick_work_us"]["p99"].as_f64().unwrap_or(0.0),
                s["tick_work_us"]["max"].as_f64().unwrap_or(0.0),
                s["deadline_overruns"],
                s["allocations_during_ticks"],
                if r.report.allocation_counting { "" } else { " (counting allocator not installed)" }
            );
            println!(
                "  of which sensing (camera or simulator, encoder) p50 {:.1} us, p99 {:.1} us; the rest (act, learn, record) p50 {:.1} us, p99 {:.1} us; learner {}",
                s["sense_us"]["p50"].as_f64().unwrap_or(0.0),
                s["sense_us"]["p99"].as_f64().unwrap_or(0.0),
                s["agent_work_us"]["p50"].as_f64().unwrap_or(0.0),
                s["agent_work_us"]["p99"].as_f64().unwrap_or(0.0),
                match s["config"]["batch_delay"].as_u64().unwrap_or(0) {
                    0 => "inline".to_string(),
                    d => format!(
                        "offload (D {d}; {} mini-batch jobs late, {:.1} ms waited)",
                        s["batch_overruns"],
                        s["batch_wait_us"].as_f64().unwrap_or(0.0) / 1e3
                    ),
                }
            );
            println!("weights sha256 {}", r.weights_sha256);
            if let Some(p) = &opts.save {
                println!("policy saved to {}", p.display());
            }
            if let Some(p) = &opts.summary {
                println!("summary written to {}", p.display());
            }
            let ss = &s["session"];
            if ss["stop"] == "Stopped" {
                println!("stopped by a signal; motors stopped");
            }
            if let Some(p) = ss["last_checkpoint"].as_str() {
                println!(
                    "checkpoint {p} at tick {} ({} written, snapshot max {:.1} us)",
                    ss["final_tick"],
                    ss["checkpoints_written"],
                    ss["snapshot_us"]["max"].as_f64().unwrap_or(0.0)
                );
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("dcoach-robot: {e}");
            ExitCode::FAILURE
        }
    }
}
