//! Crash safety of the robot binary: SIGKILL at random moments, damaged
//! checkpoint files, another preset's checkpoint, SIGTERM.
#![cfg(feature = "desk")]

use dcoach_agent::checkpoint;
use dcoach_agent::session::list_checkpoints;
use dcoach_agent::session_log::SessionLog;
use rand::{RngExt, SeedableRng};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

const BIN: &str = env!("CARGO_BIN_EXE_dcoach-robot");

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dcoach-crash-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The newest checkpoint that is valid, checked independently of the binary.
fn newest_valid(dir: &Path) -> Option<(PathBuf, u64)> {
    list_checkpoints(dir)
        .unwrap()
        .into_iter()
        .find_map(|(_, p)| {
            let b = std::fs::read(&p).ok()?;
            checkpoint::inspect(&b).ok().map(|i| (p, i.meta.tick))
        })
}

fn robot(dir: &Path, extra: &[&str]) -> Command {
    let mut c = Command::new(BIN);
    // Outside the checkout: the run folder goes under the working directory.
    c.current_dir(dir);
    c.args([
        "--sim",
        "cartpole",
        "--seed",
        "11",
        "--quiet",
        "--eval-episodes",
        "0",
        "--keep",
        "3",
    ])
    .arg("--checkpoint-dir")
    .arg(dir.join("ck"))
    .arg("--log")
    .arg(dir.join("log"))
    .args(extra);
    c
}

