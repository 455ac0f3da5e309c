//! A simulated serial motor controller on a pseudo-terminal (feature
//! `motors-serial`).
//!
//! It opens a pty pair, serves the master side on a thread and speaks
//! [`crate::protocol`] exactly as firmware must: it answers every host
//! message with a [`Status`], applies wheel commands, stops by itself when a
//! command's time-to-live expires, and counts (and flags) bad frames. The
//! driver opens the slave side by path; with a `link` path the controller
//! keeps a symlink to the current slave, so [`SimMotorController::unplug`]
//! and [`SimMotorController::replug`] model a USB controller vanishing and
//! coming back at the same path.

use crate::protocol::{
    encode_frame, units_to_fraction, DeviceMessage, Faults, FrameDecoder, HostMessage, Status,
    MAX_FRAME, PROTOCOL_VERSION,
};
use std::io;
use std::os::fd::{AsFd, OwnedFd};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// What the simulated controller has seen and done (a snapshot).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SimControllerState {
    /// Left wheel output now, in [-1, 1].
    pub left: f32,
    /// Right wheel output now, in [-1, 1].
    pub right: f32,
    /// Sequence number of the last good host message.
    pub last_seq: u32,
    /// Good host messages received.
    pub frames_ok: u64,
    /// Bad frames received and dropped.
    pub frames_bad: u64,
    /// Wheel commands received.
    pub wheel_commands: u64,
    /// Stop messages received.
    pub stops: u64,
    /// Heartbeats received.
    pub heartbeats: u64,
    /// Times a time-to-live expired and the controller stopped by itself.
    pub ttl_stops: u64,
    /// Status replies sent.
    pub replies: u64,
    /// Current fault flags.
    pub faults: Faults,
}

#[derive(Debug, Default)]
struct Shared {
    state: SimControllerState,
    /// Reply frames still to corrupt (one bit flipped) before sending.
    corrupt_replies: u32,
    /// Reply to messages at all (false: a hung controller).
    mute: bool,
}

/// Options of the simulated controller.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct SimControllerOptions {
    /// Keep a symlink at this path pointing at the current pty slave.
    pub link: Option<PathBuf>,
    /// Battery voltage to report, in millivolts (0 = not measured).
    pub battery_mv: u16,
}

struct Running {
    stop: Arc<AtomicBool>,
    thread: JoinHandle<()>,
    slave_path: PathBuf,
}

/// A simulated motor controller serving a pty.
pub struct SimMotorController {
    opts: SimControllerOptions,
    shared: Arc<Mutex<Shared>>,
    running: Option<Running>,
}

impl std::fmt::Debug for SimMotorController {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SimMotorController")
            .field("path", &self.running.as_ref().map(|r| &r.slave_path))
            .field("link", &self.opts.link)
            .finish()
    }
}

impl SimMotorController {
    /// Opens a pty pair and starts serving it.
    pub fn start(opts: SimControllerOptions) -> io::Result<Self> {
        let mut s = SimMotorController {
            opts,
            shared: Arc::new(Mutex::new(Shared::default())),
            running: None,
        };
        s.shared.lock().unwrap().state.faults = Faults::RESET;
        s.replug()?;
        Ok(s)
    }

    /// The path the driver should open: the symlink if configured, else the
    /// pty slave (`/dev/pts/N`).
    pub fn path(&self) -> PathBuf {
        if let Some(l) = &self.opts.link {
            return l.clone();
        }
        self.running
            .as_ref()
            .map(|r| r.slave_path.clone())
            .unwrap_or_default()
    }

    /// The current pty slave path, while plugged in.
    pub fn slave_path(&self) -> Option<&Path> {
        self.running.as_ref().map(|r| r.slave_path.as_path())
    }

    /// A snapshot of the controller's state.
    pub fn state(&self) -> SimControllerState {
        self.shared.lock().unwrap().state
    }

    /// Flips one bit in each of the next `n` reply frames.
    pub fn corrupt_next_replies(&self, n: u32) {
        self.shared.lock().unwrap().corrupt_replies = n;
    }

    /// Stops (true) or resumes (false) replying, as a hung controller would.
    pub fn set_mute(&self, mute: bool) {
        self.shared.lock().unwrap().mute = mute;
    }

