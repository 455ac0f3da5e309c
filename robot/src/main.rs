//! `dcoach-robot`: the D-COACH agent on the robot or, with `--sim`, on a
//! simulated HAL with a simulated teacher.

use clap::{CommandFactory, FromArgMatches};
use dcoach_agent::alloc_count::CountingAllocator;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};

mod cli;
#[cfg(feature = "desk")]
mod desk_cli;
#[cfg(feature = "desk")]
use dcoach_robot::recipe;

use cli::{Cli, Command, RunArgs};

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

/// `--config` and `--record-frames`: the robot's own modes.
fn robot_main(r: &RunArgs) -> ExitCode {
    let result = if let Some(out) = &r.record_frames {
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
            if e.starts_with(dcoach_robot::robot::NOT_KEPT) {
                ExitCode::from(dcoach_robot::robot::EXIT_NOT_KEPT)
            } else {
                ExitCode::FAILURE
            }
        }
    }
}

#[cfg(feature = "desk")]
fn record_sim_frames(r: &RunArgs, out: &std::path::Path) -> Result<(), String> {
    eprintln!(
        "dcoach-robot: recording {} frames of the Duckie simulator's exploring driver to {}",
        r.frames,
        out.display()
    );
    dcoach_robot::frames::record_sim(r.frames, r.seed, out)
}

#[cfg(not(feature = "desk"))]
fn record_sim_frames(_r: &RunArgs, _out: &std::path::Path) -> Result<(), String> {
    Err("--record-frames without --config records the Duckie simulator, which this robot build does not link; add --config robot.toml to record the robot's camera".into())
}

#[cfg(all(feature = "camera-v4l", feature = "gamepad"))]
fn run_robot(cfg: &std::path::Path, r: &RunArgs) -> Result<(), String> {
    let ro = dcoach_robot::robot::RobotOptions {
        seed: r.seed,
        minutes: r.minutes,
        save: r.save.clone(),
        stop: Some(install_signals()),
        session: r.session(),
        batch_delay: dcoach_agent::offload::LearnerMode::batch_delay(
            r.learner,
            r.batch_delay,
            dcoach_agent::offload::LearnerMode::Offload,
        ),
        ..Default::default()
    };
    dcoach_robot::robot::run_robot(cfg, &ro)
}

#[cfg(not(all(feature = "camera-v4l", feature = "gamepad")))]
fn run_robot(_cfg: &std::path::Path, _r: &RunArgs) -> Result<(), String> {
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

/// The desk flags given on the command line (a robot run refuses them).
#[cfg(feature = "desk")]
fn desk_flags_given(m: &clap::ArgMatches) -> Vec<String> {
    use clap::Args;
    let desk = desk_cli::DeskArgs::augment_args(clap::Command::new("desk"));
    desk.get_arguments()
        .filter(|a| {
            m.value_source(a.get_id().as_str()) == Some(clap::parser::ValueSource::CommandLine)
        })
        .map(|a| format!("--{}", a.get_long().unwrap_or(a.get_id().as_str())))
        .collect()
}

#[cfg(not(feature = "desk"))]
fn desk_flags_given(_m: &clap::ArgMatches) -> Vec<String> {
    Vec::new()
}

/// A desk run (the default build) or, in the robot build, the refusal.
#[cfg(feature = "desk")]
fn desk_main(cli: &Cli) -> ExitCode {
    match cli.desk.options(&cli.run) {
        Ok(opts) if cli.desk.print_settings => {
            print!("{}", recipe::to_toml(&dcoach_agent::desk::resolved(&opts)));
            ExitCode::SUCCESS
        }
        Ok(opts) => desk_cli::run(opts, cli.desk.out.clone(), install_signals()),
        Err(e) => {
            eprintln!("dcoach-robot: {e}");
            ExitCode::from(2)
        }
    }
}

#[cfg(not(feature = "desk"))]
fn desk_main(_cli: &Cli) -> ExitCode {
    eprintln!("dcoach-robot: this is the robot build, without the simulated worlds: give --config robot.toml (see --help)");
    ExitCode::from(2)
}

/// The control rates `bench` judges the tick fits against: Duckie's from
/// `--config robot.toml` when given (taken out of `args`), else the
/// simulated worlds' (none in the robot build).
fn bench_rates(
    args: &[String],
) -> Result<(dcoach_agent::bench::ControlRates, Vec<String>), String> {
    #[cfg(feature = "desk")]
    let mut rates = dcoach_agent::bench::ControlRates::of_worlds();
    #[cfg(not(feature = "desk"))]
    let mut rates = dcoach_agent::bench::ControlRates::default();
    let mut rest = Vec::with_capacity(args.len());
    let mut it = args.iter();
    while let Some(a) = it.next() {
        if a == "--config" {
            let path = it.next().ok_or("bench --config needs robot.toml's path")?;
            let cfg = dcoach_robot::config::load(path).map_err(|e| e.to_string())?;
            rates.duckie_hz = Some(cfg.tick_rate_hz);
        } else {
            rest.push(a.clone());
        }
    }
    Ok((rates, rest))
}

/// The command line, a `--settings FILE.toml` replaced by the file's flags.
#[cfg(feature = "desk")]
fn command_line() -> Result<Vec<String>, String> {
    recipe::expand(std::env::args().collect())
}

#[cfg(not(feature = "desk"))]
fn command_line() -> Result<Vec<String>, String> {
    Ok(std::env::args().collect())
}

fn main() -> ExitCode {
    let args = match command_line() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("dcoach-robot: {e}");
            return ExitCode::from(2);
        }
    };
    let matches = match Cli::command().try_get_matches_from(args) {
        Ok(m) => m,
        Err(e) => {
            if !cfg!(feature = "desk") && e.kind() == clap::error::ErrorKind::UnknownArgument {
                eprintln!("dcoach-robot: this is the robot build (--no-default-features --features drivers), without the simulated worlds; --sim and the desk flags need the default build (`cargo run --release -- --help`)");
            }
            e.exit()
        }
    };
    let cli = match Cli::from_arg_matches(&matches) {
        Ok(c) => c,
        Err(e) => e.exit(),
    };
    if cli.version {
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
    if let Some(Command::Bench { args }) = &cli.command {
        return match bench_rates(args)
            .and_then(|(rates, rest)| dcoach_agent::bench::main_with(&rest, rates))
        {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("dcoach-robot: {e}");
                ExitCode::from(2)
            }
        };
    }
    if let Err(e) = cli.run.check() {
        eprintln!("dcoach-robot: {e}");
        return ExitCode::from(2);
    }
    if cli.run.config.is_some() || cli.run.record_frames.is_some() {
        let given = desk_flags_given(&matches);
        if !given.is_empty() {
            eprintln!(
                "dcoach-robot: {}: not a flag of a robot run (--config, --record-frames); drop it (see --help)",
                given.join(", ")
            );
            return ExitCode::from(2);
        }
        return robot_main(&cli.run);
    }
    desk_main(&cli)
}
