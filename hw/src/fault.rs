//! Fault injection through the HAL traits: wrappers around any camera,
//! actuator or teacher input that fail on a schedule of calls, so that a
//! test (or a bench run) can show what the runtime does when the hardware
//! misbehaves, with the product's own code in between.
//!
//! A [`Schedule`] maps call numbers (1-based, one call per control tick for
//! each HAL) to a fault; calls it does not name pass through untouched.
//!
//! ```
//! use dcoach_hw::fault::{CameraFault, FaultyCamera, Schedule};
//! use dcoach_hw::ErrorKind;
//! # struct Cam;
//! # impl dcoach_hw::ErrorType for Cam { type Error = ErrorKind; }
//! # impl dcoach_hw::Camera for Cam {
//! #     fn format(&self) -> dcoach_hw::FrameFormat {
//! #         dcoach_hw::FrameFormat { width: 64, height: 64, pixel: dcoach_hw::PixelFormat::Gray8 }
//! #     }
//! #     fn capture(&mut self, _: &mut [u8]) -> Result<dcoach_hw::Stamp, ErrorKind> { Ok(Default::default()) }
//! # }
//! // Captures 100..=129 time out, capture 200 delivers noise.
//! let schedule = Schedule::new()
//!     .during(100, 129, CameraFault::Error(ErrorKind::Timeout))
//!     .during(200, 200, CameraFault::Garbage);
//! let camera = FaultyCamera::new(Cam, schedule);
//! ```

use crate::signals::{ControlEvents, TeacherSignals};
use crate::{Actuator, Camera, CorrectionInput, Error, ErrorKind, ErrorType, FrameFormat, Stamp};

/// The most windows a schedule holds.
pub const MAX_WINDOWS: usize = 16;

/// Which calls fail, and how: windows of call numbers (1-based, inclusive).
#[derive(Debug, Clone)]
pub struct Schedule<F> {
    windows: heapless::Vec<(u64, u64, F), MAX_WINDOWS>,
}

impl<F: Copy> Default for Schedule<F> {
    fn default() -> Self {
        Self::new()
    }
}

impl<F: Copy> Schedule<F> {
    /// No faults.
    pub fn new() -> Self {
        Schedule {
            windows: heapless::Vec::new(),
        }
    }

    /// Adds `fault` for calls `first..=last` (panics past [`MAX_WINDOWS`]:
    /// a test's mistake).
    pub fn during(mut self, first: u64, last: u64, fault: F) -> Self {
        assert!(
            self.windows.push((first, last, fault)).is_ok(),
            "a schedule holds at most {MAX_WINDOWS} windows"
        );
        self
    }

    /// The fault of call `n`, if any (the first window that holds it).
    pub fn at(&self, n: u64) -> Option<F> {
        self.windows
            .iter()
            .find(|(a, b, _)| (*a..=*b).contains(&n))
            .map(|w| w.2)
    }
}

/// What a faulty camera does on a scheduled capture.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CameraFault {
    /// The capture fails with this error (a timeout, an unplugged camera).
    Error(ErrorKind),
    /// The frame arrives but holds noise (a corrupted transfer that decoded).
    Garbage,
    /// The frame arrives cut short; the driver reports it as bad data.
    Short,
}

/// A camera that fails on a schedule.
#[derive(Debug)]
pub struct FaultyCamera<C> {
    /// The real (or simulated) camera.
    pub inner: C,
    schedule: Schedule<CameraFault>,
    calls: u64,
    noise: u32,
}

impl<C> FaultyCamera<C> {
    /// `inner` failing as `schedule` says.
    pub fn new(inner: C, schedule: Schedule<CameraFault>) -> Self {
        FaultyCamera {
            inner,
            schedule,
            calls: 0,
            noise: 0x9E37_79B9,
        }
    }
}

impl<C: Camera> ErrorType for FaultyCamera<C> {
    type Error = ErrorKind;
}

impl<C: Camera> Camera for FaultyCamera<C> {
    fn format(&self) -> FrameFormat {
        self.inner.format()
    }
    fn capture(&mut self, out: &mut [u8]) -> Result<Stamp, ErrorKind> {
        self.calls += 1;
        let fault = self.schedule.at(self.calls);
        if let Some(CameraFault::Error(k)) = fault {
            return Err(k);
        }
        let stamp = self.inner.capture(out).map_err(|e| e.kind())?;
        match fault {
            Some(CameraFault::Garbage) => {
                for b in out.iter_mut() {
                    // xorshift32: noise without an allocation or a dependency.
                    self.noise ^= self.noise << 13;
                    self.noise ^= self.noise >> 17;
                    self.noise ^= self.noise << 5;
                    *b = self.noise as u8;
                }
                Ok(stamp)
            }
            Some(CameraFault::Short) => {
                let half = out.len() / 2;
                out[half..].fill(0);
                Err(ErrorKind::InvalidData)
            }
            _ => Ok(stamp),
        }
    }
}

