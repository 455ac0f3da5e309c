//! Serial motor-controller driver (feature `motors-serial`).
//!
//! Speaks [`crate::protocol`] over a serial device (USB CDC-ACM such as
//! `/dev/ttyACM0`, or a UART) opened through `tokio-serial`'s re-export of the
//! blocking `serialport` API. The control tick is synchronous and
//! single-threaded, and one command is ~15 bytes: a blocking write into the
//! tty buffer takes microseconds, so an async runtime would only add a thread
//! and a cross-thread hand-off per tick. Replies are read without waiting
//! ([`SerialMotors::poll`] drains what has arrived), so a tick never blocks on
//! the controller.
//!
//! The link is watched: a write error or hang-up drops the port and the
//! driver reopens the same path with exponential back-off on later calls
//! (calls in between fail fast with [`ErrorKind::Disconnected`]); no status
//! for `link_timeout` while commands go out is [`ErrorKind::Timeout`]. Every
//! wheel command carries a time-to-live, so the controller stops by itself
//! when this process stops sending.

use crate::device::DeviceError;
use crate::protocol::{
    encode_frame, DeviceMessage, FrameDecoder, HostMessage, Status, WheelCommand, MAX_FRAME,
};
use crate::{ErrorKind, ErrorType, WheelMotors};
use std::io::{Read, Write};
use std::sync::Arc;
use std::time::{Duration, Instant};

pub use crate::settings::SerialMotorConfig;

/// Counters of the serial link (since the driver was opened).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SerialStats {
    /// Frames written.
    pub sent: u64,
    /// Status frames received and decoded.
    pub received: u64,
    /// Received frames dropped (bad COBS, CRC or payload; too long).
    pub dropped: u64,
    /// Times the link was lost (write error, hang-up).
    pub disconnects: u64,
    /// Successful reopenings after a loss.
    pub reconnects: u64,
    /// Failed reopen attempts.
    pub reconnect_failures: u64,
}

const HINT: &str =
    "check the controller's USB cable and power, and motors.serial.device in robot.toml";

/// The serial motor-controller driver; implements [`WheelMotors`].
pub struct SerialMotors {
    cfg: SerialMotorConfig,
    path: Arc<str>,
    port: Option<Box<dyn tokio_serial::SerialPort>>,
    seq: u32,
    tx: [u8; MAX_FRAME],
    rx: [u8; 256],
    decoder: FrameDecoder<MAX_FRAME>,
    status: Option<Status>,
    last_status_at: Option<Instant>,
    /// When the oldest message still without any status reply was sent.
    unanswered_since: Option<Instant>,
    backoff: Duration,
    next_attempt: Instant,
    stats: SerialStats,
}

impl std::fmt::Debug for SerialMotors {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SerialMotors")
            .field("device", &self.path)
            .field("connected", &self.port.is_some())
            .field("seq", &self.seq)
            .field("stats", &self.stats)
            .finish()
    }
}

impl SerialMotors {
    /// Opens the controller at `cfg.device`; fails with
    /// [`ErrorKind::Disconnected`] if it is not there.
    pub fn open(cfg: SerialMotorConfig) -> Result<Self, DeviceError> {
        let path: Arc<str> = Arc::from(cfg.device.as_str());
        let now = Instant::now();
        let mut m = SerialMotors {
            backoff: cfg.reconnect_min,
            cfg,
            path,
            port: None,
            seq: 0,
            tx: [0; MAX_FRAME],
            rx: [0; 256],
            decoder: FrameDecoder::new(),
            status: None,
            last_status_at: None,
            unanswered_since: None,
            next_attempt: now,
            stats: SerialStats::default(),
        };
        m.port = Some(m.open_port()?);
        Ok(m)
    }

