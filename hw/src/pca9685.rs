//! Stock Duckiebot motors: the PCA9685-compatible PWM chip of the motor HAT
//! on I²C (feature `motors-pca9685`).
//!
//! Mirrors Duckietown's `DaguWheelsDriver` + Adafruit MotorHAT code: each
//! motor has two direction channels (`in1`, `in2`) driven fully on/off and a
//! PWM channel whose 8-bit duty is `floor(|v| * 195 + 60)` (capped at 255,
//! written as `duty * 16` of 4096); `|v|` below the dead-zone releases the
//! motor (both direction channels off, PWM off). Forward (`v > 0`):
//! `in1` on, `in2` off; backward: the reverse. HAT v1/v2: left
//! (in1, in2, pwm) = (10, 9, 8), right = (11, 12, 13). HAT v3 (DB21): left
//! the same; the right motor's direction comes from two Jetson GPIO lines
//! (board pins 33 = in1, 31 = in2) through the GPIO character device, its PWM
//! from channel 13. Only changed outputs are written, so a steady command
//! costs no I²C traffic.

use crate::device::DeviceError;
use crate::{ErrorKind, ErrorType, WheelMotors};
use embedded_hal::digital::OutputPin;
use embedded_hal::i2c::I2c;
use pwm_pca9685::{Address, Channel, Pca9685};
use std::sync::Arc;

/// PWM-chip channels of one motor.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MotorChannels {
    /// Direction channel "in1" (on = forward).
    pub in1: u8,
    /// Direction channel "in2" (on = backward).
    pub in2: u8,
    /// Speed (PWM) channel.
    pub pwm: u8,
}

/// Left motor channels (all HAT versions).
pub const LEFT_CHANNELS: MotorChannels = MotorChannels {
    in1: 10,
    in2: 9,
    pwm: 8,
};
/// Right motor channels (HAT v1/v2; v3 uses only `pwm`).
pub const RIGHT_CHANNELS: MotorChannels = MotorChannels {
    in1: 11,
    in2: 12,
    pwm: 13,
};

pub use crate::settings::{GpioDirection, HatVersion, Pca9685Config};

/// Duckietown's duty mapping: `None` (release) below the dead-zone, else the
/// direction (`true` = forward) and the 8-bit duty `floor(|v|*195 + 60)`
/// capped at 255. NaN releases.
pub fn duty(v: f32, deadzone: f32) -> Option<(bool, u8)> {
    if v.is_nan() || v.abs() < deadzone {
        return None;
    }
    let d = (v.abs().min(1.0) * 195.0 + 60.0) as u32; // truncation = floor for ≥ 0
    Some((v > 0.0, d.min(255) as u8))
}

/// The prescale register value for a PWM frequency in Hz (Adafruit's
/// formula: `round(25 MHz / (4096 f) - 1)`, at least 3).
pub fn prescale(freq_hz: f32) -> u8 {
    let p = 25_000_000.0 / (4096.0 * freq_hz) - 1.0;
    ((p + 0.5) as i32).clamp(3, 255) as u8
}

/// A pin that does nothing (for HATs without GPIO direction).
#[derive(Debug, Clone, Copy, Default)]
pub struct NoPin;

impl embedded_hal::digital::ErrorType for NoPin {
    type Error = core::convert::Infallible;
}

impl OutputPin for NoPin {
    fn set_low(&mut self) -> Result<(), Self::Error> {
        Ok(())
    }
    fn set_high(&mut self) -> Result<(), Self::Error> {
        Ok(())
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Out {
    Release,
    Drive { forward: bool, duty: u8 },
}

const HINT: &str = "enable I2C (the HAT must show at 0x60 in `i2cdetect -y 1`), run privileged, or set motors.pca9685 in robot.toml";

/// The stock Duckiebot motor driver; implements [`WheelMotors`].
///
/// Generic over the I²C bus and the GPIO pin type so tests run it on
/// `embedded-hal-mock`; [`Pca9685Motors::open`] builds the Linux one.
pub struct Pca9685Motors<I2C, P = NoPin> {
    chip: Pca9685<I2C>,
    right_gpio: Option<(P, P)>,
    deadzone: f32,
    device: Arc<str>,
    last: [Option<Out>; 2],
}

impl<I2C, P> std::fmt::Debug for Pca9685Motors<I2C, P> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Pca9685Motors")
            .field("device", &self.device)
            .field("gpio", &self.right_gpio.is_some())
            .field("last", &self.last)
            .finish()
    }
}

