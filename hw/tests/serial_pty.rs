//! The serial motor driver against the simulated controller over a real
//! pseudo-terminal pair.
#![cfg(feature = "motors-serial")]

use dcoach_hw::protocol::Faults;
use dcoach_hw::serial::{SerialMotorConfig, SerialMotors};
use dcoach_hw::sim_controller::{SimControllerOptions, SimMotorController};
use dcoach_hw::{Error, ErrorKind, WheelMotors};
use std::time::{Duration, Instant};

const WAIT: Duration = Duration::from_secs(5);

fn cfg(path: &std::path::Path) -> SerialMotorConfig {
    SerialMotorConfig {
        device: path.to_str().unwrap().into(),
        ttl_ms: 5_000,
        link_timeout: Duration::from_secs(30),
        reconnect_min: Duration::from_millis(10),
        reconnect_max: Duration::from_millis(80),
        ..SerialMotorConfig::default()
    }
}

fn tmpdir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("dcoach-hw-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn round_trips_wheels_stop_heartbeat() {
    let sim = SimMotorController::start(SimControllerOptions {
        battery_mv: 7400,
        ..Default::default()
    })
    .unwrap();
    let mut m = SerialMotors::open(cfg(&sim.path())).unwrap();
    let t0 = Instant::now();
    let n = 200u32;
    for i in 0..n {
        let l = (i as f32 / n as f32) * 2.0 - 1.0;
        m.set_wheels(l, -l).unwrap();
        let s = m.wait_ack(m.last_seq(), WAIT).unwrap();
        assert_eq!(s.ack_seq, m.last_seq());
        assert_eq!(s.left, dcoach_hw::protocol::fraction_to_units(l));
        assert_eq!(s.right, dcoach_hw::protocol::fraction_to_units(-l));
        assert_eq!(s.battery_mv, 7400);
    }
    let rt = t0.elapsed() / n;
    println!(
        "serial pty round trip (command → ack): {:.1} µs",
        rt.as_secs_f64() * 1e6
    );
    let st = sim.state();
    assert_eq!(st.wheel_commands, n as u64);
    assert_eq!(st.frames_bad, 0);
    // The first status reports the controller's boot; later ones do not.
    m.release().unwrap();
    let s = m.wait_ack(m.last_seq(), WAIT).unwrap();
    assert_eq!((s.left, s.right), (0, 0));
    assert!(!s.faults.contains(Faults::RESET));
    let hb = m.heartbeat().unwrap();
    assert_eq!(m.wait_ack(hb, WAIT).unwrap().ack_seq, hb);
    assert_eq!(sim.state().heartbeats, 1);
    assert_eq!(sim.state().stops, 1);
    assert_eq!(m.stats().dropped, 0);
}

#[test]
fn corrupted_reply_is_dropped_and_counted() {
    let sim = SimMotorController::start(SimControllerOptions::default()).unwrap();
    let mut m = SerialMotors::open(cfg(&sim.path())).unwrap();
    m.set_wheels(0.2, 0.2).unwrap();
    m.wait_ack(m.last_seq(), WAIT).unwrap();
    sim.corrupt_next_replies(1);
    m.set_wheels(0.3, 0.3).unwrap();
    let bad_seq = m.last_seq();
    // The reply to this command is corrupted: it must not be taken as an ack.
    let (_, replied) = sim.wait_for(WAIT, |s| s.replies >= 2);
    assert!(replied);
    let e = m.wait_ack(bad_seq, Duration::from_millis(200)).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Timeout, "{e}");
    assert_eq!(m.stats().dropped, 1);
    // The stream resynchronises: the next command is acknowledged.
    m.set_wheels(0.4, 0.4).unwrap();
    assert_eq!(
        m.wait_ack(m.last_seq(), WAIT).unwrap().ack_seq,
        m.last_seq()
    );
    assert_eq!(m.stats().dropped, 1);
    assert_eq!(m.stats().received, 2);
}

#[test]
fn ttl_expiry_stops_the_controller() {
    let sim = SimMotorController::start(SimControllerOptions::default()).unwrap();
    let mut c = cfg(&sim.path());
    c.ttl_ms = 50;
    let mut m = SerialMotors::open(c).unwrap();
    m.set_wheels(0.5, -0.5).unwrap();
    let s = m.wait_ack(m.last_seq(), WAIT).unwrap();
    assert_eq!((s.left, s.right), (5000, -5000));
    // No further command: the controller must stop by itself.
    let (st, stopped) = sim.wait_for(WAIT, |s| s.ttl_stops == 1);
    assert!(stopped, "{st:?}");
    assert_eq!((st.left, st.right), (0.0, 0.0));
    // The next status says why it stopped.
    let hb = m.heartbeat().unwrap();
    let s = m.wait_ack(hb, WAIT).unwrap();
    assert!(s.faults.contains(Faults::TTL_EXPIRED));
    assert_eq!((s.left, s.right), (0, 0));
    // A new command clears the fault and drives again.
    m.set_wheels(0.1, 0.1).unwrap();
    let s = m.wait_ack(m.last_seq(), WAIT).unwrap();
    assert!(!s.faults.contains(Faults::TTL_EXPIRED));
    assert_eq!(s.left, 1000);
}