    fn open_port(&self) -> Result<Box<dyn tokio_serial::SerialPort>, DeviceError> {
        let mut port = tokio_serial::new(self.cfg.device.as_str(), self.cfg.baud)
            .timeout(Duration::from_millis(10))
            .open()
            .map_err(|e| {
                let kind = match e.kind {
                    tokio_serial::ErrorKind::NoDevice => ErrorKind::Disconnected,
                    tokio_serial::ErrorKind::Io(k) => {
                        crate::device::io_kind(&std::io::Error::from(k))
                    }
                    _ => ErrorKind::Other,
                };
                let kind = if kind == ErrorKind::Other {
                    ErrorKind::Disconnected
                } else {
                    kind
                };
                DeviceError::new(
                    kind,
                    &self.path,
                    "cannot open the serial motor controller",
                    HINT,
                )
                .detail(e.description)
            })?;
        // A lone delimiter ends any half-sent frame on the controller's side.
        let _ = port.write_all(&[0]);
        Ok(port)
    }

    fn lost(&mut self, e: &std::io::Error) -> DeviceError {
        self.port = None;
        self.decoder.reset();
        self.stats.disconnects += 1;
        self.backoff = self.cfg.reconnect_min;
        self.next_attempt = Instant::now() + self.backoff;
        DeviceError::new(
            ErrorKind::Disconnected,
            &self.path,
            "serial link lost",
            HINT,
        )
        .io(e)
    }

    /// Reopens the port if it was lost and the back-off delay has passed.
    fn ensure_connected(&mut self) -> Result<(), DeviceError> {
        if self.port.is_some() {
            return Ok(());
        }
        let now = Instant::now();
        if now < self.next_attempt {
            return Err(DeviceError::new(
                ErrorKind::Disconnected,
                &self.path,
                "serial link down (waiting to reconnect)",
                HINT,
            ));
        }
        match self.open_port() {
            Ok(p) => {
                self.port = Some(p);
                self.stats.reconnects += 1;
                self.backoff = self.cfg.reconnect_min;
                self.unanswered_since = None;
                Ok(())
            }
            Err(e) => {
                self.stats.reconnect_failures += 1;
                self.backoff = (self.backoff * 2).min(self.cfg.reconnect_max);
                self.next_attempt = Instant::now() + self.backoff;
                Err(e)
            }
        }
    }

    fn send(&mut self, msg: HostMessage) -> Result<(), DeviceError> {
        self.ensure_connected()?;
        let n = encode_frame(&msg, &mut self.tx).map_err(|_| {
            DeviceError::new(
                ErrorKind::InvalidInput,
                &self.path,
                "frame encoding failed",
                "",
            )
        })?;
        let port = self.port.as_mut().expect("connected");
        let r = port.write_all(&self.tx[..n]);
        match r {
            Ok(()) => {
                self.stats.sent += 1;
                self.unanswered_since.get_or_insert_with(Instant::now);
                Ok(())
            }
            Err(e) => Err(self.lost(&e)),
        }
    }

    fn next_seq(&mut self) -> u32 {
        self.seq = self.seq.wrapping_add(1);
        self.seq
    }

    /// Reads and decodes every reply byte that has arrived, without waiting.
    pub fn poll(&mut self) -> Result<(), DeviceError> {
        loop {
            let Some(port) = self.port.as_mut() else {
                return Ok(());
            };
            let avail = match port.bytes_to_read() {
                Ok(n) => n as usize,
                Err(e) => {
                    let e = std::io::Error::other(e.description);
                    return Err(self.lost(&e));
                }
            };
            if avail == 0 {
                return Ok(());
            }
            let want = avail.min(self.rx.len());
            match port.read(&mut self.rx[..want]) {
                Ok(0) => {
                    let e = std::io::Error::from(std::io::ErrorKind::UnexpectedEof);
                    return Err(self.lost(&e));
                }
                Ok(n) => self.absorb(n),
                Err(e) if e.kind() == std::io::ErrorKind::TimedOut => return Ok(()),
                Err(e) => return Err(self.lost(&e)),
            }
        }
    }

    fn absorb(&mut self, n: usize) {
        for i in 0..n {
            let b = self.rx[i];
            match self.decoder.feed::<DeviceMessage>(b) {
                None => {}
                Some(Ok(DeviceMessage::Status(s))) => {
                    self.stats.received += 1;
                    self.status = Some(s);
                    self.last_status_at = Some(Instant::now());
                    self.unanswered_since = None;
                }
                Some(Err(_)) => self.stats.dropped += 1,
            }
        }
    }

