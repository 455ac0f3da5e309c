//! `dcoach log export LOG --csv|--jsonl`: a session log as a table.

use clap::{Args as ClapArgs, Subcommand};
use dcoach_agent::session_log::{end_name, flags, LogEntry, SessionLog};
use serde_json::json;
use std::io::Write;
use std::path::PathBuf;

/// Arguments of `dcoach log`.
#[derive(ClapArgs)]
pub struct Args {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Write every tick (CSV) or every record (JSON lines).
    Export(ExportArgs),
}

#[derive(ClapArgs)]
struct ExportArgs {
    /// A session log directory (its newest session) or one segment file.
    log: PathBuf,
    /// One row per tick: t, time, state, action, h, flags, reward, work.
    #[arg(long, conflicts_with = "jsonl", required_unless_present = "jsonl")]
    csv: bool,
    /// One JSON object per record (start, tick, episode, checkpoint, end).
    #[arg(long)]
    jsonl: bool,
    /// Output file (default: standard output).
    #[arg(long, short)]
    out: Option<PathBuf>,
}

/// Runs `dcoach log ...`.
pub fn run(a: Args) -> Result<(), String> {
    let Cmd::Export(e) = a.cmd;
    let log = SessionLog::open(&e.log)?;
    let mut out: Box<dyn Write> = match &e.out {
        Some(p) => Box::new(std::io::BufWriter::new(
            std::fs::File::create(p).map_err(|err| format!("--out {}: {err}", p.display()))?,
        )),
        None => Box::new(std::io::BufWriter::new(std::io::stdout().lock())),
    };
    let io = |r: std::io::Result<()>| r.map_err(|err| format!("writing the export: {err}"));
    if e.csv {
        let first = log.ticks().next();
        let (s, a) = first
            .map(|t| (t.state.len(), t.action.len()))
            .unwrap_or((0, 0));
        let mut head = vec!["t".to_string(), "time_s".into()];
        head.extend((0..s).map(|i| format!("s{i}")));
        head.extend((0..a).map(|i| format!("a{i}")));
        head.extend((0..a).map(|i| format!("h{i}")));
        head.extend(
            [
                "held",
                "events",
                "learning",
                "sense_failed",
                "estopped",
                "corrected",
                "updates",
                "reward",
                "end",
                "prev_work_us",
            ]
            .map(String::from),
        );
        io(writeln!(out, "{}", head.join(",")))?;
        for t in log.ticks() {
            let mut row = vec![
                t.t.to_string(),
                format!("{:.6}", t.deadline_ns as f64 * 1e-9),
            ];
            row.extend(
                t.state
                    .iter()
                    .chain(&t.action)
                    .chain(&t.h)
                    .map(|v| format!("{v:?}")),
            );
            row.push(t.held.to_string());
            row.push(t.events.to_string());
            for f in [
                flags::LEARNING,
                flags::SENSE_FAILED,
                flags::ESTOPPED,
                flags::CORRECTED,
            ] {
                row.push(((t.flags & f != 0) as u8).to_string());
            }
            row.push(t.updates.to_string());
            row.push(format!("{:?}", t.reward));
            row.push(if t.end.is_some() {
                end_name(t.end).into()
            } else {
                String::new()
            });
            row.push(format!("{:.3}", t.prev_work_ns as f64 / 1e3));
            io(writeln!(out, "{}", row.join(",")))?;
        }
    } else {
        for e in log.entries() {
            let v = match e {
                LogEntry::Start(v) => json!({"kind": "start", "start": v}),
                LogEntry::Tick(t) => {
                    let mut v = json!({
                        "kind": "tick", "t": t.t, "deadline_ns": t.deadline_ns, "stamp_ns": t.stamp_ns,
                        "sequence": t.sequence, "state": t.state, "action": t.action, "h": t.h,
                        "held": t.held, "events": t.events, "flags": t.flags, "updates": t.updates,
                        "reward": t.reward, "end": t.end.map(|_| end_name(t.end)), "prev_work_ns": t.prev_work_ns,
                    });
                    // A mirrored correction's twin (Car Racing, --mirror on).
                    if let Some((state, sign)) = &t.twin {
                        v["twin"] = json!({"state": state, "sign": sign});
                    }
                    v
                }
                LogEntry::Episode(ep) => json!({
                    "kind": "episode", "index": ep.index, "return": ep.ret, "steps": ep.steps,
                    "corrections": ep.corrections, "end_minute": ep.end_minute,
                    "end": end_name(ep.end), "progress": ep.progress,
                }),
                LogEntry::Checkpoint(v) => json!({"kind": "checkpoint", "checkpoint": v}),
                LogEntry::End(v) => json!({"kind": "end", "end": v}),
                LogEntry::Dropped(n) => json!({"kind": "dropped", "count": n}),
                LogEntry::Score(v) => json!({"kind": "score", "score": v}),
                LogEntry::Damaged { at, skipped } => {
                    json!({"kind": "damaged", "at_byte": at, "bytes_skipped": skipped})
                }
            };
            io(writeln!(out, "{v}"))?;
        }
    }
    io(out.flush())?;
    // Everything readable is out; a damaged log is said, and fails the command.
    let damage = log.damage();
    for d in &damage {
        eprintln!("dcoach log export: {d}");
    }
    match damage.len() {
        0 => Ok(()),
        n => Err(format!(
            "the log is damaged in {n} place(s) (above); every record that reads was exported"
        )),
    }
}
