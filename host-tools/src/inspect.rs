//! `dcoach inspect FILE`: what a model, checkpoint or session log holds.

use clap::Args as ClapArgs;
use dcoach_agent::checkpoint;
use dcoach_agent::files::{params_sha256, read_bounded, MAX_LOG_SEGMENT_BYTES, MAX_MODEL_BYTES};
use dcoach_agent::model;
use dcoach_agent::session_log::{self, LogEntry};
use std::path::{Path, PathBuf};

/// Arguments of `dcoach inspect`.
#[derive(ClapArgs)]
pub struct Args {
    /// A model (.dcm), checkpoint (.dck) or session log (.dlog) file, a log
    /// directory, or a checkpoint directory (its newest valid checkpoint).
    file: PathBuf,
}

/// The newest checkpoint in `dir` whose CRC and header check out
/// (`--checkpoint-dir`'s `ckpt-<sequence>.dck` files), with the bytes read
/// to check it, saying on stderr which newer ones it passed over; an error
/// names the folder and what is wrong.
pub fn newest_checkpoint(dir: &Path) -> Result<(PathBuf, Vec<u8>), String> {
    let files = dcoach_agent::session::list_checkpoints(dir)
        .map_err(|e| format!("{}: {e}", dir.display()))?;
    if files.is_empty() {
        return Err(format!(
            "{}: no ckpt-<sequence>.dck files: name a checkpoint file, or the folder a run's --checkpoint-dir wrote",
            dir.display()
        ));
    }
    for (_, path) in files {
        let checked = read_bounded(&path, MAX_MODEL_BYTES)
            .map_err(|e| e.to_string())
            .and_then(|b| {
                checkpoint::inspect(&b)
                    .map(|_| b)
                    .map_err(|e| e.to_string())
            });
        match checked {
            Ok(bytes) => return Ok((path, bytes)),
            Err(e) => eprintln!("note: {} passed over: {e}", path.display()),
        }
    }
    Err(format!(
        "{}: every checkpoint is damaged (each named above)",
        dir.display()
    ))
}

/// Whether `dir` holds checkpoints and no session log.
fn is_checkpoint_dir(dir: &Path) -> bool {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return false;
    };
    let (mut dck, mut dlog) = (false, false);
    for e in rd.flatten() {
        match e.path().extension().and_then(|x| x.to_str()) {
            Some("dck") => dck = true,
            Some("dlog") => dlog = true,
            _ => {}
        }
    }
    dck && !dlog
}

/// One model file, or each part of a pixel-policy bundle (encoder, head,
/// deployment record) in turn.
fn inspect_model(bytes: &[u8]) -> Result<(), String> {
    println!("dcoach model file, format {}", model::FORMAT_VERSION);
    let mut rest = bytes;
    let (mut parts, mut records) = (0, 0);
    while !rest.is_empty() {
        let len = model::declared_len(rest)
            .map_err(|e| {
                format!(
                    "part {} at byte {}: {e}",
                    parts + 1,
                    bytes.len() - rest.len()
                )
            })?
            .min(rest.len());
        let part = &rest[..len];
        let shape = model::read_shape(part).map_err(|e| {
            format!(
                "part {} at byte {}: {e}",
                parts + 1,
                bytes.len() - rest.len()
            )
        })?;
        if shape.kind == model::ModelKind::Deployment {
            let code = shape.dims().first().copied().unwrap_or(u32::MAX);
            let what = match model::Deployment::from_code(code) {
                Some(model::Deployment::Symmetric) => {
                    "driven made left-right symmetric (the mean of its action and its mirrored action on the mirrored view)"
                }
                Some(model::Deployment::Alone) => "driven as the network alone",
                None => return Err(model::ModelError::UnknownDeployment { code }.to_string()),
            };
            println!("  deployment record: {what}");
        } else if shape.kind == model::ModelKind::TrainedFor {
            let code = shape.dims().first().copied().unwrap_or(0);
            records += 1;
            match model::TrainedFor::from_code(code) {
                Some(t) => println!("  trained for {} ({})", t.name(), t.frames()),
                None => {
                    return Err(format!(
                        "a trained-for record of unknown code {code}; use a matching dcoach"
                    ))
                }
            }
        } else {
            let n = (len - shape.file_len(0)) / 4;
            let mut p = vec![0f32; n];
            model::read_model(part, &shape, &mut p).map_err(|e| e.to_string())?;
            println!("  {shape}, {n} parameters, {len} bytes");
            println!("  params_sha256 {}", params_sha256(&p));
        }
        parts += 1;
        rest = &rest[len..];
    }
    // An encoder and its trained-for record are one file, not a bundle.
    if parts - records > 1 {
        println!("  a bundle of {parts} parts, {} bytes", bytes.len());
    }
    Ok(())
}