/// I²C on Linux through `i2c-dev` `write(2)`/`read(2)` on one open file,
/// without allocating (`linux-embedded-hal`'s `I2cdev` builds a `Vec` of
/// messages per transfer). Each operation of a transaction is its own
/// transfer, which is all the PCA9685 needs (single register writes).
pub struct LinuxI2c {
    dev: linux_embedded_hal::i2cdev::linux::LinuxI2CDevice,
    address: u8,
}

impl std::fmt::Debug for LinuxI2c {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LinuxI2c")
            .field("address", &self.address)
            .finish()
    }
}

/// An I²C error of [`LinuxI2c`] (the OS error).
#[derive(Debug)]
pub struct LinuxI2cError(pub std::io::Error);

impl embedded_hal::i2c::Error for LinuxI2cError {
    fn kind(&self) -> embedded_hal::i2c::ErrorKind {
        use embedded_hal::i2c::{ErrorKind as K, NoAcknowledgeSource};
        match self.0.raw_os_error() {
            // ENXIO, EREMOTEIO: Linux i2c drivers' "no ACK".
            Some(6 | 121) => K::NoAcknowledge(NoAcknowledgeSource::Unknown),
            _ => K::Other,
        }
    }
}

impl LinuxI2c {
    /// Opens `/dev/i2c-N` for the chip at 7-bit `address`.
    pub fn open(path: &str, address: u8) -> std::io::Result<Self> {
        let dev = linux_embedded_hal::i2cdev::linux::LinuxI2CDevice::new(path, address as u16)
            .map_err(std::io::Error::from)?;
        Ok(LinuxI2c { dev, address })
    }
}

impl embedded_hal::i2c::ErrorType for LinuxI2c {
    type Error = LinuxI2cError;
}

