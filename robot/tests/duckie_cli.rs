//! The robot binary's Duckie desk run: per-episode track lines, the summary's
//! `track_fraction`, the saved policy; SIGTERM stops it with a checkpoint;
//! `--record-frames` writes the encoder's database; `--config` without the
//! drivers says how to build them.
#![cfg(feature = "desk")]

use dcoach_agent::checkpoint;
use dcoach_agent::session::list_checkpoints;
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::Duration;

const BIN: &str = env!("CARGO_BIN_EXE_dcoach-robot");

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dcoach-duckie-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn a_duckie_desk_run_reports_track_fractions_and_saves_the_policy() {
    let d = tmp("run");
    let (summary, policy) = (d.join("s.json"), d.join("p.dcm"));
    let out = Command::new(BIN)
        .current_dir(std::env::temp_dir())
        .args([
            "--sim",
            "duckie",
            "--task",
            "right-lane",
            "--encoder",
            "pooled",
            "--minutes",
            "0.75",
            "--seed",
            "2",
        ])
        .args(["--eval-episodes", "3"])
        .arg("--summary")
        .arg(&summary)
        .arg("--save")
        .arg(&policy)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    let lines: Vec<&str> = stdout
        .lines()
        .filter(|l| l.starts_with("episode"))
        .collect();
    assert!(
        !lines.is_empty()
            && lines
                .iter()
                .all(|l| l.contains("track") && l.contains('%') && l.contains("minute")),
        "{stdout}"
    );
    let s: serde_json::Value = serde_json::from_slice(&std::fs::read(&summary).unwrap()).unwrap();
    assert_eq!(s["env"], "duckie");
    assert_eq!(s["task"], "right-lane");
    assert_eq!(s["steps"], 1350);
    let eps = s["episodes"].as_array().unwrap();
    for e in eps {
        let f = e["track_fraction"].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&f), "{e}");
        for k in ["return", "steps", "corrections", "end_minute", "end"] {
            assert!(!e[k].is_null(), "episode field {k} missing: {e}");
        }
    }
    assert_eq!(s["allocations_during_ticks"], 0);
    assert_eq!(s["allocation_counting"], true);
    assert_eq!(s["final_track_fraction"].as_array().unwrap().len(), 3);
    let head = dcoach_agent::duckie::Policy::PARAMS * 4;
    assert!(std::fs::metadata(&policy).unwrap().len() as usize > head);
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn sigterm_stops_a_duckie_run_and_writes_a_checkpoint() {
    let d = tmp("term");
    let child = Command::new(BIN)
        .current_dir(std::env::temp_dir())
        .args([
            "--sim",
            "duckie",
            "--encoder",
            "pooled",
            "--realtime",
            "--minutes",
            "30",
            "--quiet",
            "--eval-episodes",
            "0",
        ])
        .args(["--checkpoint-every", "0"])
        .arg("--checkpoint-dir")
        .arg(d.join("ck"))
        .arg("--summary")
        .arg(d.join("s.json"))
        .arg("--save")
        .arg(d.join("p.dcm"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(2500));
    let st = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{:?} {}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("stopped by a signal; motors stopped"),
        "{text}"
    );
    let s: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("s.json")).unwrap()).unwrap();
    assert_eq!(s["session"]["stop"], "Stopped");
    let ticks = s["steps"].as_u64().unwrap();
    assert!(ticks > 10 && ticks < 30 * 60 * 30, "{ticks}");
    let files = list_checkpoints(&d.join("ck")).unwrap();
    assert!(!files.is_empty(), "a checkpoint must be written on SIGTERM");
    let info = checkpoint::inspect(&std::fs::read(&files[0].1).unwrap()).unwrap();
    assert_eq!(info.meta.tick, ticks, "the checkpoint holds the last tick");
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn record_frames_writes_the_encoder_database() {
    let d = tmp("rec");
    let p = d.join("frames.npy");
    let out = Command::new(BIN)
        .current_dir(std::env::temp_dir())
        .arg("--record-frames")
        .arg(&p)
        .args(["--frames", "40"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let b = std::fs::read(&p).unwrap();
    let hl = u16::from_le_bytes([b[8], b[9]]) as usize;
    assert!(std::str::from_utf8(&b[10..10 + hl])
        .unwrap()
        .contains("(40, 64, 64)"));
    assert_eq!(b.len(), 10 + hl + 40 * 4096 * 4);
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn config_without_drivers_or_with_a_bad_file_is_refused_clearly() {
    let d = tmp("cfg");
    let out = Command::new(BIN)
        .current_dir(std::env::temp_dir())
        .arg("--config")
        .arg(d.join("missing.toml"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    // A desk build names the driver features; a driver build names the file.
    assert!(
        err.contains("--features drivers") || err.contains("missing.toml"),
        "{err}"
    );
    std::fs::remove_dir_all(&d).ok();
}
