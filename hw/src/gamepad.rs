//! Gamepad through the Linux joystick interface (feature `gamepad`).
//!
//! Reads `/dev/input/jsN` (or any file that yields `js_event` records, e.g. a
//! FIFO) without blocking; no udev, so it works in containers. An unplug
//! (ENODEV, EOF, read error) centres everything, reports
//! [`ControlEvents::LINK_LOST`] once and holds no signal; the driver then
//! tries to reopen the path every `reconnect_interval` and reports
//! [`ControlEvents::LINK_RESTORED`] when it succeeds.
//!
//! **A bounded read per poll.** One [`poll`](CorrectionInput::poll) reads at
//! most [`MAX_EVENTS_PER_POLL`] events (64, the kernel's joystick queue per
//! reader, so a real pad is drained each tick); what is left is read at the
//! next poll, so the control tick always ends. Two kinds of device are
//! reported as errors naming the path and the fix (`set gamepad.device in
//! robot.toml to /dev/input/jsN`):
//! - a device whose data are not joystick events (an event type other than
//!   button or axis, e.g. `/dev/zero`, `/dev/urandom`, an evdev
//!   `/dev/input/eventN`): it is closed at once and never reopened, nothing it
//!   sent is applied, `LINK_LOST` is reported once and every poll returns the
//!   [`ErrorKind::InvalidData`] error (no signal held) until the program is
//!   restarted with the right path;
//! - a device that fills the bound at every poll for [`FLOOD_POLLS`] polls
//!   in a row (no pad sends that much): each such poll returns an
//!   [`ErrorKind::InvalidData`] error (the events read are still applied)
//!   until a poll drains it.
//!
//! The poll allocates nothing, except once when a device is found faulty
//! (the error's text).

use crate::device::DeviceError;
use crate::joystick::{
    JoystickState, JsEvent, JS_EVENT_AXIS, JS_EVENT_BUTTON, JS_EVENT_INIT, JS_EVENT_SIZE,
};
use crate::signals::{ControlEvents, TeacherSignals};
use crate::{CorrectionInput, ErrorKind, ErrorType};
use std::fs::File;
use std::io::Read;
use std::os::unix::fs::OpenOptionsExt;
use std::sync::Arc;
use std::time::Instant;

pub use crate::settings::GamepadConfig;

/// Counters of the gamepad input.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct GamepadStats {
    /// Events read.
    pub events: u64,
    /// Times the device was lost.
    pub lost: u64,
    /// Times it was reopened.
    pub restored: u64,
    /// Polls that read the full [`MAX_EVENTS_PER_POLL`] events (the device
    /// may have had more).
    pub full_polls: u64,
    /// Records that were not joystick events (at most one poll's worth: the
    /// device is closed at the first).
    pub invalid: u64,
}

const HINT: &str = "plug the gamepad in (or set gamepad.device in robot.toml; `ls /dev/input/js*`)";
const NOT_JS_HINT: &str =
    "not a joystick (js) device? set gamepad.device in robot.toml to /dev/input/jsN (`ls /dev/input/js*`)";

/// The most events one poll reads (the Linux joystick driver queues 64 per
/// reader); the rest wait for the next poll.
pub const MAX_EVENTS_PER_POLL: usize = 64;

/// Polls in a row that read [`MAX_EVENTS_PER_POLL`] events without
/// draining the device before the poll reports the flood as an error.
pub const FLOOD_POLLS: u32 = 50;

/// The gamepad; implements [`CorrectionInput`].
#[derive(Debug)]
pub struct Gamepad {
    cfg: GamepadConfig,
    path: Arc<str>,
    file: Option<File>,
    buf: [u8; MAX_EVENTS_PER_POLL * JS_EVENT_SIZE],
    carry: usize,
    state: JoystickState,
    pending: ControlEvents,
    next_attempt: Instant,
    stats: GamepadStats,
    /// Consecutive polls that read the whole budget.
    full_run: u32,
    /// The error of a device found not to be a joystick (sticky) or of a
    /// flood (while it lasts).
    fault: Option<DeviceError>,
    /// True when `fault` is the sticky not-a-joystick error.
    rejected: bool,
}

