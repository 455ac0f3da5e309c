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