    /// Blocks up to `timeout` until a status acknowledges sequence `seq`
    /// (or a later one); returns it, or [`ErrorKind::Timeout`].
    pub fn wait_ack(&mut self, seq: u32, timeout: Duration) -> Result<Status, DeviceError> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(s) = self.status {
                // Wrapping comparison: ack_seq is at or after seq.
                if s.ack_seq.wrapping_sub(seq) < u32::MAX / 2 {
                    return Ok(s);
                }
            }
            self.ensure_connected()?;
            let now = Instant::now();
            if now >= deadline {
                return Err(DeviceError::new(
                    ErrorKind::Timeout,
                    &self.path,
                    "no acknowledgement from the motor controller",
                    HINT,
                ));
            }
            let port = self.port.as_mut().expect("connected");
            let _ = port.set_timeout((deadline - now).min(Duration::from_millis(10)));
            match port.read(&mut self.rx) {
                Ok(0) => {
                    let e = std::io::Error::from(std::io::ErrorKind::UnexpectedEof);
                    return Err(self.lost(&e));
                }
                Ok(n) => self.absorb(n),
                Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {}
                Err(e) => return Err(self.lost(&e)),
            }
        }
    }

    /// Timeout if a message has gone unanswered for `link_timeout` (an idle
    /// pause is not a timeout: the clock starts at the first unanswered send).
    fn check_link(&mut self) -> Result<(), DeviceError> {
        let late = self
            .unanswered_since
            .is_some_and(|t| t.elapsed() > self.cfg.link_timeout);
        if late {
            return Err(DeviceError::new(
                ErrorKind::Timeout,
                &self.path,
                "motor controller stopped answering",
                HINT,
            ));
        }
        if let Some(s) = self.status {
            if s.faults.contains(crate::protocol::Faults::ESTOP) {
                return Err(DeviceError::new(
                    ErrorKind::Refused,
                    &self.path,
                    "controller reports its emergency stop engaged",
                    "release the hardware emergency stop",
                ));
            }
        }
        Ok(())
    }

    /// Sends a heartbeat (the controller answers with a status) and checks
    /// the link like [`WheelMotors::set_wheels`]; returns its sequence number.
    pub fn heartbeat(&mut self) -> Result<u32, DeviceError> {
        let seq = self.next_seq();
        self.send(HostMessage::Heartbeat { seq })?;
        self.poll()?;
        self.check_link()?;
        Ok(seq)
    }

    /// The newest status received, if any.
    pub fn status(&self) -> Option<Status> {
        self.status
    }
    /// Age of the newest status, if any.
    pub fn status_age(&self) -> Option<Duration> {
        self.last_status_at.map(|t| t.elapsed())
    }
    /// Link counters.
    pub fn stats(&self) -> SerialStats {
        self.stats
    }
    /// Sequence number of the last message sent.
    pub fn last_seq(&self) -> u32 {
        self.seq
    }
    /// True while the port is open.
    pub fn is_connected(&self) -> bool {
        self.port.is_some()
    }
    /// The device path.
    pub fn device(&self) -> &str {
        &self.path
    }
}

impl ErrorType for SerialMotors {
    type Error = DeviceError;
}

impl WheelMotors for SerialMotors {
    fn set_wheels(&mut self, left: f32, right: f32) -> Result<(), DeviceError> {
        let seq = self.next_seq();
        let cmd = WheelCommand::from_fractions(seq, self.cfg.ttl_ms, left, right);
        self.send(HostMessage::Wheels(cmd))?;
        self.poll()?;
        self.check_link()
    }
    fn release(&mut self) -> Result<(), DeviceError> {
        let seq = self.next_seq();
        self.send(HostMessage::Stop { seq })?;
        self.poll()
    }
}

impl Drop for SerialMotors {
    fn drop(&mut self) {
        // Best effort: stop now rather than after the TTL.
        if self.port.is_some() {
            let seq = self.next_seq();
            let _ = self.send(HostMessage::Stop { seq });
        }
    }
}