impl Gamepad {
    /// Opens the gamepad; fails with [`ErrorKind::Disconnected`] (naming the
    /// path) if it is not there.
    pub fn open(cfg: GamepadConfig) -> Result<Self, DeviceError> {
        let mut g = Gamepad::new_disconnected(cfg);
        g.file = Some(g.open_file()?);
        g.pending = ControlEvents::NONE;
        Ok(g)
    }

    /// A gamepad that starts unplugged: it reports
    /// [`ControlEvents::LINK_LOST`] at the first poll and picks the device up
    /// when it appears.
    pub fn new_disconnected(cfg: GamepadConfig) -> Self {
        Gamepad {
            path: Arc::from(cfg.device.as_str()),
            cfg,
            file: None,
            buf: [0; MAX_EVENTS_PER_POLL * JS_EVENT_SIZE],
            carry: 0,
            state: JoystickState::default(),
            pending: ControlEvents::LINK_LOST,
            next_attempt: Instant::now(),
            stats: GamepadStats::default(),
            full_run: 0,
            fault: None,
            rejected: false,
        }
    }

    fn open_file(&self) -> Result<File, DeviceError> {
        std::fs::OpenOptions::new()
            .read(true)
            .custom_flags(libc::O_NONBLOCK)
            .open(self.cfg.device.as_str())
            .map_err(|e| {
                let kind = match crate::device::io_kind(&e) {
                    ErrorKind::Refused => ErrorKind::Refused,
                    _ => ErrorKind::Disconnected,
                };
                DeviceError::new(kind, &self.path, "cannot open the gamepad", HINT).io(&e)
            })
    }

    fn lose(&mut self) {
        self.file = None;
        self.carry = 0;
        self.state.release_all();
        self.pending.insert(ControlEvents::LINK_LOST);
        self.stats.lost += 1;
        self.next_attempt = Instant::now() + self.cfg.reconnect_interval;
    }

    fn try_reopen(&mut self) {
        let now = Instant::now();
        if now < self.next_attempt {
            return;
        }
        self.next_attempt = now + self.cfg.reconnect_interval;
        if let Ok(f) = self.open_file() {
            self.file = Some(f);
            self.stats.restored += 1;
            self.pending.insert(ControlEvents::LINK_RESTORED);
        }
    }

