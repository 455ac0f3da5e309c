//! The gamepad input fed through a real FIFO (mkfifo), as the joystick
//! device would deliver events.
#![cfg(feature = "gamepad")]

use dcoach_hw::gamepad::{Gamepad, GamepadConfig};
use dcoach_hw::joystick::{JsEvent, JS_EVENT_AXIS, JS_EVENT_BUTTON, JS_EVENT_INIT};
use dcoach_hw::{ControlEvents, CorrectionInput, Error, ErrorKind, TeacherSignals};
use std::fs::File;
use std::io::Write;
use std::time::{Duration, Instant};

fn fifo(name: &str) -> std::path::PathBuf {
    let p = std::env::temp_dir().join(format!("dcoach-js-{name}-{}", std::process::id()));
    let _ = std::fs::remove_file(&p);
    nix::unistd::mkfifo(&p, nix::sys::stat::Mode::from_bits_truncate(0o600)).unwrap();
    p
}

/// Opens the FIFO read-write (never blocks on Linux), standing in for the
/// kernel's side of the joystick device.
fn plug(p: &std::path::Path) -> File {
    std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open(p)
        .unwrap()
}

fn send(w: &mut File, evs: &[JsEvent]) {
    let mut bytes = Vec::new();
    for e in evs {
        bytes.extend_from_slice(&e.to_bytes());
    }
    w.write_all(&bytes).unwrap();
}

/// Polls until `pred` holds (events accumulate across polls).
fn poll_until(
    g: &mut Gamepad,
    mut pred: impl FnMut(&TeacherSignals, ControlEvents) -> bool,
) -> (TeacherSignals, ControlEvents) {
    let deadline = Instant::now() + Duration::from_secs(5);
    let mut seen = ControlEvents::NONE;
    let mut s = TeacherSignals::NONE;
    loop {
        g.poll(&[0.0, 0.0], &mut s).unwrap();
        seen.insert(s.events);
        if pred(&s, seen) {
            return (s, seen);
        }
        assert!(
            Instant::now() < deadline,
            "condition never held; last {s:?}, seen {seen:?}"
        );
        std::thread::sleep(Duration::from_millis(2));
    }
}

fn cfg(p: &std::path::Path) -> GamepadConfig {
    GamepadConfig {
        device: p.to_str().unwrap().into(),
        reconnect_interval: Duration::from_millis(10),
        ..GamepadConfig::default()
    }
}

#[test]
fn held_corrections_buttons_unplug_replug() {
    let p = fifo("main");
    let mut w = plug(&p);
    let mut g = Gamepad::open(cfg(&p)).unwrap();
    let mut s = TeacherSignals::NONE;
    g.poll(&[], &mut s).unwrap();
    assert_eq!(s, TeacherSignals::NONE);

    // Initial-state events (as the kernel sends at open): state only.
    send(
        &mut w,
        &[
            JsEvent {
                kind: JS_EVENT_AXIS | JS_EVENT_INIT,
                ..JsEvent::axis(1, 0)
            },
            JsEvent {
                kind: JS_EVENT_BUTTON | JS_EVENT_INIT,
                ..JsEvent::button(1, false)
            },
        ],
    );
    // Left stick up: speed + (signal 0) is held for as long as the stick is.
    send(&mut w, &[JsEvent::axis(1, -30000)]);
    poll_until(&mut g, |s, _| s.held == 1 << 0);
    for _ in 0..5 {
        g.poll(&[], &mut s).unwrap();
        assert_eq!(s.held, 1 << 0, "held while the stick is held");
    }
    // Right stick right: steer − (signal 3, turn right) on top.
    send(&mut w, &[JsEvent::axis(3, 25000)]);
    poll_until(&mut g, |s, _| s.held == (1 << 0) | (1 << 3));
    // Release both: no correction.
    send(&mut w, &[JsEvent::axis(1, 0), JsEvent::axis(3, -2000)]);
    poll_until(&mut g, |s, _| s.held == 0);

    // An event split across two writes is reassembled.
    let b = JsEvent::button(1, true).to_bytes();
    w.write_all(&b[..3]).unwrap();
    g.poll(&[], &mut s).unwrap();
    assert!(s.events.is_empty());
    w.write_all(&b[3..]).unwrap();
    let (_, ev) = poll_until(&mut g, |_, e| !e.is_empty());
    assert_eq!(ev, ControlEvents::EMERGENCY_STOP);
    send(
        &mut w,
        &[
            JsEvent::button(1, false),
            JsEvent::button(0, true),
            JsEvent::button(0, false),
            JsEvent::button(3, true),
        ],
    );
    let (_, ev) = poll_until(&mut g, |_, e| e.contains(ControlEvents::SAVE_CHECKPOINT));
    assert_eq!(ev, ControlEvents::START | ControlEvents::SAVE_CHECKPOINT);

    // Unplug with the stick held: corrections stop, LINK_LOST is reported.
    send(&mut w, &[JsEvent::axis(1, 32767)]);
    poll_until(&mut g, |s, _| s.held == 1 << 1);
    drop(w);
    let (s2, ev) = poll_until(&mut g, |_, e| e.contains(ControlEvents::LINK_LOST));
    assert_eq!(s2.held, 0);
    assert!(!g.is_connected());
    assert!(!ev.contains(ControlEvents::LINK_RESTORED));
    for _ in 0..3 {
        g.poll(&[], &mut s).unwrap();
        assert_eq!(s.held, 0);
        assert!(
            !s.events.contains(ControlEvents::LINK_LOST),
            "reported once"
        );
    }

    // Replug: LINK_RESTORED, and the pad drives corrections again.
    let mut w = plug(&p);
    poll_until(&mut g, |_, e| e.contains(ControlEvents::LINK_RESTORED));
    send(&mut w, &[JsEvent::axis(3, -32767)]);
    poll_until(&mut g, |s, _| s.held == 1 << 2);
    assert_eq!(g.stats().lost, 1);
    assert_eq!(g.stats().restored, 1);
    drop(w);
    let _ = std::fs::remove_file(&p);
}

