//! Hardware abstraction for the D-COACH agent.
//!
//! Small `no_std` traits in the `embedded-hal` style: every method is
//! fallible, every trait names an associated error type whose [`Error::kind`]
//! maps to a portable [`ErrorKind`], buffers are provided by the caller, and
//! `&mut T` implements each trait wherever `T` does. Simulated worlds
//! (crate `dcoach-sims`) and the Linux drivers (behind cargo features) both
//! implement these traits, so the agent's runtime drives either without
//! knowing which.
//!
//! One control tick uses them in this order (see `docs/architecture.md`):
//! [`Clock::wait_until`] → [`StateSensor::read_state`] or [`Camera::capture`]
//! → [`Actuator::command`] → [`CorrectionInput::poll`] →
//! [`EpisodeMonitor::outcome`].
#![cfg_attr(not(feature = "std"), no_std)]
#![deny(missing_docs)]

#[cfg(test)]
extern crate std;

pub mod joystick;
pub mod kinematics;
pub mod protocol;
pub mod signals;

#[cfg(feature = "camera-v4l")]
pub mod camera;
#[cfg(feature = "std")]
pub mod device;
pub mod fault;
pub mod frame;
#[cfg(feature = "gamepad")]
pub mod gamepad;
pub mod mjpeg;
#[cfg(feature = "motors-pca9685")]
pub mod pca9685;
#[cfg(feature = "motors-serial")]
pub mod serial;
#[cfg(feature = "std")]
pub mod settings;
#[cfg(feature = "motors-serial")]
pub mod sim_controller;

pub use kinematics::{DuckieDrive, Kinematics};
pub use signals::{ControlEvents, TeacherSignals};

/// A portable classification of a HAL error, so the runtime can react without
/// knowing the driver (e.g. stop the motors on [`ErrorKind::Timeout`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum ErrorKind {
    /// The device did not answer in time (camera frame late, serial reply missing).
    Timeout,
    /// The device is gone (unplugged, closed, never opened).
    Disconnected,
    /// Data arrived but was malformed (bad frame, bad checksum); it was dropped.
    InvalidData,
    /// A caller-provided buffer or argument does not fit the device's format.
    InvalidInput,
    /// The device refused the request (permission, busy, fault flag set).
    Refused,
    /// Anything else.
    Other,
}

/// A HAL error that can be classified portably.
pub trait Error: core::fmt::Debug {
    /// The portable kind of this error.
    fn kind(&self) -> ErrorKind;
}

impl Error for core::convert::Infallible {
    fn kind(&self) -> ErrorKind {
        match *self {}
    }
}

impl Error for ErrorKind {
    fn kind(&self) -> ErrorKind {
        *self
    }
}

/// Names the error type of a HAL implementation.
pub trait ErrorType {
    /// Error returned by this implementation's methods.
    type Error: Error;
}

impl<T: ErrorType + ?Sized> ErrorType for &mut T {
    type Error = T::Error;
}

/// Time in nanoseconds since an arbitrary, fixed origin (monotonic).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
pub struct Instant(pub u64);

impl Instant {
    /// Nanoseconds since the clock's origin.
    pub const fn nanos(self) -> u64 {
        self.0
    }
    /// Seconds since the clock's origin.
    pub fn secs_f64(self) -> f64 {
        self.0 as f64 * 1e-9
    }
    /// This instant plus `ns` nanoseconds.
    pub const fn plus_nanos(self, ns: u64) -> Instant {
        Instant(self.0 + ns)
    }
    /// Nanoseconds from `earlier` to `self` (0 if `earlier` is later).
    pub const fn since(self, earlier: Instant) -> u64 {
        self.0.saturating_sub(earlier.0)
    }
}

/// A monotonic clock that can wait for an absolute deadline.
///
/// The real clock sleeps; a simulated clock jumps to the deadline at once, so
/// tests run the same runtime code faster than real time.
pub trait Clock: ErrorType {
    /// The current time.
    fn now(&mut self) -> Instant;
    /// Blocks until `deadline` (returns at once if it has passed).
    fn wait_until(&mut self, deadline: Instant) -> Result<(), Self::Error>;
}

impl<T: Clock + ?Sized> Clock for &mut T {
    fn now(&mut self) -> Instant {
        T::now(self)
    }
    fn wait_until(&mut self, deadline: Instant) -> Result<(), Self::Error> {
        T::wait_until(self, deadline)
    }
}

/// Metadata of one reading or frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Stamp {
    /// When the data was taken (the sensor's clock, or the sim clock).
    pub time: Instant,
    /// A counter the source increments per reading; a repeat means stale data.
    pub sequence: u32,
}

/// A sensor that fills a low-dimensional state vector (e.g. Cart-Pole's
/// position, velocity, angle, angular rate).
pub trait StateSensor: ErrorType {
    /// Number of values [`read_state`](Self::read_state) writes.
    fn dim(&self) -> usize;
    /// Writes the current state into `out[..dim]`.
    fn read_state(&mut self, out: &mut [f32]) -> Result<Stamp, Self::Error>;
}

impl<T: StateSensor + ?Sized> StateSensor for &mut T {
    fn dim(&self) -> usize {
        T::dim(self)
    }
    fn read_state(&mut self, out: &mut [f32]) -> Result<Stamp, Self::Error> {
        T::read_state(self, out)
    }
}

/// Pixel layout of a camera frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PixelFormat {
    /// 8-bit grayscale, one byte per pixel.
    Gray8,
    /// 8-bit RGB, three bytes per pixel, row-major.
    Rgb8,
}

impl PixelFormat {
    /// Bytes per pixel.
    pub const fn bytes_per_pixel(self) -> usize {
        match self {
            PixelFormat::Gray8 => 1,
            PixelFormat::Rgb8 => 3,
        }
    }
}