    /// Waits up to `timeout` until `pred` holds for the state; returns the
    /// last snapshot and whether it held.
    pub fn wait_for(
        &self,
        timeout: Duration,
        mut pred: impl FnMut(&SimControllerState) -> bool,
    ) -> (SimControllerState, bool) {
        let deadline = Instant::now() + timeout;
        loop {
            let s = self.state();
            if pred(&s) {
                return (s, true);
            }
            if Instant::now() >= deadline {
                return (s, false);
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    /// True while the pty is open.
    pub fn is_plugged(&self) -> bool {
        self.running.is_some()
    }

    /// Closes the pty (the driver's port hangs up) and stops the wheels.
    pub fn unplug(&mut self) {
        if let Some(r) = self.running.take() {
            r.stop.store(true, Ordering::SeqCst);
            let _ = r.thread.join();
        }
        if let Some(l) = &self.opts.link {
            let _ = std::fs::remove_file(l);
        }
        let mut sh = self.shared.lock().unwrap();
        sh.state.left = 0.0;
        sh.state.right = 0.0;
    }

    /// Opens a new pty pair (a new `/dev/pts/N`), re-points the symlink and
    /// serves it; a controller "boot" sets [`Faults::RESET`].
    pub fn replug(&mut self) -> io::Result<()> {
        self.unplug();
        let pty = nix::pty::openpty(None, None).map_err(io::Error::from)?;
        let slave_path = nix::unistd::ttyname(pty.slave.as_fd()).map_err(io::Error::from)?;
        // Raw mode on the line discipline, so no echo or line editing.
        let mut t = nix::sys::termios::tcgetattr(pty.slave.as_fd()).map_err(io::Error::from)?;
        nix::sys::termios::cfmakeraw(&mut t);
        nix::sys::termios::tcsetattr(pty.slave.as_fd(), nix::sys::termios::SetArg::TCSANOW, &t)
            .map_err(io::Error::from)?;
        if let Some(l) = &self.opts.link {
            let tmp = l.with_extension("tmp-link");
            let _ = std::fs::remove_file(&tmp);
            std::os::unix::fs::symlink(&slave_path, &tmp)?;
            std::fs::rename(&tmp, l)?;
        }
        {
            let mut sh = self.shared.lock().unwrap();
            if sh.state.frames_ok > 0 {
                sh.state.faults.insert(Faults::RESET);
            }
        }
        let stop = Arc::new(AtomicBool::new(false));
        let (stop2, shared, battery) = (stop.clone(), self.shared.clone(), self.opts.battery_mv);
        let thread = std::thread::Builder::new()
            .name("sim-motor-ctl".into())
            .spawn(move || serve(pty.master, pty.slave, shared, stop2, battery))?;
        self.running = Some(Running {
            stop,
            thread,
            slave_path,
        });
        Ok(())
    }
}

impl Drop for SimMotorController {
    fn drop(&mut self) {
        self.unplug();
    }
}

fn serve(
    master: OwnedFd,
    _slave: OwnedFd, // held open so the master never sees a hang-up
    shared: Arc<Mutex<Shared>>,
    stop: Arc<AtomicBool>,
    battery_mv: u16,
) {
    use nix::poll::{poll, PollFd, PollFlags, PollTimeout};
    let mut decoder = FrameDecoder::<MAX_FRAME>::new();
    let mut buf = [0u8; 256];
    let mut out = [0u8; MAX_FRAME];
    let mut deadline: Option<Instant> = None;
    while !stop.load(Ordering::SeqCst) {
        // TTL: stop by itself when the command has lived out its time.
        if let Some(d) = deadline {
            if Instant::now() >= d {
                deadline = None;
                let mut sh = shared.lock().unwrap();
                sh.state.left = 0.0;
                sh.state.right = 0.0;
                sh.state.ttl_stops += 1;
                sh.state.faults.insert(Faults::TTL_EXPIRED);
            }
        }
        let mut fds = [PollFd::new(master.as_fd(), PollFlags::POLLIN)];
        match poll(&mut fds, PollTimeout::from(2u8)) {
            Ok(0) => continue,
            Ok(_) => {}
            Err(nix::errno::Errno::EINTR) => continue,
            Err(_) => return,
        }
        let n = match nix::unistd::read(master.as_fd(), &mut buf) {
            Ok(0) => continue,
            Ok(n) => n,
            Err(nix::errno::Errno::EAGAIN | nix::errno::Errno::EINTR) => continue,
            Err(_) => {
                std::thread::sleep(Duration::from_millis(2));
                continue;
            }
        };
        for &b in &buf[..n] {
            let Some(r) = decoder.feed::<HostMessage>(b) else {
                continue;
            };
            let mut sh = shared.lock().unwrap();
            let msg = match r {
                Ok(m) => m,
                Err(_) => {
                    sh.state.frames_bad += 1;
                    sh.state.faults.insert(Faults::BAD_FRAME);
                    continue;
                }
            };
            sh.state.frames_ok += 1;
            sh.state.last_seq = msg.seq();
            match msg {
                HostMessage::Wheels(c) => {
                    sh.state.wheel_commands += 1;
                    sh.state.left = units_to_fraction(c.left);
                    sh.state.right = units_to_fraction(c.right);
                    sh.state.faults.remove(Faults::TTL_EXPIRED);
                    deadline = Some(Instant::now() + Duration::from_millis(c.ttl_ms as u64));
                }
                HostMessage::Stop { .. } => {
                    sh.state.stops += 1;
                    sh.state.left = 0.0;
                    sh.state.right = 0.0;
                    deadline = None;
                }
                HostMessage::Heartbeat { .. } => sh.state.heartbeats += 1,
            }
            if sh.mute {
                continue;
            }
            let status = Status {
                ack_seq: msg.seq(),
                faults: sh.state.faults,
                battery_mv,
                left: crate::protocol::fraction_to_units(sh.state.left),
                right: crate::protocol::fraction_to_units(sh.state.right),
                rx_errors: sh.state.frames_bad as u16,
                protocol: PROTOCOL_VERSION,
            };
            // Faults reported once are cleared (except a standing TTL stop).
            sh.state.faults.remove(Faults::BAD_FRAME);
            sh.state.faults.remove(Faults::RESET);
            let Ok(len) = encode_frame(&DeviceMessage::Status(status), &mut out) else {
                continue;
            };
            if sh.corrupt_replies > 0 {
                sh.corrupt_replies -= 1;
                out[len / 2] ^= 0x01;
                if out[len / 2] == 0 {
                    out[len / 2] = 0x02;
                }
            }
            sh.state.replies += 1;
            drop(sh);
            let _ = write_all(&master, &out[..len]);
        }
    }
}

fn write_all(fd: &OwnedFd, mut b: &[u8]) -> io::Result<()> {
    while !b.is_empty() {
        match nix::unistd::write(fd, b) {
            Ok(n) => b = &b[n..],
            Err(nix::errno::Errno::EINTR | nix::errno::Errno::EAGAIN) => {
                std::thread::sleep(Duration::from_micros(200))
            }
            Err(e) => return Err(e.into()),
        }
    }
    Ok(())
}
