//! The shipped robot.toml examples parse and say what they claim.

use dcoach_hw::settings::CaptureFormat;
use dcoach_hw::settings::HatVersion;
use dcoach_robot::config::{load, MotorsConfig, Preset};
use std::path::PathBuf;

fn file(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../config")
        .join(name)
}

#[test]
fn db21_example_parses() {
    let c = load(file("robot.db21.toml")).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(c.preset, Preset::Duckie);
    let cam = c.camera.unwrap();
    assert_eq!(
        (cam.width, cam.height, cam.fps, cam.format),
        (640, 480, 30, CaptureFormat::Mjpeg)
    );
    assert_eq!((cam.out_width, cam.out_height), (64, 64));
    let MotorsConfig::Pca9685(m) = c.motors else {
        panic!("expected pca9685")
    };
    assert_eq!(
        (m.hat, m.address, m.gpio.in1_line, m.gpio.in2_line),
        (HatVersion::V3, 0x60, 38, 200)
    );
    // The example spells out the defaults (buttons come back in key order).
    let d = dcoach_hw::joystick::GamepadMapping::default();
    assert_eq!(c.gamepad.mapping.axes, d.axes);
    assert_eq!(c.gamepad.mapping.threshold, d.threshold);
    assert_eq!(c.gamepad.mapping.buttons.len(), d.buttons.len());
    assert!(d
        .buttons
        .iter()
        .all(|b| c.gamepad.mapping.buttons.contains(b)));
    assert!(c
        .calibration_path
        .unwrap()
        .ends_with("calibrations/kinematics/default.yaml"));
    assert_eq!(c.kinematics, dcoach_hw::Kinematics::DUCKIETOWN_DEFAULT);
}

#[test]
fn db19_example_parses() {
    let c = load(file("robot.db19.toml")).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(c.tick_rate_hz, 10.0);
    assert_eq!(c.camera.unwrap().format, CaptureFormat::Yuyv);
    let MotorsConfig::Pca9685(m) = c.motors else {
        panic!("expected pca9685")
    };
    assert_eq!(m.hat, HatVersion::V2);
}

#[test]
fn db19_switched_to_serial_uses_its_section() {
    let text = std::fs::read_to_string(file("robot.db19.toml")).unwrap();
    let text = text.replace("driver = \"pca9685\"", "driver = \"serial\"");
    let c = dcoach_robot::config::parse(&text, Some(&file(""))).unwrap_or_else(|e| panic!("{e}"));
    let MotorsConfig::Serial(s) = c.motors else {
        panic!("expected serial")
    };
    assert_eq!(
        (s.device.as_str(), s.baud, s.ttl_ms),
        ("/dev/ttyACM0", 115_200, 250)
    );
}

#[test]
fn missing_file_is_a_clear_error() {
    let e = load("/nonexistent/robot.toml").unwrap_err();
    assert!(
        e.to_string()
            .starts_with("/nonexistent/robot.toml: cannot read"),
        "{e}"
    );
}