/// Size and layout of the frames a camera delivers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct FrameFormat {
    /// Width in pixels.
    pub width: u16,
    /// Height in pixels.
    pub height: u16,
    /// Pixel layout.
    pub pixel: PixelFormat,
}

impl FrameFormat {
    /// Bytes one frame occupies.
    pub const fn len(&self) -> usize {
        self.width as usize * self.height as usize * self.pixel.bytes_per_pixel()
    }
    /// True for a zero-sized format.
    pub const fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// A camera that copies its newest frame into a caller-provided buffer.
pub trait Camera: ErrorType {
    /// The layout of the frames [`capture`](Self::capture) writes.
    fn format(&self) -> FrameFormat;
    /// Waits (bounded by the driver's timeout) for a frame and writes it into
    /// `out[..format().len()]`. A timeout returns [`ErrorKind::Timeout`].
    fn capture(&mut self, out: &mut [u8]) -> Result<Stamp, Self::Error>;
}

impl<T: Camera + ?Sized> Camera for &mut T {
    fn format(&self) -> FrameFormat {
        T::format(self)
    }
    fn capture(&mut self, out: &mut [u8]) -> Result<Stamp, Self::Error> {
        T::capture(self, out)
    }
}

/// An actuator that executes the agent's action (motors, a simulated car).
///
/// The action is in the policy's own units, one value per action dimension,
/// each inside the preset's bounds (Cart-Pole: force fraction in [-1, 1];
/// Car Racing: steer [-1, 1], gas [0, 1], brake [0, 1]; Duckie: forward
/// velocity fraction and steering in [-1, 1]). Drivers map it to hardware
/// units (kinematics, duty cycles).
pub trait Actuator: ErrorType {
    /// Number of action dimensions.
    fn dim(&self) -> usize;
    /// Executes `action[..dim]`.
    fn command(&mut self, action: &[f32]) -> Result<(), Self::Error>;
    /// Stops at once (motors released / zero force). Must be safe to call
    /// repeatedly and after an error.
    fn stop(&mut self) -> Result<(), Self::Error>;
}

impl<T: Actuator + ?Sized> Actuator for &mut T {
    fn dim(&self) -> usize {
        T::dim(self)
    }
    fn command(&mut self, action: &[f32]) -> Result<(), Self::Error> {
        T::command(self, action)
    }
    fn stop(&mut self) -> Result<(), Self::Error> {
        T::stop(self)
    }
}

/// Differential-drive wheel motors (the Duckiebot's two DC motors).
pub trait WheelMotors: ErrorType {
    /// Sets the wheel commands, each in [-1, 1] (fraction of full speed,
    /// sign = direction).
    fn set_wheels(&mut self, left: f32, right: f32) -> Result<(), Self::Error>;
    /// Releases both motors.
    fn release(&mut self) -> Result<(), Self::Error>;
}

impl<T: WheelMotors + ?Sized> WheelMotors for &mut T {
    fn set_wheels(&mut self, left: f32, right: f32) -> Result<(), Self::Error> {
        T::set_wheels(self, left, right)
    }
    fn release(&mut self) -> Result<(), Self::Error> {
        T::release(self)
    }
}

/// The teacher's input device: a gamepad, a keyboard, or a simulated teacher.
pub trait CorrectionInput: ErrorType {
    /// Reports the signals held *now* and the control events since the last
    /// poll. `action` is the action the agent just executed (a simulated
    /// teacher compares it with its own; a person sees it on the robot).
    fn poll(&mut self, action: &[f32], out: &mut TeacherSignals) -> Result<(), Self::Error>;
}

impl<T: CorrectionInput + ?Sized> CorrectionInput for &mut T {
    fn poll(&mut self, action: &[f32], out: &mut TeacherSignals) -> Result<(), Self::Error> {
        T::poll(self, action, out)
    }
}

/// Why an episode ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum EpisodeEnd {
    /// The task failed (pole fell, car left the playfield, robot left the lane).
    Failed,
    /// The time or step limit was reached.
    TimeLimit,
    /// The task was completed (lap finished).
    Completed,
    /// The teacher ended it (end-episode button).
    Teacher,
}

/// What one step scored and whether the episode is over.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepOutcome {
    /// Reward of the step (a yardstick only; never used for learning).
    pub reward: f64,
    /// `Some` when the episode ended with this step.
    pub end: Option<EpisodeEnd>,
    /// Task progress so far in [0, 1] where the world measures it (Duckie:
    /// fraction of the track length travelled); negative when unknown.
    pub progress: f64,
}

/// Scores episodes and starts new ones: a simulated world, or on the robot a
/// monitor of the teacher's end-episode button and the episode time limit.
pub trait EpisodeMonitor: ErrorType {
    /// The outcome of the step just executed.
    fn outcome(&mut self) -> StepOutcome;
    /// Starts a new episode (a sim resets its world; the robot waits for the
    /// teacher's start button).
    fn reset(&mut self) -> Result<(), Self::Error>;
    /// True if the runtime must hold the actuator stopped until the
    /// teacher's START, at the run's start and after every [`reset`](Self::reset)
    /// (the robot); false (the default) starts the next episode at once (sims).
    fn waits_for_start(&self) -> bool {
        false
    }
}

impl<T: EpisodeMonitor + ?Sized> EpisodeMonitor for &mut T {
    fn outcome(&mut self) -> StepOutcome {
        T::outcome(self)
    }
    fn reset(&mut self) -> Result<(), Self::Error> {
        T::reset(self)
    }
    fn waits_for_start(&self) -> bool {
        T::waits_for_start(self)
    }
}