#[test]
fn unplug_and_replug_reconnects_with_backoff() {
    let dir = tmpdir("replug");
    let link = dir.join("ttyACM0");
    let mut sim = SimMotorController::start(SimControllerOptions {
        link: Some(link.clone()),
        battery_mv: 0,
    })
    .unwrap();
    let first = sim.slave_path().unwrap().to_path_buf();
    let mut m = SerialMotors::open(cfg(&link)).unwrap();
    m.set_wheels(0.2, 0.2).unwrap();
    m.wait_ack(m.last_seq(), WAIT).unwrap();

    sim.unplug();
    // Writes to a hung-up pty fail: the driver reports Disconnected.
    let deadline = Instant::now() + WAIT;
    let err = loop {
        match m.set_wheels(0.2, 0.2) {
            Err(e) => break e,
            Ok(()) if Instant::now() < deadline => std::thread::sleep(Duration::from_millis(2)),
            Ok(()) => panic!("driver never noticed the unplug"),
        }
    };
    assert_eq!(err.kind(), ErrorKind::Disconnected, "{err}");
    assert!(err.to_string().contains("ttyACM0"), "{err}");
    assert!(!m.is_connected());
    // While unplugged, reconnect attempts fail and back off.
    std::thread::sleep(Duration::from_millis(30));
    for _ in 0..3 {
        let e = m.set_wheels(0.0, 0.0).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Disconnected);
        std::thread::sleep(Duration::from_millis(100));
    }
    assert!(m.stats().reconnect_failures >= 1, "{:?}", m.stats());

    sim.replug().unwrap();
    // A new pty pair (the kernel may reuse the pts number).
    println!(
        "replugged: {} -> {}",
        first.display(),
        sim.slave_path().unwrap().display()
    );
    let deadline = Instant::now() + WAIT;
    loop {
        if m.set_wheels(0.3, 0.3).is_ok() {
            break;
        }
        assert!(Instant::now() < deadline, "no reconnect: {:?}", m.stats());
        std::thread::sleep(Duration::from_millis(5));
    }
    let s = m.wait_ack(m.last_seq(), WAIT).unwrap();
    assert_eq!(s.left, 3000);
    assert!(
        s.faults.contains(Faults::RESET),
        "a replugged controller reports its boot"
    );
    let st = m.stats();
    assert_eq!((st.disconnects, st.reconnects), (1, 1), "{st:?}");
    drop(m);
    let (_, stopped) = sim.wait_for(WAIT, |s| s.stops >= 1);
    assert!(stopped, "dropping the driver sends a stop");
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn silent_controller_is_a_timeout() {
    let sim = SimMotorController::start(SimControllerOptions::default()).unwrap();
    let mut c = cfg(&sim.path());
    c.link_timeout = Duration::from_millis(50);
    let mut m = SerialMotors::open(c).unwrap();
    m.set_wheels(0.1, 0.1).unwrap();
    m.wait_ack(m.last_seq(), WAIT).unwrap();
    // An idle pause longer than the timeout is not a fault.
    std::thread::sleep(Duration::from_millis(120));
    m.set_wheels(0.1, 0.1).unwrap();
    m.wait_ack(m.last_seq(), WAIT).unwrap();
    // A controller that stops answering is, once a message has waited
    // longer than link_timeout.
    sim.set_mute(true);
    m.set_wheels(0.1, 0.1).unwrap();
    std::thread::sleep(Duration::from_millis(120));
    let e = m.set_wheels(0.1, 0.1).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Timeout, "{e}");
    assert!(e.to_string().contains("stopped answering"), "{e}");
    let e = m.heartbeat().unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Timeout, "{e}");
    // It answers again: the link recovers with the first reply.
    sim.set_mute(false);
    let _ = m.set_wheels(0.2, 0.2); // still Timeout: its reply is not in yet
    m.wait_ack(m.last_seq(), WAIT).unwrap();
    m.set_wheels(0.2, 0.2).unwrap();
}

#[test]
fn missing_device_is_a_clear_error() {
    let e = SerialMotors::open(cfg(std::path::Path::new("/dev/ttyACM-dcoach-none"))).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Disconnected);
    let msg = e.to_string();
    assert!(
        msg.contains("/dev/ttyACM-dcoach-none") && msg.contains("robot.toml"),
        "{msg}"
    );
}