    /// Reads the events available now, at most [`MAX_EVENTS_PER_POLL`],
    /// without blocking; true if it read that many without draining the
    /// device.
    fn drain(&mut self) -> bool {
        let budget = MAX_EVENTS_PER_POLL * JS_EVENT_SIZE;
        let mut read = 0;
        loop {
            if read >= budget {
                return true;
            }
            let Some(f) = self.file.as_mut() else {
                return false;
            };
            let end = (self.carry + budget - read).min(self.buf.len());
            match f.read(&mut self.buf[self.carry..end]) {
                Ok(0) => {
                    self.lose();
                    return false;
                }
                Ok(n) => {
                    read += n;
                    let total = self.carry + n;
                    let whole = total / JS_EVENT_SIZE * JS_EVENT_SIZE;
                    if let Some(bad) = self.buf[..whole]
                        .chunks_exact(JS_EVENT_SIZE)
                        .position(|c| !is_js_event_type(c[6]))
                    {
                        self.reject(bad * JS_EVENT_SIZE, whole / JS_EVENT_SIZE - bad);
                        return false;
                    }
                    for c in self.buf[..whole].chunks_exact(JS_EVENT_SIZE) {
                        let ev =
                            JsEvent::from_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]);
                        self.state.apply(ev, &self.cfg.mapping);
                        self.stats.events += 1;
                    }
                    self.buf.copy_within(whole..total, 0);
                    self.carry = total - whole;
                }
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => return false,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(_) => {
                    self.lose();
                    return false;
                }
            }
        }
    }

    /// The device sent a record that is not a joystick event (at byte `at`
    /// of the buffer; `n` records from it on are not applied): close it for
    /// good, apply nothing of this read, centre everything.
    fn reject(&mut self, at: usize, n: usize) {
        let c = &self.buf[at..at + JS_EVENT_SIZE];
        let detail = format!(
            "record type byte {:#04x}, a joystick's is 0x01 button or 0x02 axis, maybe | 0x80; record {:02x?}",
            c[6], c
        );
        self.stats.invalid += n as u64;
        self.lose();
        self.state.take_events();
        self.rejected = true;
        self.fault = Some(
            DeviceError::new(
                ErrorKind::InvalidData,
                &self.path,
                "the gamepad device sends data that are not joystick events",
                NOT_JS_HINT,
            )
            .detail(detail),
        );
    }

    /// Counts the polls in a row whose read filled the budget (`full`) and
    /// sets the flood error from the [`FLOOD_POLLS`]th on (built once per
    /// flood), clearing it when a poll drains the device.
    fn check_flood(&mut self, full: bool) {
        if self.rejected {
            return;
        }
        if !full {
            self.full_run = 0;
            self.fault = None;
            return;
        }
        self.stats.full_polls += 1;
        self.full_run = self.full_run.saturating_add(1);
        if self.full_run >= FLOOD_POLLS && self.fault.is_none() {
            self.fault = Some(
                DeviceError::new(
                    ErrorKind::InvalidData,
                    &self.path,
                    "the gamepad device never runs dry",
                    NOT_JS_HINT,
                )
                .detail(format!(
                    "{MAX_EVENTS_PER_POLL} events (the most one poll reads) at every poll for {} polls; a gamepad sends far fewer",
                    self.full_run
                )),
            );
        }
    }

    /// Polls [`FLOOD_POLLS`] + 1 times back to back, as at start-up: the
    /// first error, for a device that is no joystick or never runs dry (a
    /// real pad sends its initial state, then nothing). Events read are
    /// dropped.
    pub fn check(&mut self) -> Result<(), DeviceError> {
        let mut s = TeacherSignals::NONE;
        for _ in 0..=FLOOD_POLLS {
            self.poll(&[], &mut s)?;
        }
        Ok(())
    }

    /// True while the device is open.
    pub fn is_connected(&self) -> bool {
        self.file.is_some()
    }
    /// The pad's raw state (axes, buttons).
    pub fn state(&self) -> &JoystickState {
        &self.state
    }
    /// Counters.
    pub fn stats(&self) -> GamepadStats {
        self.stats
    }
    /// The device path.
    pub fn device(&self) -> &str {
        &self.path
    }
}

impl ErrorType for Gamepad {
    type Error = DeviceError;
}

impl CorrectionInput for Gamepad {
    /// Reads at most [`MAX_EVENTS_PER_POLL`] events. An unplug is no error:
    /// it is reported as [`ControlEvents::LINK_LOST`]. A device that is not
    /// a joystick, or that floods (see the [module docs](self)), returns an
    /// [`ErrorKind::InvalidData`] error naming it; `out` is filled all the
    /// same (no signal held from a device that is not a joystick).
    fn poll(&mut self, _action: &[f32], out: &mut TeacherSignals) -> Result<(), DeviceError> {
        if self.file.is_none() && !self.rejected {
            self.try_reopen();
        }
        let full = self.drain();
        self.check_flood(full);
        self.state.report(&self.cfg.mapping, out);
        if self.file.is_none() {
            out.held = 0;
        }
        out.events.insert(core::mem::take(&mut self.pending));
        match &self.fault {
            Some(e) => Err(e.clone()),
            None => Ok(()),
        }
    }
}

/// True for the type byte of a joystick event: button or axis, maybe
/// flagged as an initial-state event.
fn is_js_event_type(t: u8) -> bool {
    matches!(t & !JS_EVENT_INIT, JS_EVENT_BUTTON | JS_EVENT_AXIS)
}
