//! The error type every Linux driver returns (`std`).

use crate::ErrorKind;
use std::sync::Arc;

/// A driver error: what failed, on which device, and what to do about it.
///
/// Building one does not allocate unless it carries a `detail` string (rare
/// paths: open failures, decoder messages); the device path is shared.
#[derive(Debug, Clone)]
pub struct DeviceError {
    /// The portable kind (the runtime stops the motors on Timeout/Disconnected).
    pub kind: ErrorKind,
    /// The device path (e.g. `/dev/video0`).
    pub device: Arc<str>,
    /// What failed (e.g. "capture timed out").
    pub what: &'static str,
    /// The OS error number, if any.
    pub errno: Option<i32>,
    /// Extra text (e.g. a decoder's message), if any.
    pub detail: Option<Arc<str>>,
    /// How to fix it (e.g. "check the cable; set camera.device in robot.toml").
    pub hint: &'static str,
}

impl DeviceError {
    /// An error of `kind` on `device`.
    pub fn new(kind: ErrorKind, device: &Arc<str>, what: &'static str, hint: &'static str) -> Self {
        DeviceError {
            kind,
            device: device.clone(),
            what,
            errno: None,
            detail: None,
            hint,
        }
    }
    /// Adds the OS error of `e` (and its kind, unless `kind` is already set
    /// to something more specific than [`ErrorKind::Other`]).
    pub fn io(mut self, e: &std::io::Error) -> Self {
        self.errno = e.raw_os_error();
        if self.errno.is_none() {
            self.detail = Some(Arc::from(e.to_string()));
        }
        if self.kind == ErrorKind::Other {
            self.kind = io_kind(e);
        }
        self
    }
    /// Adds a detail message.
    pub fn detail(mut self, d: impl Into<Arc<str>>) -> Self {
        self.detail = Some(d.into());
        self
    }
}

/// Classifies an OS error: ENOENT/ENODEV/ENXIO/EIO/EPIPE → Disconnected,
/// EAGAIN/ETIMEDOUT → Timeout, EACCES/EPERM/EBUSY → Refused.
pub fn io_kind(e: &std::io::Error) -> ErrorKind {
    use std::io::ErrorKind as K;
    match e.raw_os_error() {
        Some(2 | 5 | 6 | 19 | 32) => return ErrorKind::Disconnected, // ENOENT EIO ENXIO ENODEV EPIPE
        Some(11 | 110) => return ErrorKind::Timeout,                 // EAGAIN ETIMEDOUT
        Some(1 | 13 | 16) => return ErrorKind::Refused,              // EPERM EACCES EBUSY
        _ => {}
    }
    match e.kind() {
        K::NotFound | K::BrokenPipe | K::UnexpectedEof | K::NotConnected => ErrorKind::Disconnected,
        K::TimedOut | K::WouldBlock => ErrorKind::Timeout,
        K::PermissionDenied => ErrorKind::Refused,
        K::InvalidData => ErrorKind::InvalidData,
        K::InvalidInput => ErrorKind::InvalidInput,
        _ => ErrorKind::Other,
    }
}

impl crate::Error for DeviceError {
    fn kind(&self) -> ErrorKind {
        self.kind
    }
}

impl std::fmt::Display for DeviceError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.device, self.what)?;
        if let Some(n) = self.errno {
            write!(f, " ({})", std::io::Error::from_raw_os_error(n))?;
        }
        if let Some(d) = &self.detail {
            write!(f, " ({d})")?;
        }
        if !self.hint.is_empty() {
            write!(f, "; {}", self.hint)?;
        }
        Ok(())
    }
}

impl std::error::Error for DeviceError {}
