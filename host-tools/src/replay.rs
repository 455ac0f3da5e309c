//! `dcoach replay LOG`: re-runs the learner on a session log's inputs and
//! checks the final weights against the session's and a checkpoint's.

use clap::Args as ClapArgs;
use dcoach_agent::preset::cartpole;
use dcoach_agent::replay::{replay_with, ReplayOutcome};
use dcoach_agent::session_log::SessionLog;
use std::path::PathBuf;

/// Arguments of `dcoach replay`.
#[derive(ClapArgs)]
pub struct Args {
    /// A session log directory (its newest session) or one segment file.
    log: PathBuf,
    /// A checkpoint of the session to compare with at its tick (e.g. the
    /// robot's last), or a checkpoint folder: its newest valid one.
    #[arg(long)]
    checkpoint: Option<PathBuf>,
    /// The checkpoint the session resumed from (needed when it resumed).
    #[arg(long)]
    from: Option<PathBuf>,
}

/// The bytes of the file `p` names (a folder: its newest valid checkpoint).
fn read(p: &Option<PathBuf>, flag: &str) -> Result<Option<Vec<u8>>, String> {
    p.as_ref()
        .map(|p| {
            if p.is_dir() {
                let (f, bytes) =
                    crate::inspect::newest_checkpoint(p).map_err(|e| format!("{flag} {e}"))?;
                println!("{flag}: {}", f.display());
                return Ok(bytes);
            }
            dcoach_agent::files::read_bounded(p, dcoach_agent::files::MAX_MODEL_BYTES)
                .map_err(|e| format!("{flag} {}: {e}", p.display()))
        })
        .transpose()
}

/// Replays a log of any known preset.
pub fn replay_any(
    log: &SessionLog,
    from: Option<&[u8]>,
    check: Option<&[u8]>,
) -> Result<ReplayOutcome, String> {
    let start = log.start().ok_or("the log has no start record")?;
    let preset = start["preset"].as_str().unwrap_or("");
    let bar = indicatif::ProgressBar::new(log.ticks().count() as u64);
    if let Ok(style) =
        indicatif::ProgressStyle::with_template("replay {bar:40} {pos}/{len} ticks, eta {eta}")
    {
        bar.set_style(style);
    }
    let progress = |n: u64| bar.set_position(n);
    let progress: &(dyn Fn(u64) + Sync) = &progress;
    use cartpole as c;
    use dcoach_agent::duckie as d;
    use dcoach_agent::preset::car_racing as r;
    let outcome = match preset {
        "cartpole" => {
            replay_with::<{ c::S }, { c::H1 }, { c::H2 }, { c::A }, { c::K }, 0>(log, preset, from, check, progress)
        }
        // Heads of the latent alone, or of the latent and its motion.
        "car-racing" if start["shape"][0].as_u64() == Some(r::MOTION_S as u64) => {
            replay_with::<{ r::MOTION_S }, { r::H1 }, { r::H2 }, { r::A }, { r::K }, { r::EXTRA_HEADS }>(log, preset, from, check, progress)
        }
        "car-racing" => {
            replay_with::<{ r::S }, { r::H1 }, { r::H2 }, { r::A }, { r::K }, { r::EXTRA_HEADS }>(log, preset, from, check, progress)
        }
        "duckie" => {
            replay_with::<{ d::S }, { d::H1 }, { d::H2 }, { d::A }, { d::K }, 0>(log, preset, from, check, progress)
        }
        other => Err(format!(
            "the log is of preset \"{other}\", which this build cannot replay (known: cartpole, car-racing, duckie)"
        )),
    };
    bar.finish_and_clear();
    outcome
}

/// Runs `dcoach replay`.
pub fn run(a: Args) -> Result<(), String> {
    let log = SessionLog::open(&a.log)?;
    let from = read(
        &a.from.clone().or_else(|| log.resumed_from_copy()),
        "--from",
    )?;
    let check = read(&a.checkpoint, "--checkpoint")?;
    let out = replay_any(&log, from.as_deref(), check.as_deref())?;
    let start = log.start().cloned().unwrap_or_default();
    println!(
        "replay: {} ticks of {} ({} segment file(s)) from {}, recorded on {}; {} learning steps, {} corrections",
        out.ticks,
        start["preset"].as_str().unwrap_or("?"),
        log.files.len(),
        out.started_from,
        start["arch"].as_str().unwrap_or("?"),
        out.learned,
        out.corrections
    );
    if let Some(c) = &out.log_cut {
        println!("note: the log ends early: {c} (replayed up to there)");
    }
    if let Some(d) = &out.damaged {
        println!(
            "DAMAGED: {d}; replayed the {} ticks before the damage, not past it",
            out.ticks
        );
    }
    if out.action_mismatches == 0 && out.report_mismatches == 0 {
        println!("actions: every logged action reproduced bit for bit");
    } else {
        println!(
            "actions: {} actions and {} learner reports differ, first at tick {}",
            out.action_mismatches,
            out.report_mismatches,
            out.first_mismatch.unwrap_or(0)
        );
    }
    println!("weights_sha256 {}", out.weights_sha256);
    match &out.logged_sha256 {
        Some(s) if *s == out.weights_sha256 => println!("session end record: {s} (identical)"),
        Some(s) => println!("session end record: {s} (DIFFERENT)"),
        None => println!("session end record: none (the session did not close cleanly)"),
    }
    if let Some((tick, same)) = out.checkpoint {
        println!(
            "checkpoint {}: tick {tick}, policy {}",
            a.checkpoint
                .as_ref()
                .map(|p| p.display().to_string())
                .unwrap_or_default(),
            if same {
                "identical bit for bit"
            } else {
                "DIFFERENT"
            }
        );
    }
    if out.exact() {
        println!("replay: EXACT");
        Ok(())
    } else if out.damaged.is_some() {
        Err("replay: NOT EXACT: the log is damaged, so the session cannot be followed to its end (the lines above say where)".into())
    } else {
        Err("replay: the replayed learner differs from the session".into())
    }
}
