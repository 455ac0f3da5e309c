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