#[test]
fn sigkill_at_50_random_moments_never_loses_more_than_one_interval() {
    let d = tmp("kill");
    // Real clock, 22.5 Hz: a checkpoint every 0.5 s is every 12 ticks.
    let every_ticks = (0.5f64 * 22.5).ceil() as u64;
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(2026);
    let mut worst_lost = 0u64;
    let mut resumes = 0;
    for round in 0..50 {
        let before = newest_valid(&d.join("ck"));
        let err_path = d.join(format!("stderr-{round}"));
        let mut child = robot(
            &d,
            &["--realtime", "--minutes", "60", "--checkpoint-every", "0.5"],
        )
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(&err_path).unwrap())
        .spawn()
        .unwrap();
        let ms = rng.random_range(150..1300u64);
        std::thread::sleep(Duration::from_millis(ms));
        child.kill().unwrap(); // SIGKILL
        child.wait().unwrap();
        let err = std::fs::read_to_string(&err_path).unwrap();
        // It resumed from the newest valid checkpoint there was, never a damaged one.
        match &before {
            Some((p, tick)) => {
                assert!(
                    err.contains(&format!("resumed from {} (tick {tick},", p.display())),
                    "round {round}: expected resume from {} at {tick}:\n{err}",
                    p.display()
                );
                resumes += 1;
            }
            None => assert!(!err.contains("resumed from"), "{err}"),
        }
        assert!(!err.contains("refused"), "round {round}: {err}");
        // Every checkpoint file on disk is whole (atomic rename), whatever the moment.
        for (_, p) in list_checkpoints(&d.join("ck")).unwrap() {
            let b = std::fs::read(&p).unwrap();
            checkpoint::inspect(&b)
                .unwrap_or_else(|e| panic!("round {round}: {} damaged: {e}", p.display()));
        }
        // Teaching lost: ticks the killed run logged beyond the newest checkpoint.
        let log = SessionLog::open(&d.join("log")).unwrap();
        let done = log.ticks().last().map(|t| t.t + 1).unwrap_or(0);
        let saved = newest_valid(&d.join("ck")).map(|c| c.1).unwrap_or(0);
        let lost = done.saturating_sub(saved);
        worst_lost = worst_lost.max(lost);
        assert!(
            lost <= every_ticks + 1,
            "round {round}: {lost} ticks lost (logged up to {done}, checkpoint at {saved})"
        );
    }
    let final_tick = newest_valid(&d.join("ck")).unwrap().1;
    println!("50 SIGKILLs: {resumes} resumes, worst teaching lost {worst_lost} ticks (interval {every_ticks}), session at tick {final_tick}");
    assert!(resumes >= 45);
    assert!(
        final_tick > 300,
        "the session advanced across restarts: {final_tick}"
    );

    // SIGTERM: motors stopped, a checkpoint of the very last tick, clean exit.
    let child = robot(
        &d,
        &["--realtime", "--minutes", "60", "--checkpoint-every", "0"],
    )
    .stdout(Stdio::piped())
    .stderr(Stdio::null())
    .spawn()
    .unwrap();
    std::thread::sleep(Duration::from_millis(900));
    let st = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success(), "{:?}", out.status);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("stopped by a signal"), "{text}");
    let log = SessionLog::open(&d.join("log")).unwrap();
    let done = log.ticks().last().unwrap().t + 1;
    let (_, saved) = newest_valid(&d.join("ck")).unwrap();
    assert_eq!(saved, done, "the SIGTERM checkpoint holds the last tick");
    assert!(log.end().is_some());
    let reasons: Vec<String> = log
        .entries()
        .filter_map(|e| match e {
            dcoach_agent::session_log::LogEntry::Checkpoint(v) => {
                Some(v["reason"].as_str().unwrap().to_string())
            }
            _ => None,
        })
        .collect();
    assert_eq!(reasons.last().map(String::as_str), Some("signal"));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn damaged_checkpoints_are_refused_and_the_previous_one_is_used() {
    let d = tmp("damage");
    let st = robot(&d, &["--minutes", "1", "--checkpoint-every", "10"])
        .output()
        .unwrap();
    assert!(st.status.success());
    let files = list_checkpoints(&d.join("ck")).unwrap();
    assert_eq!(files.len(), 3);
    // Truncate the newest.
    let (newest, prev) = (files[0].1.clone(), files[1].1.clone());
    let bytes = std::fs::read(&newest).unwrap();
    std::fs::write(&newest, &bytes[..bytes.len() / 2]).unwrap();
    let out = robot(&d, &["--minutes", "1.5", "--checkpoint-every", "1000"])
        .output()
        .unwrap();
    assert!(out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains(&format!(
            "refused checkpoint {}: checkpoint truncated",
            newest.display()
        )),
        "{err}"
    );
    assert!(
        err.contains(&format!("resumed from {}", prev.display())),
        "{err}"
    );
    // Flip one bit in the new newest: two bad files in a row, the third is used.
    let files = list_checkpoints(&d.join("ck")).unwrap();
    assert_eq!(files[1].1, newest, "the truncated file is still there");
    let mut b = std::fs::read(&files[0].1).unwrap();
    let i = b.len() / 3;
    b[i] ^= 0x04;
    std::fs::write(&files[0].1, &b).unwrap();
    let out = robot(&d, &["--minutes", "2", "--checkpoint-every", "1000"])
        .output()
        .unwrap();
    assert!(out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains(&format!(
            "refused checkpoint {}: checkpoint is damaged: checksum",
            files[0].1.display()
        )),
        "{err}"
    );
    assert!(
        err.contains(&format!(
            "refused checkpoint {}: checkpoint truncated",
            files[1].1.display()
        )),
        "{err}"
    );
    assert!(
        err.contains(&format!("resumed from {}", files[2].1.display())),
        "{err}"
    );
    // Nothing usable: refuse to start, keep the files, say how to go on.
    for (_, p) in list_checkpoints(&d.join("ck")).unwrap() {
        std::fs::write(&p, b"DCOACHCK").unwrap();
    }
    let out = robot(&d, &["--minutes", "2"]).output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("every checkpoint in") && err.contains("--fresh"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_checkpoint_of_another_preset_is_refused_naming_both_shapes() {
    let d = tmp("preset");
    std::fs::create_dir_all(d.join("ck")).unwrap();
    let other = Box::new(dcoach_agent::Learner::<4, 32, 32, 1, 100>::new(
        dcoach_agent::preset::cartpole::config(),
        1,
    ));
    let mut buf = vec![0u8; checkpoint::capacity::<4, 32, 32, 1, 100, 0>()];
    let n = checkpoint::write(&*other, "cartpole", &Default::default(), &mut buf).unwrap();
    std::fs::write(d.join("ck").join("ckpt-00000000.dck"), &buf[..n]).unwrap();
    let out = robot(&d, &["--minutes", "1"]).output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("policy 4-32-32-1, buffer K 100")
            && err.contains("policy 4-64-64-1, buffer K 200"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn resuming_a_finished_session_says_nothing_was_taught_and_how_to_go_on() {
    let d = tmp("finished");
    let first = robot(&d, &["--minutes", "0.2"]).output().unwrap();
    assert!(first.status.success());
    assert!(!String::from_utf8_lossy(&first.stderr).contains("nothing taught"));
    // --minutes is a total: the resumed session has already reached it.
    let again = robot(&d, &["--minutes", "0.2"]).output().unwrap();
    assert!(again.status.success());
    let err = String::from_utf8_lossy(&again.stderr);
    assert!(
        err.contains("nothing taught") && err.contains("larger --minutes"),
        "{err}"
    );
    let more = robot(&d, &["--minutes", "0.4"]).output().unwrap();
    assert!(!String::from_utf8_lossy(&more.stderr).contains("nothing taught"));
}
