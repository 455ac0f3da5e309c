//! `hw-check`: opens every device a `robot.toml` names and reports, so a
//! robot can be checked before a teaching session.
//!
//! ```text
//! hw-check --config robot.toml [--frames N] [--gamepad-secs S] [--spin]
//! ```
//! Exit status: 0 all devices work, 1 a device failed, 2 bad config/usage.
//! Calibration values outside their typical band (allowed, but unusual for
//! a Duckiebot; see `dcoach_hw::kinematics`) are printed as
//! `  warning: calibration KEY = VALUE is unusual: ...` lines.
use dcoach_hw::camera::V4lCamera;
use dcoach_hw::gamepad::Gamepad;
use dcoach_hw::pca9685::LinuxPca9685Motors;
use dcoach_hw::serial::SerialMotors;
use dcoach_hw::{Actuator, Camera, CorrectionInput, DuckieDrive, TeacherSignals, WheelMotors};
use dcoach_robot::config::{self, MotorsConfig};
use std::time::{Duration, Instant};

const USAGE: &str = "usage: hw-check --config FILE [--frames N] [--gamepad-secs S] [--spin]
  Opens the camera, gamepad and motors named in FILE (robot.toml) and reports.
  --frames N        frames to capture (default 10)
  --gamepad-secs S  print gamepad signals/events for S seconds (default 0)
  --spin            drive forward slowly for 0.5 s (wheels off the ground!)";

fn main() {
    let mut args = std::env::args().skip(1);
    let (mut path, mut frames, mut pad_secs, mut spin) = (None, 10u32, 0f64, false);
    while let Some(a) = args.next() {
        let mut val = |name: &str| {
            args.next().unwrap_or_else(|| {
                eprintln!("hw-check: {name} needs a value\n{USAGE}");
                std::process::exit(2)
            })
        };
        match a.as_str() {
            "--config" => path = Some(val("--config")),
            "--frames" => frames = val("--frames").parse().unwrap_or(10),
            "--gamepad-secs" => pad_secs = val("--gamepad-secs").parse().unwrap_or(0.0),
            "--spin" => spin = true,
            "-h" | "--help" => {
                println!("{USAGE}");
                return;
            }
            other => {
                eprintln!("hw-check: unknown argument {other:?}\n{USAGE}");
                std::process::exit(2);
            }
        }
    }
    let Some(path) = path else {
        eprintln!("{USAGE}");
        std::process::exit(2);
    };
    let cfg = match config::load(&path) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(2);
        }
    };
    println!(
        "config {path}: robot {:?}, preset {}, {} Hz",
        cfg.name,
        cfg.preset.name(),
        cfg.tick_rate_hz
    );
    let mut failed = false;

    // Camera.
    if let Some(cc) = &cfg.camera {
        match V4lCamera::open(cc) {
            Ok(mut cam) => {
                let (w, h, f) = cam.negotiated();
                println!(
                    "camera {}: {w}x{h} {f:?} -> {}x{} gray",
                    cc.device, cc.out_width, cc.out_height
                );
                let mut out = vec![0u8; cam.format().len()];
                let t = Instant::now();
                let mut ok = 0;
                for _ in 0..frames {
                    match cam.capture(&mut out) {
                        Ok(_) => ok += 1,
                        Err(e) => {
                            println!("  FAIL {e}");
                            failed = true;
                            break;
                        }
                    }
                }
                if ok > 0 {
                    let mean = out.iter().map(|&p| p as u64).sum::<u64>() / out.len().max(1) as u64;
                    println!(
                        "  {ok} frames, {:.1} ms/frame (capture + convert), last mean gray {mean}",
                        t.elapsed().as_secs_f64() * 1e3 / ok as f64
                    );
                }
            }
            Err(e) => {
                println!("camera: FAIL {e}");
                failed = true;
            }
        }
    } else {
        println!("camera: not configured");
    }

    // Gamepad.
    match Gamepad::open(cfg.gamepad.clone()) {
        Ok(mut pad) => {
            println!("gamepad {}: open", cfg.gamepad.device);
            // Back-to-back polls (each reads a bounded number of events):
            // enough to tell a device that is not a joystick or never runs
            // dry (a real pad sends its initial state, then nothing).
            let mut s = TeacherSignals::NONE;
            let mut pad_failed = pad.check().err();
            let end = Instant::now() + Duration::from_secs_f64(pad_secs.max(0.0));
            let mut last = TeacherSignals::NONE;
            while pad_failed.is_none() && Instant::now() < end {
                if let Err(e) = pad.poll(&[], &mut s) {
                    pad_failed = Some(e);
                    break;
                }
                if s.held != last.held || !s.events.is_empty() {
                    println!("  held {:#06b} events {:#010b}", s.held, s.events.0);
                    last = s;
                }
                std::thread::sleep(Duration::from_millis(10));
            }
            if let Some(e) = pad_failed {
                println!("  FAIL {e}");
                failed = true;
            } else {
                println!("  {} events read", pad.stats().events);
            }
        }
        Err(e) => {
            println!("gamepad: FAIL {e}");
            failed = true;
        }
    }

    // Motors.
    let k = cfg.kinematics;
    println!(
        "kinematics: gain {} trim {} baseline {} m radius {} m k {} limit {} (v_max {} m/s, omega_max {} rad/s)",
        k.gain, k.trim, k.baseline, k.radius, k.k, k.limit, k.v_max, k.omega_max
    );
    // The config refuses values outside their ranges; warn about the
    // unusual ones (outside the typical band of a calibrated Duckiebot).
    for w in k.warnings() {
        println!("  warning: calibration {w}");
    }
    let res = match &cfg.motors {
        MotorsConfig::Pca9685(p) => LinuxPca9685Motors::open(p).map(|m| {
            println!(
                "motors pca9685 {} @ {:#04x} HAT {:?}: open, released",
                p.i2c_device, p.address, p.hat
            );
            drive(DuckieDrive::new(m, k), spin)
        }),
        MotorsConfig::Serial(s) => SerialMotors::open(s.clone()).map(|mut m| {
            let st = m
                .heartbeat()
                .and_then(|seq| m.wait_ack(seq, Duration::from_millis(500)));
            match st {
                Ok(st) => println!(
                    "motors serial {}: status protocol {} faults {:#06x} battery {} mV",
                    s.device, st.protocol, st.faults.0, st.battery_mv
                ),
                Err(e) => println!("motors serial {}: open, but {e}", s.device),
            }
            drive(DuckieDrive::new(m, k), spin)
        }),
    };
    match res {
        Ok(Ok(())) => {}
        Ok(Err(e)) | Err(e) => {
            println!("motors: FAIL {e}");
            failed = true;
        }
    }
    println!(
        "{}",
        if failed {
            "hw-check: some devices FAILED"
        } else {
            "hw-check: all devices OK"
        }
    );
    std::process::exit(failed as i32);
}

fn drive<M: WheelMotors<Error = dcoach_hw::device::DeviceError>>(
    mut d: DuckieDrive<M>,
    spin: bool,
) -> Result<(), dcoach_hw::device::DeviceError> {
    if spin {
        let end = Instant::now() + Duration::from_millis(500);
        while Instant::now() < end {
            d.command(&[0.2, 0.0])?;
            std::thread::sleep(Duration::from_millis(50));
        }
        println!("  spun at wheels {:?}", d.last_wheels());
    }
    d.stop()
}
