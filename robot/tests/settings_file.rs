//! A run's settings as a file: `--print-settings` writes every setting with
//! the presets' defaults filled in, `--settings FILE.toml` runs them again
//! bit for bit, a flag given with it overrides one value, and a bad file
//! is refused naming the key.
#![cfg(feature = "desk")]

use std::path::{Path, PathBuf};
use std::process::Command;

/// The binary, run outside the checkout (a desk run without --save and
/// --summary writes a run folder under the working directory).
fn robot() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_dcoach-robot"));
    c.current_dir(std::env::temp_dir());
    c
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dcoach-settings-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Runs `args` and returns the summary's JSON.
fn run(args: &[&str], summary: &Path) -> serde_json::Value {
    let out = robot()
        .args(args)
        .args(["--quiet", "--eval-episodes", "1", "--summary"])
        .arg(summary)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&std::fs::read(summary).unwrap()).unwrap()
}

fn print_settings(args: &[&str]) -> String {
    let out = robot().args(args).arg("--print-settings").output().unwrap();
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

#[test]
fn printed_settings_run_again_bit_for_bit_and_a_flag_overrides_one_value() {
    let d = tmp("cartpole");
    let flags = [
        "--sim",
        "cartpole",
        "--minutes",
        "0.5",
        "--seed",
        "3",
        "--lr",
        "0.002",
    ];
    let text = print_settings(&flags);
    for line in [
        "sim = \"cartpole\"",
        "minutes = 0.5",
        "seed = 3",
        "lr = 0.002",
        "buffer_capacity = 200",
        "alpha = 0.6",
    ] {
        assert!(text.lines().any(|l| l == line), "{line} missing:\n{text}");
    }
    let recipe = d.join("cartpole.toml");
    std::fs::write(&recipe, &text).unwrap();
    let by_flags = run(&flags, &d.join("flags.json"));
    let r = recipe.to_str().unwrap();
    let by_file = run(&["--settings", r], &d.join("file.json"));
    assert_eq!(by_file["weights_sha256"], by_flags["weights_sha256"]);
    assert_eq!(by_file["steps"], by_flags["steps"]);
    let changed = run(&["--settings", r, "--lr", "0.004"], &d.join("changed.json"));
    assert_eq!(changed["config"]["lr"].as_f64().unwrap() as f32, 0.004);
    assert_ne!(changed["weights_sha256"], by_flags["weights_sha256"]);
    // The settings of a run from a file are the file's.
    let again = print_settings(&["--settings", r]);
    assert_eq!(again, text);
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn car_racing_refined_settings_show_every_value_the_name_stands_for() {
    let text = print_settings(&[
        "--sim",
        "car-racing",
        "--settings",
        "refined",
        "--encoder",
        "models/encoder-car-racing.dcm",
    ]);
    for line in [
        "settings = \"refined\"",
        "optimizer = \"adam\"",
        "lr = 3e-5",
        "buffer_capacity = 8000",
        "error_magnitude = 0.2",
        "heads = 2",
        "turn_episodes = 1",
        "twin_immediate_after = 7380",
        "mirror = true",
        "motion = true",
        "average_ticks = 2000",
        "dead_zone = [0.05, 0.1, 0.0]",
        "lateral_accel = 140.0",
        "gas_gain = 0.1",
        "horizon_max = 20.0",
    ] {
        assert!(text.lines().any(|l| l == line), "{line} missing:\n{text}");
    }
}

#[test]
fn a_bad_settings_file_is_refused_naming_the_key_and_the_fix() {
    let d = tmp("bad");
    let f = d.join("bad.toml");
    for (text, want) in [
        (
            "sim = \"cartpole\"\n[learner]\nlrr = 0.1\n",
            "[learner] lrr: unknown setting",
        ),
        ("[gpu]\nx = 1\n", "[gpu]: unknown section"),
        (
            "sim = \"cartpole\"\n[learner]\nbuffer = 3\n",
            "[learner] buffer: expected true or false",
        ),
        (
            "sim = \"cartpole\"\n[teacher]\np_err = 2.0\n",
            "--p-err: 2 is outside [0, 1)",
        ),
        ("not toml [", "not a TOML settings file"),
    ] {
        std::fs::write(&f, text).unwrap();
        let out = robot().args(["--settings"]).arg(&f).output().unwrap();
        assert_eq!(out.status.code(), Some(2), "{text}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(want), "{text}: {err}");
    }
    let out = robot()
        .args(["--settings"])
        .arg(d.join("missing.toml"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("missing.toml") && err.contains("--print-settings"),
        "{err}"
    );
    std::fs::remove_dir_all(&d).ok();
}
