//! The `hw-check` binary against this machine: missing devices fail with
//! their paths named; a simulated serial controller passes.
#![cfg(feature = "drivers")]

use dcoach_hw::sim_controller::{SimControllerOptions, SimMotorController};
use std::process::Command;

fn run(toml: &str, name: &str) -> (i32, String) {
    let dir = std::env::temp_dir().join(format!("dcoach-hwcheck-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("robot.toml");
    std::fs::write(&p, toml).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_hw-check"))
        .arg("--config")
        .arg(&p)
        .arg("--frames")
        .arg("1")
        .output()
        .unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    let text =
        String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    (out.status.code().unwrap_or(-1), text)
}

#[test]
fn missing_devices_are_named() {
    let (code, text) = run(
        r#"preset = "cartpole"
[camera]
device = "/dev/video-dcoach-none"
[motors]
driver = "pca9685"
[motors.pca9685]
i2c_device = "/dev/i2c-dcoach-none"
[gamepad]
device = "/dev/input/js-dcoach-none"
"#,
        "missing",
    );
    assert_eq!(code, 1, "{text}");
    for dev in [
        "/dev/video-dcoach-none",
        "/dev/i2c-dcoach-none",
        "/dev/input/js-dcoach-none",
    ] {
        assert!(
            text.contains(&format!("FAIL {dev}")),
            "{dev} not reported:\n{text}"
        );
    }
}

#[test]
fn bad_config_is_exit_2() {
    let (code, text) = run("preset = \"cartpole\"\n[motors]\ndriver = \"i2c\"\n", "bad");
    assert_eq!(code, 2, "{text}");
    assert!(
        text.contains("motors.driver: unknown value \"i2c\""),
        "{text}"
    );
}

#[test]
fn simulated_serial_controller_answers() {
    let sim = SimMotorController::start(SimControllerOptions {
        battery_mv: 7400,
        ..Default::default()
    })
    .unwrap();
    let toml = format!(
        "preset = \"cartpole\"\n[motors]\ndriver = \"serial\"\n[motors.serial]\ndevice = \"{}\"\n[gamepad]\ndevice = \"/dev/input/js-dcoach-none\"\n",
        sim.path().display()
    );
    let (code, text) = run(&toml, "serial");
    assert!(text.contains("battery 7400 mV"), "{text}");
    assert!(!text.contains("motors: FAIL"), "{text}");
    assert_eq!(code, 1, "only the gamepad is missing:\n{text}");
    let (_, stopped) = sim.wait_for(std::time::Duration::from_secs(5), |s| s.stops >= 1);
    assert!(stopped, "hw-check stops the motors");
}

/// Runs `hw-check --config robot.toml --frames 1 ARGS` in a fresh folder
/// holding `files` (`robot.toml` among them); kills it after 60 s (a hang
/// is a failure, not a stuck test).
fn run_files(name: &str, files: &[(&str, &str)], args: &[&str]) -> (i32, String) {
    let dir = std::env::temp_dir().join(format!("dcoach-hwcheck-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (f, text) in files {
        std::fs::write(dir.join(f), text).unwrap();
    }
    let mut child = Command::new(env!("CARGO_BIN_EXE_hw-check"))
        .arg("--config")
        .arg(dir.join("robot.toml"))
        .args(["--frames", "1"])
        .args(args)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(60);
    while child.try_wait().unwrap().is_none() {
        if std::time::Instant::now() > deadline {
            let _ = child.kill();
            let out = child.wait_with_output().unwrap();
            panic!(
                "hw-check did not finish within 60 s:\n{}",
                String::from_utf8_lossy(&out.stdout)
            );
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let out = child.wait_with_output().unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    let text =
        String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    (out.status.code().unwrap_or(-1), text)
}

const NO_MOTORS: &str = "preset = \"cartpole\"\n[motors]\ndriver = \"serial\"\n[motors.serial]\ndevice = \"/dev/tty-dcoach-none\"\n";

#[test]
fn a_gamepad_path_that_is_not_a_joystick_fails_and_returns() {
    // Issue 32: with /dev/zero as the gamepad, the poll never returned.
    let toml = format!("{NO_MOTORS}[gamepad]\ndevice = \"/dev/zero\"\n");
    let (code, text) = run_files("zero", &[("robot.toml", &toml)], &["--gamepad-secs", "1"]);
    assert_eq!(code, 1, "{text}");
    assert!(text.contains("gamepad /dev/zero: open"), "{text}");
    assert!(
        text.contains(
            "  FAIL /dev/zero: the gamepad device sends data that are not joystick events"
        ),
        "{text}"
    );
    assert!(
        text.contains("set gamepad.device in robot.toml to /dev/input/jsN"),
        "{text}"
    );
}

#[test]
fn calibration_out_of_range_is_refused_and_unusual_warns() {
    // Issue 32: gain -1 and trim 5 were printed without a word.
    let toml = format!("{NO_MOTORS}[calibration]\nkinematics = \"bot.yaml\"\n");
    let (code, text) = run_files(
        "cal-bad",
        &[("robot.toml", &toml), ("bot.yaml", "gain: -1\ntrim: 5\n")],
        &[],
    );
    assert_eq!(code, 2, "{text}");
    assert!(
        text.contains("bot.yaml: line 1: gain = -1.0: outside 0.05..=3.0 (the wheels' speed factor, dimensionless; Duckietown default 1.0); line 2: trim = 5.0: outside -0.5..=0.5"),
        "{text}"
    );
    let toml = format!("{NO_MOTORS}[calibration]\nv_max = 9.0\n");
    let (code, text) = run_files("vmax", &[("robot.toml", &toml)], &[]);
    assert_eq!(code, 2, "{text}");
    assert!(
        text.contains("calibration.v_max: 9.0: outside 0.05..=2.0"),
        "{text}"
    );
    // Allowed but unusual: hw-check runs and warns, naming the key.
    let toml = format!("{NO_MOTORS}[calibration]\nkinematics = \"bot.yaml\"\nomega_max = 15.0\n");
    let (code, text) = run_files(
        "cal-odd",
        &[
            ("robot.toml", &toml),
            ("bot.yaml", "gain: 2.5\ntrim: 0.02\n"),
        ],
        &[],
    );
    assert_eq!(code, 1, "only the devices are missing:\n{text}");
    assert!(text.contains("kinematics: gain 2.5 trim 0.02"), "{text}");
    let warnings: Vec<&str> = text
        .lines()
        .filter(|l| l.starts_with("  warning: calibration "))
        .collect();
    assert_eq!(warnings.len(), 2, "{text}");
    assert!(
        warnings[0].starts_with(
            "  warning: calibration gain = 2.5 is unusual: a calibrated Duckiebot has 0.5..=1.5"
        ),
        "{text}"
    );
    assert!(
        warnings[1].starts_with("  warning: calibration omega_max = 15.0 is unusual"),
        "{text}"
    );
    // The shipped defaults do not warn.
    let (_, text) = run_files("cal-ok", &[("robot.toml", NO_MOTORS)], &[]);
    assert!(text.contains("kinematics: gain 1 trim 0"), "{text}");
    assert!(!text.contains("warning"), "{text}");
}

#[test]
fn an_unknown_section_is_named() {
    // Issue 32: this said "paths: unknown field `lidar`".
    let toml =
        format!("{NO_MOTORS}[paths]\nlog_dir = \"logs\"\n[lidar]\ndevice = \"/dev/ttyUSB0\"\n");
    let (code, text) = run_files("lidar", &[("robot.toml", &toml)], &[]);
    assert_eq!(code, 2, "{text}");
    assert!(
        text.contains("robot.toml: unknown section [lidar]; known sections: [camera], [motors], [gamepad], [calibration], [paths] (line 8)"),
        "{text}"
    );
    assert!(!text.contains("paths: unknown"), "{text}");
}
