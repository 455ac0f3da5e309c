//! A full disk, for real: the run's folders on a small tmpfs mounted in a
//! private mount namespace (`unshare -rm`, no root needed on the host), so
//! writes fail with ENOSPC as they would on a robot's full SD card.
#![cfg(feature = "desk")]

use dcoach_agent::checkpoint;
use std::path::PathBuf;
use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_dcoach-robot");

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dcoach-fulldisk-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// What one run inside the namespace left: exit status, output, and the
/// small file system's files (name, bytes) copied out before it vanished.
struct Outcome {
    rc: i32,
    stdout: String,
    stderr: String,
    files: Vec<(String, Vec<u8>)>,
}

/// Runs `dcoach-robot ARGS` with `DISK` (in the arguments) replaced by a
/// fresh tmpfs of `kib` KiB, after `prepare` (shell commands on the mounted
/// file system, e.g. a filler file).
fn run_on_small_disk(name: &str, kib: u32, prepare: &str, args: &[String]) -> Outcome {
    let d = tmp(name);
    let disk = d.join("disk");
    let out = d.join("out");
    std::fs::create_dir_all(&disk).unwrap();
    std::fs::create_dir_all(out.join("files")).unwrap();
    let args: Vec<String> = args
        .iter()
        .map(|a| a.replace("DISK", &disk.display().to_string()))
        .collect();
    let script = format!(
        "set -e; mount -t tmpfs -o size={kib}k tmpfs '{disk}'; cd '{disk}'; {prepare}; \
         set +e; '{bin}' {args} >'{out}/stdout' 2>'{out}/stderr'; echo $? >'{out}/rc'; \
         cd '{disk}' && find . -type f | while read -r f; do \
         n=$(echo \"$f\" | sed 's|^\\./||; s|/|__|g'); cp \"$f\" '{out}/files/'\"$n\"; done; true",
        disk = disk.display(),
        out = out.display(),
        bin = BIN,
        args = args
            .iter()
            .map(|a| format!("'{a}'"))
            .collect::<Vec<_>>()
            .join(" "),
    );
    let st = Command::new("unshare")
        .args(["-rm", "sh", "-c", &script])
        .status()
        .expect("unshare (util-linux) is needed to mount a small tmpfs");
    assert!(st.success(), "the namespace script failed: {st}");
    let read = |f: &str| std::fs::read_to_string(out.join(f)).unwrap();
    let mut files: Vec<(String, Vec<u8>)> = std::fs::read_dir(out.join("files"))
        .unwrap()
        .map(|e| {
            let e = e.unwrap();
            (
                e.file_name().to_string_lossy().into_owned(),
                std::fs::read(e.path()).unwrap(),
            )
        })
        .collect();
    files.sort();
    let o = Outcome {
        rc: read("rc").trim().parse().unwrap(),
        stdout: read("stdout"),
        stderr: read("stderr"),
        files,
    };
    let _ = std::fs::remove_dir_all(&d);
    o
}

/// A short Cart-Pole desk run checkpointing into `ck`, plus `rest`.
fn cartpole(minutes: &str, ck: &str, rest: &[&str]) -> Vec<String> {
    let mut a: Vec<String> = [
        "--sim",
        "cartpole",
        "--minutes",
        minutes,
        "--checkpoint-dir",
        ck,
        "--eval-episodes",
        "1",
        "--score-every",
        "0",
    ]
    .map(String::from)
    .to_vec();
    a.extend(rest.iter().map(|r| r.to_string()));
    a
}

fn names(o: &Outcome) -> Vec<&str> {
    o.files.iter().map(|(n, _)| n.as_str()).collect()
}