/// What a faulty actuator does on a scheduled call.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ActuatorFault {
    /// Commands fail with this error (a serial write failure, an I²C NACK);
    /// the stop still reaches the motors.
    CommandFails(ErrorKind),
    /// Commands and stops fail (a controller that stopped answering, an
    /// unplugged cable); the motors are not reached at all.
    Unreachable(ErrorKind),
}

/// An actuator that fails on a schedule of ticks: call `n` is the `n`th
/// command or stop the tick loop makes while no stop came before it in the
/// same tick (a tick's stop after a failed command counts with it).
#[derive(Debug)]
pub struct FaultyActuator<M> {
    /// The real (or simulated) actuator.
    pub inner: M,
    schedule: Schedule<ActuatorFault>,
    calls: u64,
    current: Option<ActuatorFault>,
}

impl<M> FaultyActuator<M> {
    /// `inner` failing as `schedule` says.
    pub fn new(inner: M, schedule: Schedule<ActuatorFault>) -> Self {
        FaultyActuator {
            inner,
            schedule,
            calls: 0,
            current: None,
        }
    }
}

impl<M: Actuator> ErrorType for FaultyActuator<M> {
    type Error = ErrorKind;
}

impl<M: Actuator> Actuator for FaultyActuator<M> {
    fn dim(&self) -> usize {
        self.inner.dim()
    }
    fn command(&mut self, action: &[f32]) -> Result<(), ErrorKind> {
        self.calls += 1;
        self.current = self.schedule.at(self.calls);
        match self.current {
            Some(ActuatorFault::CommandFails(k) | ActuatorFault::Unreachable(k)) => Err(k),
            None => self.inner.command(action).map_err(|e| e.kind()),
        }
    }
    fn stop(&mut self) -> Result<(), ErrorKind> {
        match self.current.take() {
            Some(ActuatorFault::Unreachable(k)) => Err(k),
            _ => self.inner.stop().map_err(|e| e.kind()),
        }
    }
}

/// What a faulty teacher input does on a scheduled poll.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InputFault {
    /// Unplugged: `LINK_LOST` on the first poll of the window, no signal held
    /// while it lasts, `LINK_RESTORED` on the first poll after it.
    Unplugged,
    /// The poll fails (a flooding device, data that are no joystick events);
    /// no signal is used.
    Error(ErrorKind),
}

/// A teacher input that fails on a schedule of polls.
#[derive(Debug)]
pub struct FaultyInput<C> {
    /// The real (or simulated) input.
    pub inner: C,
    schedule: Schedule<InputFault>,
    calls: u64,
    unplugged: bool,
}

impl<C> FaultyInput<C> {
    /// `inner` failing as `schedule` says.
    pub fn new(inner: C, schedule: Schedule<InputFault>) -> Self {
        FaultyInput {
            inner,
            schedule,
            calls: 0,
            unplugged: false,
        }
    }
}

impl<C: CorrectionInput> ErrorType for FaultyInput<C> {
    type Error = ErrorKind;
}

impl<C: CorrectionInput> CorrectionInput for FaultyInput<C> {
    fn poll(&mut self, action: &[f32], out: &mut TeacherSignals) -> Result<(), ErrorKind> {
        self.calls += 1;
        // The inner input is polled every tick (a simulated teacher keeps its
        // own clock); what it says is dropped while the fault lasts.
        let inner = self.inner.poll(action, out).map_err(|e| e.kind());
        match self.schedule.at(self.calls) {
            Some(InputFault::Unplugged) => {
                *out = TeacherSignals::NONE;
                if !self.unplugged {
                    out.events.insert(ControlEvents::LINK_LOST);
                }
                self.unplugged = true;
                Err(ErrorKind::Disconnected)
            }
            Some(InputFault::Error(k)) => {
                *out = TeacherSignals::NONE;
                Err(k)
            }
            None => {
                if core::mem::take(&mut self.unplugged) {
                    out.events.insert(ControlEvents::LINK_RESTORED);
                }
                inner
            }
        }
    }
}
