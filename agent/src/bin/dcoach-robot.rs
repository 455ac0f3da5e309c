//! `dcoach-robot`: the D-COACH agent on the robot or, with `--sim`, on a
//! simulated HAL with a simulated teacher.

use dcoach_agent::alloc_count::CountingAllocator;
use dcoach_agent::desk::{self, DeskOptions, SimKind};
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
    dcoach-robot [--sim cartpole] [--teacher simulated] [OPTIONS]

OPTIONS:
    --sim WORLD        simulated world: cartpole (default), car-racing (pixels)
    --encoder MODEL    frozen encoder for worlds seen through a camera
                       (car-racing; `dcoach train-encoder` writes one)
    --teacher KIND     simulated (default): the world's privileged controller
                       wrapped in the paper's feedback model
    --minutes M        teaching time, minutes (default 10)
    --seed S           seed of every random stream (default 0)
    --p-err P          probability that a correction is wrong (default 0)
    --alpha A          feedback probability at the start (default 0.6)
    --tau T            feedback decay per step (default: the preset's)
    --lr LR            learning rate (default: the preset's, 0.003)
    --no-buffer        the paper's ablation: no correction buffer
    --adam             Adam instead of the preset's plain SGD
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

SIGTERM or SIGINT stops the motors, writes a checkpoint and exits; a second
signal exits at once.
    -h, --help         this text
";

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

fn parse(args: &[String]) -> Result<Option<DeskOptions>, String> {
    let mut o = DeskOptions::default();
    let mut i = 0;
    while i < args.len() {
        let a = args[i].as_str();
        match a {
            "-h" | "--help" => return Ok(None),
            "--sim" => o.sim = SimKind::parse(value(args, &mut i, a)?)?,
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
            "--adam" => o.adam = true,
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
    Ok(Some(o))
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let opts = match parse(&args) {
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
    eprintln!(
        "dcoach-robot: {} with the simulated teacher, {} minutes, seed {}, p_err {}, buffer {}, {} clock",
        opts.sim.name(),
        opts.minutes,
        opts.seed,
        opts.p_err,
        if opts.use_buffer { "on" } else { "off" },
        if opts.realtime { "real" } else { "simulated" }
    );
    let mut opts = opts;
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
            println!("weights sha256 {}", r.weights_sha256);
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