#[test]
fn checkpoints_on_a_full_disk_are_reported_at_once_and_the_run_fails_with_the_truth() {
    // A Cart-Pole checkpoint is 77 KB (19 pages); 300 KiB hold three and
    // part of a fourth, so checkpoints 0..2 are written and every later
    // one (with its retries and the final one) fails for want of space.
    let o = run_on_small_disk(
        "ck",
        300,
        "true",
        &cartpole(
            "1",
            "DISK/ck",
            &[
                "--checkpoint-every",
                "10",
                "--save",
                &std::env::temp_dir()
                    .join(format!("dcoach-fulldisk-policy-{}.dcm", std::process::id()))
                    .display()
                    .to_string(),
                "--summary",
                &std::env::temp_dir()
                    .join(format!(
                        "dcoach-fulldisk-summary-{}.json",
                        std::process::id()
                    ))
                    .display()
                    .to_string(),
            ],
        ),
    );
    assert_eq!(o.rc, 3, "stdout:\n{}\nstderr:\n{}", o.stdout, o.stderr);
    // Reported at once (one line for the run of failures), naming the cause.
    let first: Vec<&str> = o
        .stderr
        .lines()
        .filter(|l| l.contains("TEACHING NOT SAVED"))
        .collect();
    assert_eq!(first.len(), 1, "{}", o.stderr);
    assert!(first[0].contains("No space left on device"), "{}", first[0]);
    // No partial temporary file keeps the disk full; the kept files are whole.
    assert_eq!(
        names(&o),
        [
            "ck__ckpt-00000000.dck",
            "ck__ckpt-00000001.dck",
            "ck__ckpt-00000002.dck"
        ]
    );
    let ticks: Vec<u64> = o
        .files
        .iter()
        .map(|(_, b)| checkpoint::inspect(b).unwrap().meta.tick)
        .collect();
    // Every 10 simulated seconds (22.5 Hz), each file the tick it claims.
    assert!(
        ticks.windows(2).all(|w| w[1] - w[0] == ticks[0]),
        "{ticks:?}"
    );
    assert!((225..=230).contains(&ticks[0]), "{ticks:?}");
    let kept = ticks[2];
    assert!(
        first[0].contains(&format!("the newest checkpoint holds tick {kept}")),
        "{}",
        first[0]
    );
    // The closing line names the tick the file holds, not the run's last.
    let line = o
        .stdout
        .lines()
        .find(|l| l.starts_with("checkpoint "))
        .unwrap_or_else(|| panic!("{}", o.stdout));
    assert!(
        line.contains(&format!("ckpt-00000002.dck at tick {kept} (3 written,")),
        "{line}"
    );
    assert!(!line.contains("1350"), "{line}");
    assert!(
        o.stderr
            .contains("NOT KEPT: the final checkpoint: checkpoint")
            && o.stderr.contains(&format!("holds tick {kept} of 1350")),
        "{}",
        o.stderr
    );
    // The policy and summary (elsewhere) were kept, and the summary says it.
    let sp = std::env::temp_dir().join(format!(
        "dcoach-fulldisk-summary-{}.json",
        std::process::id()
    ));
    let s: serde_json::Value = serde_json::from_slice(&std::fs::read(&sp).unwrap()).unwrap();
    let ss = &s["session"];
    assert_eq!(ss["last_checkpoint_tick"], kept);
    assert_eq!(ss["final_checkpoint_failed"], true);
    assert!(ss["checkpoint_failures"].as_u64().unwrap() >= 3, "{ss}");
    assert_eq!(
        s["unsaved"].as_array().unwrap().len(),
        1,
        "{}",
        s["unsaved"]
    );
    let _ = std::fs::remove_file(sp);
}

#[test]
fn a_full_disk_under_save_and_summary_keeps_the_teaching_in_the_checkpoint() {
    let ck = tmp("save-ck");
    let o = run_on_small_disk(
        "save",
        64,
        // Fill the disk to the last block.
        "dd if=/dev/zero of=filler bs=4k 2>/dev/null || true",
        &cartpole("0.5", &ck.display().to_string(), &["--out", "DISK/run"]),
    );
    assert_eq!(o.rc, 3, "stdout:\n{}\nstderr:\n{}", o.stdout, o.stderr);
    for flag in ["--save", "--summary"] {
        assert!(
            o.stderr.lines().any(
                |l| l.starts_with(&format!("dcoach-robot: NOT KEPT: {flag} "))
                    && l.contains("No space left on device")
            ),
            "{flag}: {}",
            o.stderr
        );
    }
    assert!(!o.stdout.contains("policy saved to"), "{}", o.stdout);
    assert!(!o.stdout.contains("summary written to"), "{}", o.stdout);
    // Nothing half-written is left; the run's teaching is in its checkpoint.
    assert_eq!(names(&o), ["filler"]);
    let newest = dcoach_agent::session::list_checkpoints(&ck).unwrap();
    let b = std::fs::read(&newest[0].1).unwrap();
    assert_eq!(checkpoint::inspect(&b).unwrap().meta.tick, 675);
    assert!(
        o.stdout.contains("at tick 675 (1 written, 0 failed"),
        "{}",
        o.stdout
    );
    let _ = std::fs::remove_dir_all(ck);
}

#[test]
fn a_session_log_on_a_full_disk_is_reported_and_the_checkpoints_keep_the_teaching() {
    let ck = tmp("log-ck");
    let o = run_on_small_disk(
        "log",
        64,
        "true",
        &cartpole(
            "1",
            &ck.display().to_string(),
            &[
                "--log",
                "DISK/log",
                "--out",
                &ck.join("run").display().to_string(),
            ],
        ),
    );
    assert_eq!(o.rc, 3, "stdout:\n{}\nstderr:\n{}", o.stdout, o.stderr);
    // Said once when it starts (then every 1,000th), not per record.
    let said: Vec<&str> = o
        .stderr
        .lines()
        .filter(|l| l.contains("session log:"))
        .collect();
    assert!(!said.is_empty() && said.len() <= 3, "{said:?}");
    assert!(said[0].contains("No space left on device"), "{}", said[0]);
    assert!(
        o.stderr.contains("NOT KEPT: the session log: "),
        "{}",
        o.stderr
    );
    // The teaching itself is whole in the checkpoint, and the policy saved.
    let newest = dcoach_agent::session::list_checkpoints(&ck).unwrap();
    let b = std::fs::read(&newest[0].1).unwrap();
    assert_eq!(checkpoint::inspect(&b).unwrap().meta.tick, 1350);
    assert!(o.stdout.contains("policy saved to"), "{}", o.stdout);
    let _ = std::fs::remove_dir_all(ck);
}
