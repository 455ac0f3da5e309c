//! Gamepad through the Linux joystick interface (feature `gamepad`).
//!
//! Reads `/dev/input/jsN` (or any file that yields `js_event` records, e.g. a
//! FIFO) without blocking; no udev, so it works in containers. An unplug
//! (ENODEV, EOF, read error) centres everything, reports
//! [`ControlEvents::LINK_LOST`] once and holds no signal; the driver then
//! tries to reopen the path every `reconnect_interval` and reports
//! [`ControlEvents::LINK_RESTORED`] when it succeeds.

use crate::device::DeviceError;
use crate::joystick::{JoystickState, JsEvent, JS_EVENT_SIZE};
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
}

const HINT: &str = "plug the gamepad in (or set gamepad.device in robot.toml; `ls /dev/input/js*`)";

/// The gamepad; implements [`CorrectionInput`].
#[derive(Debug)]
pub struct Gamepad {
    cfg: GamepadConfig,
    path: Arc<str>,
    file: Option<File>,
    buf: [u8; 64 * JS_EVENT_SIZE],
    carry: usize,
    state: JoystickState,
    pending: ControlEvents,
    next_attempt: Instant,
    stats: GamepadStats,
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
            buf: [0; 64 * JS_EVENT_SIZE],
            carry: 0,
            state: JoystickState::default(),
            pending: ControlEvents::LINK_LOST,
            next_attempt: Instant::now(),
            stats: GamepadStats::default(),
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

    /// Reads every event available now, without blocking.
    fn drain(&mut self) {
        loop {
            let Some(f) = self.file.as_mut() else { return };
            match f.read(&mut self.buf[self.carry..]) {
                Ok(0) => return self.lose(),
                Ok(n) => {
                    let total = self.carry + n;
                    let whole = total / JS_EVENT_SIZE * JS_EVENT_SIZE;
                    for c in self.buf[..whole].chunks_exact(JS_EVENT_SIZE) {
                        let ev =
                            JsEvent::from_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]);
                        self.state.apply(ev, &self.cfg.mapping);
                        self.stats.events += 1;
                    }
                    self.buf.copy_within(whole..total, 0);
                    self.carry = total - whole;
                }
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => return,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(_) => return self.lose(),
            }
        }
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
    /// Never fails: an unplug is reported as [`ControlEvents::LINK_LOST`].
    fn poll(&mut self, _action: &[f32], out: &mut TeacherSignals) -> Result<(), DeviceError> {
        if self.file.is_none() {
            self.try_reopen();
        }
        self.drain();
        self.state.report(&self.cfg.mapping, out);
        if self.file.is_none() {
            out.held = 0;
        }
        out.events.insert(core::mem::take(&mut self.pending));
        Ok(())
    }
}
