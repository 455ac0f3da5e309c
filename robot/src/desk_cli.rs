//! The desk flags of `dcoach-robot` (feature `desk`): the simulated world,
//! its teacher and the learner's overrides, parsed into [`DeskOptions`];
//! and the desk run's closing lines.

use crate::{number, value, Common};
use dcoach_agent::desk::{self, DeskOptions, SimKind};
use dcoach_agent::optim::OptimizerKind;
use std::path::PathBuf;
use std::process::ExitCode;

/// `on` or `off`, the value of `flag`.
fn on_off(s: &str, flag: &str) -> Result<bool, String> {
    match s {
        "on" => Ok(true),
        "off" => Ok(false),
        v => Err(format!("{flag}: \"{v}\" is neither on nor off")),
    }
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

/// The desk flags in `args` (what [`crate::Common`] left), with `common` applied.
pub fn parse(args: &[String], common: &Common) -> Result<DeskOptions, String> {
    let mut o = DeskOptions {
        sim: SimKind::Duckie,
        ..DeskOptions::default()
    };
    let mut i = 0;
    while i < args.len() {
        let a = args[i].as_str();
        match a {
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
            other => return Err(format!("unknown argument \"{other}\" (see --help)")),
        }
        i += 1;
    }
    o.eval_threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    o.seed = common.seed;
    o.minutes = common.minutes;
    o.save = common.save.clone();
    o.summary = common.summary.clone();
    o.print_episodes = common.print_episodes;
    o.session = common.session.clone();
    o.learner = common.learner;
    o.batch_delay = common.batch_delay;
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
    if o.refined && o.sim != SimKind::CarRacing {
        return Err(format!(
            "--settings refined is defined for --sim car-racing only (this run is {}); drop the flag or set --error-magnitude/--buffer-capacity/--dead-zone yourself",
            o.sim.name()
        ));
    }
    Ok(o)
}

/// Runs the desk world `opts` names and prints its closing lines.
pub fn run(mut opts: DeskOptions, stop: &'static std::sync::atomic::AtomicBool) -> ExitCode {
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
    opts.session.stop = Some(stop);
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