impl I2c for LinuxI2c {
    fn transaction(
        &mut self,
        address: u8,
        ops: &mut [embedded_hal::i2c::Operation<'_>],
    ) -> Result<(), LinuxI2cError> {
        use linux_embedded_hal::i2cdev::core::I2CDevice;
        let io = |e: linux_embedded_hal::i2cdev::linux::LinuxI2CError| {
            LinuxI2cError(std::io::Error::from(e))
        };
        if address != self.address {
            self.dev.set_slave_address(address as u16).map_err(io)?;
            self.address = address;
        }
        for op in ops {
            match op {
                embedded_hal::i2c::Operation::Write(w) => self.dev.write(w).map_err(io)?,
                embedded_hal::i2c::Operation::Read(r) => self.dev.read(r).map_err(io)?,
            }
        }
        Ok(())
    }
}

/// The Linux driver type: `/dev/i2c-N` and GPIO character-device pins.
pub type LinuxPca9685Motors = Pca9685Motors<LinuxI2c, linux_embedded_hal::CdevPin>;

impl LinuxPca9685Motors {
    /// Opens the I²C bus (and the GPIO lines for HAT v3), configures the
    /// chip and releases both motors.
    pub fn open(cfg: &Pca9685Config) -> Result<Self, DeviceError> {
        let dev: Arc<str> = Arc::from(cfg.i2c_device.as_str());
        let i2c = LinuxI2c::open(&cfg.i2c_device, cfg.address).map_err(|io| {
            let kind = match crate::device::io_kind(&io) {
                ErrorKind::Refused => ErrorKind::Refused,
                _ => ErrorKind::Disconnected,
            };
            DeviceError::new(kind, &dev, "cannot open the I2C bus of the motor HAT", HINT).io(&io)
        })?;
        let gpio = if cfg.hat == HatVersion::V3 {
            Some((
                open_line(&cfg.gpio, cfg.gpio.in1_line)?,
                open_line(&cfg.gpio, cfg.gpio.in2_line)?,
            ))
        } else {
            None
        };
        Pca9685Motors::new(i2c, gpio, cfg)
    }
}

fn open_line(g: &GpioDirection, line: u32) -> Result<linux_embedded_hal::CdevPin, DeviceError> {
    use linux_embedded_hal::gpio_cdev::{Chip, LineRequestFlags};
    let dev: Arc<str> = Arc::from(g.chip.as_str());
    let fail = |e: linux_embedded_hal::gpio_cdev::Error| {
        DeviceError::new(
            ErrorKind::Disconnected,
            &dev,
            "cannot open the HAT v3 right-motor direction GPIO line",
            "check motors.pca9685.gpio (chip, in1_line, in2_line; `gpioinfo` lists them) or run privileged",
        )
        .detail(format!("line {line}: {e}"))
    };
    let mut chip = Chip::new(&g.chip).map_err(fail)?;
    let handle = chip
        .get_line(line)
        .and_then(|l| l.request(LineRequestFlags::OUTPUT, 0, "dcoach-motor"))
        .map_err(fail)?;
    linux_embedded_hal::CdevPin::new(handle).map_err(fail)
}

impl<I2C, E, P> Pca9685Motors<I2C, P>
where
    I2C: I2c<Error = E>,
    E: embedded_hal::i2c::Error,
    P: OutputPin,
{
    /// Wraps an I²C bus (and, for HAT v3, the right motor's in1/in2 pins):
    /// sets the PWM frequency, wakes the chip and releases both motors.
    pub fn new(
        i2c: I2C,
        right_gpio: Option<(P, P)>,
        cfg: &Pca9685Config,
    ) -> Result<Self, DeviceError> {
        let device: Arc<str> = Arc::from(cfg.i2c_device.as_str());
        let chip = Pca9685::new(i2c, Address::from(cfg.address)).map_err(|_| {
            DeviceError::new(
                ErrorKind::InvalidInput,
                &device,
                "invalid PWM chip address",
                HINT,
            )
        })?;
        if cfg.hat == HatVersion::V3 && right_gpio.is_none() {
            return Err(DeviceError::new(
                ErrorKind::InvalidInput,
                &device,
                "HAT v3 needs the right motor's direction GPIO pins",
                "set motors.pca9685.gpio in robot.toml",
            ));
        }
        let mut m = Pca9685Motors {
            chip,
            right_gpio: if cfg.hat == HatVersion::V3 {
                right_gpio
            } else {
                None
            },
            deadzone: cfg.deadzone,
            device,
            last: [None, None],
        };
        let ps = prescale(cfg.pwm_frequency_hz);
        m.chip.set_prescale(ps).map_err(|e| m.err(e))?;
        m.chip.enable().map_err(|e| m.err(e))?;
        m.release()?;
        Ok(m)
    }

    fn err(&self, e: pwm_pca9685::Error<E>) -> DeviceError {
        match e {
            pwm_pca9685::Error::I2C(e) => {
                use embedded_hal::i2c::ErrorKind as K;
                let (kind, what) = match e.kind() {
                    K::NoAcknowledge(_) => {
                        (ErrorKind::Disconnected, "the PWM chip does not answer")
                    }
                    _ => (ErrorKind::Other, "I2C transfer to the PWM chip failed"),
                };
                DeviceError::new(kind, &self.device, what, HINT).detail(format!("{e:?}"))
            }
            pwm_pca9685::Error::InvalidInputData => DeviceError::new(
                ErrorKind::InvalidInput,
                &self.device,
                "invalid PWM value",
                "",
            ),
        }
    }

    fn pin(&mut self, ch: u8, on: bool) -> Result<(), DeviceError> {
        let c = channel(ch);
        let r = if on {
            // Full-on first, then clear full-off (which takes precedence), so
            // the output never shows a stray PWM wave in between.
            self.chip
                .set_channel_full_on(c, 0)
                .and_then(|_| self.chip.set_channel_off(c, 0))
        } else {
            self.chip.set_channel_full_off(c)
        };
        r.map_err(|e| self.err(e))
    }

    fn speed(&mut self, ch: u8, duty: u8) -> Result<(), DeviceError> {
        let c = channel(ch);
        let r = if duty == 0 {
            self.chip.set_channel_full_off(c)
        } else {
            self.chip.set_channel_on_off(c, 0, duty as u16 * 16)
        };
        r.map_err(|e| self.err(e))
    }

    fn gpio_dir(&mut self, in1: bool, in2: bool) -> Result<(), DeviceError> {
        let dev = self.device.clone();
        let Some((p1, p2)) = self.right_gpio.as_mut() else {
            return Ok(());
        };
        let set = |p: &mut P, on: bool| if on { p.set_high() } else { p.set_low() };
        set(p1, in1).and_then(|_| set(p2, in2)).map_err(|e| {
            use embedded_hal::digital::Error as _;
            DeviceError::new(
                ErrorKind::Other,
                &dev,
                "setting the right-motor direction GPIO failed",
                "",
            )
            .detail(format!("{:?}", e.kind()))
        })
    }

    fn apply(&mut self, motor: usize, out: Out, force: bool) -> Result<(), DeviceError> {
        let prev = self.last[motor];
        if !force && prev == Some(out) {
            return Ok(());
        }
        // Forget the cached state until the writes succeed.
        self.last[motor] = None;
        let ch = if motor == 0 {
            LEFT_CHANNELS
        } else {
            RIGHT_CHANNELS
        };
        let gpio = motor == 1 && self.right_gpio.is_some();
        let (duty, dir) = match out {
            Out::Release => (0, None),
            Out::Drive { forward, duty } => (duty, Some(forward)),
        };
        let prev_dir = match prev {
            Some(Out::Drive { forward, .. }) => Some(Some(forward)),
            Some(Out::Release) => Some(None),
            None => None,
        };
        let prev_duty = match prev {
            Some(Out::Drive { duty, .. }) => Some(duty),
            Some(Out::Release) => Some(0),
            None => None,
        };
        if force || prev_duty != Some(duty) {
            self.speed(ch.pwm, duty)?;
        }
        if force || prev_dir != Some(dir) {
            let (in1, in2) = match dir {
                Some(true) => (true, false),
                Some(false) => (false, true),
                None => (false, false),
            };
            if gpio {
                self.gpio_dir(in1, in2)?;
            } else if in1 {
                // Adafruit order: switch the "off" side first.
                self.pin(ch.in2, in2)?;
                self.pin(ch.in1, in1)?;
            } else {
                self.pin(ch.in1, in1)?;
                self.pin(ch.in2, in2)?;
            }
        }
        self.last[motor] = Some(out);
        Ok(())
    }

    fn out_for(&self, v: f32) -> Out {
        match duty(v, self.deadzone) {
            None => Out::Release,
            Some((forward, duty)) => Out::Drive { forward, duty },
        }
    }

    /// Releases both motors and returns the I²C bus.
    pub fn destroy(mut self) -> I2C {
        let _ = self.release();
        self.chip.destroy()
    }
}

fn channel(n: u8) -> Channel {
    use Channel::*;
    [
        C0, C1, C2, C3, C4, C5, C6, C7, C8, C9, C10, C11, C12, C13, C14, C15,
    ][n as usize & 15]
}

impl<I2C, P> ErrorType for Pca9685Motors<I2C, P> {
    type Error = DeviceError;
}

impl<I2C, E, P> WheelMotors for Pca9685Motors<I2C, P>
where
    I2C: I2c<Error = E>,
    E: embedded_hal::i2c::Error,
    P: OutputPin,
{
    fn set_wheels(&mut self, left: f32, right: f32) -> Result<(), DeviceError> {
        let (l, r) = (self.out_for(left), self.out_for(right));
        self.apply(0, l, false)?;
        self.apply(1, r, false)
    }
    /// Always writes (never trusts the cache), so a stop after an error
    /// still reaches the chip.
    fn release(&mut self) -> Result<(), DeviceError> {
        let a = self.apply(0, Out::Release, true);
        let b = self.apply(1, Out::Release, true);
        a.and(b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn duckietown_duty_mapping() {
        assert_eq!(duty(0.0, 0.01), None);
        assert_eq!(duty(0.005, 0.01), None);
        assert_eq!(duty(-0.009, 0.01), None);
        assert_eq!(duty(f32::NAN, 0.01), None);
        assert_eq!(duty(0.01, 0.01), Some((true, 61))); // floor(1.95 + 60)
        assert_eq!(duty(0.5, 0.01), Some((true, 157))); // floor(97.5 + 60)
        assert_eq!(duty(-1.0, 0.01), Some((false, 255)));
        assert_eq!(duty(3.0, 0.01), Some((true, 255)));
        assert_eq!(duty(0.19, 0.2), None);
    }

    #[test]
    fn prescale_for_duckietown_frequency() {
        assert_eq!(prescale(1600.0), 3);
        assert_eq!(prescale(60.0), 101);
        assert_eq!(prescale(100_000.0), 3);
    }
}