#[test]
fn missing_device_is_a_clear_error_and_can_start_unplugged() {
    let c = cfg(std::path::Path::new("/dev/input/js-dcoach-none"));
    let e = Gamepad::open(c.clone()).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Disconnected);
    assert!(
        e.to_string().contains("/dev/input/js-dcoach-none")
            && e.to_string().contains("gamepad.device"),
        "{e}"
    );
    let mut g = Gamepad::new_disconnected(c);
    let mut s = TeacherSignals::NONE;
    g.poll(&[], &mut s).unwrap();
    assert!(s.events.contains(ControlEvents::LINK_LOST));
    assert_eq!(s.held, 0);
}

/// Runs `f` on a thread and waits at most `secs` for it: a poll that never
/// returns fails the test instead of hanging it.
fn within<T: Send + 'static>(secs: u64, what: &str, f: impl FnOnce() -> T + Send + 'static) -> T {
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(f());
    });
    rx.recv_timeout(Duration::from_secs(secs))
        .unwrap_or_else(|_| panic!("{what} did not return within {secs} s"))
}

#[test]
fn leftover_events_are_read_at_the_next_poll() {
    use dcoach_hw::gamepad::MAX_EVENTS_PER_POLL;
    let p = fifo("leftover");
    let mut w = plug(&p);
    let mut g = Gamepad::open(cfg(&p)).unwrap();
    // 99 stick events, then A (start): more than one poll reads.
    let mut evs = vec![JsEvent::axis(1, -30000); 99];
    evs.push(JsEvent::button(0, true));
    send(&mut w, &evs);
    let mut s = TeacherSignals::NONE;
    g.poll(&[], &mut s).unwrap();
    assert_eq!(g.stats().events, MAX_EVENTS_PER_POLL as u64);
    assert_eq!(s.held, 1 << 0);
    assert!(s.events.is_empty(), "A is not read yet");
    g.poll(&[], &mut s).unwrap();
    assert_eq!(g.stats().events, 100);
    assert_eq!(s.events, ControlEvents::START);
    assert_eq!(g.stats().full_polls, 1);
    g.poll(&[], &mut s).unwrap();
    assert_eq!(g.stats().events, 100);
    drop(w);
    let _ = std::fs::remove_file(&p);
}

