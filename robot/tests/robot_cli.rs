//! The robot binary's desk run: flags, per-episode lines, the summary file.
#![cfg(feature = "desk")]

use std::process::Command;

/// The binary, run outside the checkout (a desk run without --save and
/// --summary writes a run folder under the working directory).
fn robot() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_dcoach-robot"));
    c.current_dir(std::env::temp_dir());
    c
}

#[test]
fn desk_run_writes_the_summary_with_every_field() {
    let dir = std::env::temp_dir().join(format!("dcoach-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let summary = dir.join("summary.json");
    let policy = dir.join("policy.dcm");
    let out = robot()
        .args([
            "--sim",
            "cartpole",
            "--teacher",
            "simulated",
            "--minutes",
            "2",
            "--seed",
            "4",
            "--p-err",
            "0.1",
        ])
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
    assert!(
        stdout.lines().filter(|l| l.starts_with("episode")).count() >= 3,
        "{stdout}"
    );
    let s: serde_json::Value = serde_json::from_slice(&std::fs::read(&summary).unwrap()).unwrap();
    assert_eq!(s["env"], "cartpole");
    assert_eq!(s["seed"], 4);
    assert_eq!(s["steps"], 2700);
    assert!((s["sim_minutes"].as_f64().unwrap() - 2.0).abs() < 1e-6);
    let eps = s["episodes"].as_array().unwrap();
    assert!(!eps.is_empty());
    for e in eps {
        for k in ["return", "steps", "corrections", "end_minute", "end"] {
            assert!(!e[k].is_null(), "episode field {k} missing: {e}");
        }
        assert!(["failed", "time_limit", "run_end"].contains(&e["end"].as_str().unwrap()));
    }
    assert_eq!(eps.last().unwrap()["end"], "run_end");
    let steps: u64 = eps.iter().map(|e| e["steps"].as_u64().unwrap()).sum();
    assert_eq!(steps, 2700);
    for k in ["p50", "p99", "max"] {
        assert!(s["tick_work_us"][k].as_f64().unwrap() > 0.0);
    }
    assert_eq!(s["deadline_overruns"], 0);
    assert_eq!(s["allocations_during_ticks"], 0);
    assert_eq!(s["allocation_counting"], true);
    assert_eq!(s["weights_sha256"].as_str().unwrap().len(), 64);
    assert!(std::fs::metadata(&policy).unwrap().len() > 4 * 4000);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_flags_are_refused_with_a_clear_message() {
    let out = robot().args(["--sim", "pong"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--sim") && err.contains("cartpole"), "{err}");
    let out = robot().args(["--p-err", "1.5"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--p-err"));
}

#[test]
fn learner_and_teacher_flags_reach_the_run_and_its_summary() {
    let dir = std::env::temp_dir().join(format!("dcoach-cli-flags-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let summary = dir.join("summary.json");
    let out = robot()
        .args(["--sim", "cartpole", "--minutes", "0.5", "--quiet"])
        .args(["--error-magnitude", "0.5", "--buffer-capacity", "60"])
        .args(["--dead-zone", "0.05", "--eval-episodes", "0"])
        .args(["--replay-interval", "3", "--single-step", "0"])
        .args(["--average-ticks", "100", "--adam", "--lr", "0.0001"])
        .args(["--label-low-slack", "0.25"])
        .arg("--summary")
        .arg(&summary)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s: serde_json::Value = serde_json::from_slice(&std::fs::read(&summary).unwrap()).unwrap();
    assert_eq!(s["config"]["error_magnitude"], 0.5);
    assert_eq!(s["config"]["buffer_capacity"], 60);
    assert_eq!(s["config"]["dead_zone"], serde_json::json!([0.05]));
    assert_eq!(s["config"]["buffer_update_interval"], 3);
    assert_eq!(s["config"]["single_step"], 0.0);
    assert_eq!(s["config"]["average_ticks"], 100);
    assert_eq!(s["config"]["optimizer"], "Adam");
    assert_eq!(s["config"]["label_low_slack"], serde_json::json!([0.25]));
    // Corrections were learnt through replay only.
    assert!(s["updates"]["batch"].as_u64().unwrap() > 0, "{s}");
    assert_eq!(s["updates"]["single"], 0, "{s}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_learner_and_teacher_flags_name_the_flag_and_the_range() {
    for (args, want) in [
        (
            &["--sim", "cartpole", "--buffer-capacity", "999999"][..],
            "1 to 200",
        ),
        (
            &["--sim", "cartpole", "--error-magnitude", "0"][..],
            "(0, 2]",
        ),
        (&["--sim", "cartpole", "--dead-zone", "-1"][..], "[0, 2)"),
        (
            &["--sim", "car-racing", "--dead-zone", "0.05,0"][..],
            "has 3 action dimensions",
        ),
        (
            &["--sim", "cartpole", "--replay-interval", "0"][..],
            "give 1 or more",
        ),
        (&["--sim", "cartpole", "--single-step", "2"][..], "[0, 1]"),
        (
            &["--sim", "cartpole", "--label-low-slack", "1.5"][..],
            "--label-low-slack: 1.5 is outside [0, 1]",
        ),
        (
            &["--sim", "car-racing", "--label-low-slack", "0,0.1"][..],
            "--label-low-slack: 2 values, but --sim car-racing has 3 action dimensions",
        ),
        (
            &["--sim", "cartpole", "--average-ticks", "-5"][..],
            "--average-ticks",
        ),
        (
            &["--sim", "cartpole", "--adam", "--sgd"][..],
            "give one of them",
        ),
        (
            &["--sim", "cartpole", "--settings", "refined"][..],
            "car-racing only",
        ),
        (
            &["--sim", "car-racing", "--settings", "fast"][..],
            "paper (default), refined or a settings file FILE.toml",
        ),
        (
            &["--sim", "car-racing", "--teacher-lateral-accel", "0"][..],
            "is not positive",
        ),
        (
            &["--sim", "cartpole", "--teacher-lateral-accel", "170"][..],
            "for --sim car-racing only",
        ),
        (
            &["--sim", "cartpole", "--mirror", "on"][..],
            "--mirror is for --sim car-racing only",
        ),
        (
            &["--sim", "duckie", "--twin-immediate-after", "10"][..],
            "--twin-immediate-after is for --sim car-racing only",
        ),
        (
            &["--sim", "car-racing", "--twin-immediate-after", "-1"][..],
            "--twin-immediate-after",
        ),
        (
            &["--sim", "car-racing", "--mirror", "maybe"][..],
            "\"maybe\" is neither on nor off",
        ),
        (
            &["--sim", "car-racing", "--teacher-gas-gain", "-0.1"][..],
            "is not zero or positive",
        ),
        (
            &["--sim", "duckie", "--teacher-gas-gain", "0.1"][..],
            "--teacher-gas-gain is for --sim car-racing only",
        ),
        (
            &["--sim", "car-racing", "--teacher-horizon-max", "-5"][..],
            "--teacher-horizon-max: -5 m is not zero or positive",
        ),
        (
            &["--sim", "duckie", "--teacher-horizon-max", "20"][..],
            "--teacher-horizon-max is for --sim car-racing only",
        ),
        (
            &["--sim", "car-racing", "--heads", "4"][..],
            "--heads: 4 heads; car-racing holds 1 to 3",
        ),
        (
            &["--sim", "car-racing", "--heads", "0"][..],
            "--heads: 0 heads",
        ),
        (
            &["--sim", "cartpole", "--heads", "2"][..],
            "--heads is for --sim car-racing only",
        ),
        (
            &["--sim", "cartpole", "--turn-episodes", "100"][..],
            "--turn-episodes is for --sim car-racing only",
        ),
        (
            &["--sim", "car-racing", "--turn-episodes", "-1"][..],
            "--turn-episodes: \"-1\" is not a whole number of episodes",
        ),
    ] {
        let out = robot().args(args).output().unwrap();
        assert!(!out.status.success(), "{args:?} must be refused");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(want), "{args:?}: {err}");
    }
}

#[test]
fn version_names_the_build_and_the_kernel() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_dcoach-robot"))
        .arg("--version")
        .output()
        .unwrap();
    assert!(out.status.success());
    let s = String::from_utf8(out.stdout).unwrap();
    assert!(
        s.starts_with(&format!("dcoach-robot {} (", env!("CARGO_PKG_VERSION")))
            && s.contains("kernel"),
        "{s}"
    );
}

#[test]
fn a_robot_run_refuses_desk_flags_and_a_typo_gets_a_suggestion() {
    let out = robot()
        .args([
            "--config",
            "robot.toml",
            "--p-err",
            "0.2",
            "--sim",
            "cartpole",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--sim, --p-err: not a flag of a robot run"),
        "{err}"
    );
    let out = robot().args(["--minuts", "2"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--minutes"),
        "a typo names the flag meant: {err}"
    );
}

#[test]
fn each_desk_run_writes_into_a_fresh_run_folder_unless_out_names_one() {
    let cwd = std::env::temp_dir().join(format!("dcoach-runfolder-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&cwd);
    std::fs::create_dir_all(&cwd).unwrap();
    let args = [
        "--sim",
        "cartpole",
        "--minutes",
        "0.2",
        "--quiet",
        "--eval-episodes",
        "1",
    ];
    for _ in 0..2 {
        let out = robot().current_dir(&cwd).args(args).output().unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(String::from_utf8_lossy(&out.stdout).contains("run folder runs/cartpole-"));
    }
    let mut runs: Vec<_> = std::fs::read_dir(cwd.join("runs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    runs.sort();
    assert_eq!(runs.len(), 2, "two runs, two folders: {runs:?}");
    for r in &runs {
        assert!(
            r.join("policy.dcm").is_file() && r.join("summary.json").is_file(),
            "{r:?}"
        );
    }
    // --out names the folder; a folder that cannot be made is refused by name.
    let mine = cwd.join("mine");
    let out = robot().args(args).arg("--out").arg(&mine).output().unwrap();
    assert!(out.status.success());
    assert!(mine.join("summary.json").is_file());
    let bad = mine.join("summary.json").join("sub");
    let out = robot().args(args).arg("--out").arg(&bad).output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--out") && err.contains("give a folder"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&cwd);
}