fn inspect_checkpoint(bytes: &[u8]) -> Result<(), String> {
    let i = checkpoint::inspect(bytes).map_err(|e| e.to_string())?;
    let mut p = vec![0f32; i.preset.params()];
    checkpoint::read_policy(bytes, &mut p).map_err(|e| e.to_string())?;
    println!(
        "dcoach checkpoint, format {} (valid, CRC checked; this build writes {})",
        i.version,
        checkpoint::FORMAT_VERSION
    );
    println!(
        "  {}, {} parameters, {} bytes",
        i.preset,
        i.preset.params(),
        i.file_len
    );
    println!(
        "  session: tick {}, episode {}, seed {}, sequence {}, resumed {} times, learning {}, written at unix ms {}",
        i.meta.tick, i.meta.episode, i.meta.seed, i.meta.sequence, i.meta.resumes,
        if i.meta.learning { "on" } else { "paused" }, i.meta.unix_ms
    );
    println!(
        "  learner: {:?} lr {}, optimiser steps {}, corrections {}, single updates {}, batch updates {}, weight average over {} steps, twins in the immediate step from step {}, labels down to {:?} below the lower bounds, {} head(s), {}",
        i.config.optimizer.kind, i.config.optimizer.lr, i.optimizer.steps, i.stats.corrections,
        i.stats.single_updates, i.stats.batch_updates, i.config.average_ticks,
        i.config.twin_immediate_after,
        &i.config.label_low_slack[..i.preset.a as usize],
        i.config.heads.max(1),
        // One head, or no turns: the first drives (`Learner::driver`).
        match (i.config.heads, i.config.turn_episodes) {
            (0 | 1, _) | (_, 0) => "the first driving".to_string(),
            (_, n) => format!("taking turns driving, {n} episode(s) each"),
        }
    );
    println!(
        "  mini-batch steps: {}",
        match (i.config.batch_delay, i.deferred_jobs) {
            (0, _) => "inline (taken in the tick that draws them)".to_string(),
            (d, jobs) => format!(
                "offload, added {d} ticks after they are drawn ({} job(s) in flight held here)",
                jobs.unwrap_or(0)
            ),
        }
    );
    let cap = match i.config.buffer_capacity as usize {
        0 => i.preset.k as usize,
        c => c.min(i.preset.k as usize),
    };
    println!(
        "  buffer: {} of {} pairs ({} ever appended; the type holds {})",
        i.buffer_len, cap, i.buffer_appended, i.preset.k
    );
    println!("  params_sha256 {}", params_sha256(&p));
    Ok(())
}

fn inspect_log(path: &std::path::Path) -> Result<(), String> {
    let log = session_log::SessionLog::open(path)?;
    let start = log.start().cloned().unwrap_or_default();
    println!("dcoach session log, format {}", session_log::FORMAT_VERSION);
    for (f, s) in log.files.iter().zip(&log.segments) {
        let size = std::fs::metadata(f).map(|m| m.len()).unwrap_or(0);
        println!(
            "  segment {} {}: {} records, {} bytes",
            s.index,
            f.display(),
            s.entries
                .iter()
                .filter(|e| !matches!(e, LogEntry::Damaged { .. }))
                .count(),
            size,
        );
    }
    let damage = log.damage();
    for d in &damage {
        println!("  DAMAGE: {d}");
    }
    println!(
        "  preset {}, seed {}, recorded on {}, starts at tick {}{}",
        start["preset"],
        start["seed"],
        start["arch"],
        start["start"]["tick"],
        if start["start"]["resumed_from"].is_null() {
            String::new()
        } else {
            format!(", resumed from {}", start["start"]["resumed_from"]["file"])
        }
    );
    let (mut ticks, mut eps, mut corr, mut ck, mut dropped) = (0u64, 0u64, 0u64, 0u64, 0u64);
    let (mut first, mut last) = (None, 0u64);
    for e in log.entries() {
        match e {
            LogEntry::Tick(t) => {
                ticks += 1;
                first.get_or_insert(t.t);
                last = t.t;
                if t.flags & session_log::flags::CORRECTED != 0 {
                    corr += 1;
                }
            }
            LogEntry::Episode(_) => eps += 1,
            LogEntry::Checkpoint(_) => ck += 1,
            LogEntry::Dropped(n) => dropped += n,
            _ => {}
        }
    }
    println!(
        "  {ticks} ticks ({}..{last}), {eps} episodes, {corr} corrections, {ck} checkpoints written, {dropped} records dropped",
        first.unwrap_or(0)
    );
    match log.end() {
        Some(e) => println!(
            "  ended: {} after {} ticks, weights_sha256 {}",
            e["stop"], e["ticks"], e["weights_sha256"]
        ),
        None if damage.is_empty() => {
            println!("  no end record: the session did not close cleanly (crash, power loss)")
        }
        None => println!(
            "  no end record: the session did not close cleanly, or its end is in the damage above"
        ),
    }
    Ok(())
}

/// Runs `dcoach inspect`.
pub fn run(a: Args) -> Result<(), String> {
    let name = a.file.display().to_string();
    if a.file.is_dir() && is_checkpoint_dir(&a.file) {
        let (newest, bytes) = newest_checkpoint(&a.file)?;
        println!("{}", newest.display());
        return inspect_checkpoint(&bytes).map_err(|e| format!("{}: {e}", newest.display()));
    }
    if a.file.is_dir() {
        return inspect_log(&a.file).map_err(|e| format!("{name}: {e}"));
    }
    // No dcoach file is larger (a log is read segment by segment below).
    let bytes = read_bounded(&a.file, MAX_LOG_SEGMENT_BYTES).map_err(|e| format!("{name}: {e}"))?;
    let r = if bytes.starts_with(&model::MAGIC) {
        inspect_model(&bytes)
    } else if bytes.starts_with(&checkpoint::MAGIC) {
        inspect_checkpoint(&bytes)
    } else if bytes.starts_with(&session_log::MAGIC) {
        inspect_log(&a.file)
    } else {
        Err("not a dcoach model, checkpoint or session log (unknown magic)".into())
    };
    r.map_err(|e| format!("{name}: {e}"))
}