#[test]
fn a_flooding_device_does_not_hold_the_poll_and_is_reported() {
    use dcoach_hw::gamepad::{FLOOD_POLLS, MAX_EVENTS_PER_POLL};
    use std::os::unix::fs::OpenOptionsExt;
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::Arc;
    let p = fifo("flood");
    let mut g = Gamepad::open(cfg(&p)).unwrap();
    // The writer keeps the FIFO full of "left stick up" events.
    let mut w = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .custom_flags(libc_nonblock())
        .open(&p)
        .unwrap();
    let chunk: Vec<u8> = (0..512)
        .flat_map(|_| JsEvent::axis(1, -30000).to_bytes())
        .collect();
    fill(&mut w, &chunk);
    let stop = Arc::new(AtomicBool::new(false));
    let writer = {
        let stop = stop.clone();
        std::thread::spawn(move || {
            while !stop.load(Ordering::Relaxed) {
                fill(&mut w, &chunk);
                std::thread::yield_now();
            }
            w // kept open: no EOF
        })
    };
    let n = FLOOD_POLLS as usize + 5;
    let (g, results) = within(30, "polling a flooding FIFO", move || {
        let mut results = Vec::new();
        let mut s = TeacherSignals::NONE;
        for _ in 0..n {
            let before = g.stats().events;
            let r = g.poll(&[], &mut s).map_err(|e| (e.kind(), e.to_string()));
            results.push((r, g.stats().events - before, s.held));
            std::thread::sleep(Duration::from_millis(1));
        }
        (g, results)
    });
    stop.store(true, Ordering::Relaxed);
    let w = writer.join().unwrap();
    for (i, (r, read, held)) in results.iter().enumerate() {
        assert_eq!(
            *read, MAX_EVENTS_PER_POLL as u64,
            "poll {i} reads the bound"
        );
        assert_eq!(*held, 1 << 0, "poll {i}: the events read are applied");
        if i + 1 < FLOOD_POLLS as usize {
            assert!(r.is_ok(), "poll {i}: {r:?}");
        } else {
            let (kind, msg) = r.as_ref().unwrap_err();
            assert_eq!(*kind, ErrorKind::InvalidData);
            for want in [
                p.to_str().unwrap(),
                "the gamepad device never runs dry",
                "64 events (the most one poll reads) at every poll for 50 polls",
                "not a joystick (js) device? set gamepad.device in robot.toml to /dev/input/jsN",
            ] {
                assert!(msg.contains(want), "poll {i}: {want:?} not in {msg}");
            }
        }
    }
    // The writer stopped: once the backlog is read, polls are fine again.
    let mut g = g;
    let mut s = TeacherSignals::NONE;
    let mut errors = 0;
    while g.poll(&[], &mut s).is_err() {
        errors += 1;
        assert!(errors < 10_000, "the flood error never cleared");
    }
    assert!(errors > 0);
    assert!(g.is_connected());
    assert!(g.stats().full_polls >= FLOOD_POLLS as u64);
    g.poll(&[], &mut s).unwrap();
    drop(w);
    let _ = std::fs::remove_file(&p);
}

fn libc_nonblock() -> i32 {
    nix::fcntl::OFlag::O_NONBLOCK.bits()
}

/// Writes `chunk` to the non-blocking `w` until the FIFO is full.
fn fill(w: &mut File, chunk: &[u8]) {
    loop {
        match w.write(chunk) {
            Ok(_) => {}
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => return,
            Err(e) => panic!("{e}"),
        }
    }
}

/// Polls a gamepad opened on a character device that always has data.
fn not_a_joystick(path: &'static str) {
    let c = cfg(std::path::Path::new(path));
    let (mut g, s, r) = within(10, path, move || {
        let mut g = Gamepad::open(c).unwrap();
        let mut s = TeacherSignals::NONE;
        let r = g.poll(&[], &mut s);
        (g, s, r)
    });
    let e = r.unwrap_err();
    assert_eq!(e.kind(), ErrorKind::InvalidData);
    let msg = e.to_string();
    for want in [
        format!("{path}: the gamepad device sends data that are not joystick events"),
        "a joystick's is 0x01 button or 0x02 axis".to_string(),
        "not a joystick (js) device? set gamepad.device in robot.toml to /dev/input/jsN"
            .to_string(),
    ] {
        assert!(msg.contains(&want), "{want:?} not in {msg}");
    }
    // Nothing it sent is applied; the pad is reported lost, once.
    assert_eq!(s.held, 0);
    assert_eq!(s.events, ControlEvents::LINK_LOST);
    assert_eq!(g.stats().events, 0);
    assert!(g.stats().invalid > 0);
    assert!(!g.is_connected());
    // It stays closed (not reopened every reconnect interval), and every
    // poll says why.
    std::thread::sleep(Duration::from_millis(30));
    for _ in 0..3 {
        let mut s = TeacherSignals::NONE;
        let e2 = g.poll(&[], &mut s).unwrap_err();
        assert_eq!(e2.to_string(), msg);
        assert_eq!(s, TeacherSignals::NONE);
    }
    assert!(!g.is_connected());
    assert_eq!(g.stats().restored, 0);
    assert_eq!(g.stats().lost, 1);
}

#[test]
fn dev_zero_is_not_a_joystick() {
    not_a_joystick("/dev/zero");
}

#[test]
fn dev_urandom_is_not_a_joystick_and_fires_nothing() {
    not_a_joystick("/dev/urandom");
}
