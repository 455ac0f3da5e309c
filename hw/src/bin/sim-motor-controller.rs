//! A simulated serial motor controller on a pseudo-terminal.
//!
//! `sim-motor-controller [LINK]` opens a pty pair, prints the slave path (and
//! makes LINK a symlink to it), then serves the protocol until killed. Point
//! `motors.serial.device` at the printed path or LINK to drive it.
use dcoach_hw::sim_controller::{SimControllerOptions, SimMotorController};
use std::time::Duration;

fn main() {
    let link = std::env::args_os().nth(1).map(std::path::PathBuf::from);
    if link
        .as_deref()
        .map(|l| l == "--help" || l == "-h")
        .unwrap_or(false)
    {
        println!("usage: sim-motor-controller [LINK]\n  serves the dcoach serial motor protocol on a pty; prints its path");
        return;
    }
    let opts = SimControllerOptions {
        link,
        battery_mv: 7400,
    };
    let sim = match SimMotorController::start(opts) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("sim-motor-controller: cannot open a pseudo-terminal: {e}");
            std::process::exit(1);
        }
    };
    println!(
        "{}",
        sim.slave_path()
            .map(|p| p.display().to_string())
            .unwrap_or_default()
    );
    let mut last = sim.state();
    loop {
        std::thread::sleep(Duration::from_millis(500));
        let s = sim.state();
        if s != last {
            eprintln!(
                "wheels ({:+.3}, {:+.3}) seq {} ok {} bad {} ttl-stops {}",
                s.left, s.right, s.last_seq, s.frames_ok, s.frames_bad, s.ttl_stops
            );
            last = s;
        }
    }
}
