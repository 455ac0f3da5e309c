//! Plain settings of every driver (`std`): filled from `robot.toml`
//! (by `dcoach_robot::config`) or built in code; each driver
//! module re-exports its own.

use crate::joystick::GamepadMapping;
use std::time::Duration;

/// Pixel format requested from a V4L2 camera.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum CaptureFormat {
    /// Motion-JPEG (decoded to luma).
    Mjpeg,
    /// Packed YUV 4:2:2 (the Y plane is taken).
    Yuyv,
    /// 8-bit grayscale.
    Grey,
}

impl CaptureFormat {
    /// The V4L2 fourcc code.
    pub const fn fourcc(self) -> [u8; 4] {
        match self {
            CaptureFormat::Mjpeg => *b"MJPG",
            CaptureFormat::Yuyv => *b"YUYV",
            CaptureFormat::Grey => *b"GREY",
        }
    }
}

/// Settings of the V4L2 camera.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraConfig {
    /// Device path (e.g. `/dev/video0`).
    pub device: String,
    /// Capture width in pixels.
    pub width: u32,
    /// Capture height in pixels.
    pub height: u32,
    /// Frame rate in frames per second.
    pub fps: u32,
    /// Pixel format to request.
    pub format: CaptureFormat,
    /// Longest wait for one frame.
    pub timeout: Duration,
    /// Number of driver (mmap) buffers.
    pub buffers: u32,
    /// Width of the frame handed to the agent, in pixels (area-averaged).
    pub out_width: u16,
    /// Height of the frame handed to the agent, in pixels.
    pub out_height: u16,
}

impl Default for CameraConfig {
    fn default() -> Self {
        CameraConfig {
            device: "/dev/video0".into(),
            width: 640,
            height: 480,
            fps: 30,
            format: CaptureFormat::Mjpeg,
            timeout: Duration::from_millis(500),
            buffers: 4,
            out_width: 64,
            out_height: 64,
        }
    }
}

/// The motor HAT revision.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum HatVersion {
    /// HAT v1 (DB18): direction and PWM on the PWM chip.
    V1,
    /// HAT v2 (DB19): as v1.
    V2,
    /// HAT v3 (DB21): right motor direction on Jetson GPIO.
    V3,
}

/// Jetson GPIO lines for the HAT v3 right-motor direction.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GpioDirection {
    /// GPIO character device (e.g. `/dev/gpiochip0`).
    pub chip: String,
    /// Line offset of "in1" (Jetson Nano board pin 33 = line 38).
    pub in1_line: u32,
    /// Line offset of "in2" (Jetson Nano board pin 31 = line 200).
    pub in2_line: u32,
}

impl Default for GpioDirection {
    fn default() -> Self {
        GpioDirection {
            chip: "/dev/gpiochip0".into(),
            in1_line: 38,
            in2_line: 200,
        }
    }
}

/// Settings of the PCA9685 motor driver.
#[derive(Debug, Clone, PartialEq)]
pub struct Pca9685Config {
    /// I²C bus device (e.g. `/dev/i2c-1`).
    pub i2c_device: String,
    /// 7-bit I²C address of the PWM chip (0x60 on the Duckiebot HAT).
    pub address: u8,
    /// HAT revision (channel map).
    pub hat: HatVersion,
    /// PWM frequency in Hz (1526 is the chip's maximum; Duckietown asks 1600).
    pub pwm_frequency_hz: f32,
    /// Wheel commands with |v| below this (fraction of full speed) release the motor.
    pub deadzone: f32,
    /// GPIO lines for the right motor's direction (HAT v3 only).
    pub gpio: GpioDirection,
}

impl Default for Pca9685Config {
    fn default() -> Self {
        Pca9685Config {
            i2c_device: "/dev/i2c-1".into(),
            address: 0x60,
            hat: HatVersion::V2,
            pwm_frequency_hz: 1600.0,
            deadzone: 0.01,
            gpio: GpioDirection::default(),
        }
    }
}

/// Settings of the serial motor driver.
#[derive(Debug, Clone, PartialEq)]
pub struct SerialMotorConfig {
    /// Device path (e.g. `/dev/ttyACM0`).
    pub device: String,
    /// Baud rate in bit/s (ignored by USB CDC-ACM devices).
    pub baud: u32,
    /// Time-to-live of each wheel command in milliseconds.
    pub ttl_ms: u16,
    /// No status for this long while sending → [`ErrorKind::Timeout`].
    pub link_timeout: Duration,
    /// First reconnect delay after the link dropped.
    pub reconnect_min: Duration,
    /// Longest reconnect delay (the back-off doubles up to it).
    pub reconnect_max: Duration,
}

impl Default for SerialMotorConfig {
    fn default() -> Self {
        SerialMotorConfig {
            device: "/dev/ttyACM0".into(),
            baud: 115_200,
            ttl_ms: 250,
            link_timeout: Duration::from_millis(500),
            reconnect_min: Duration::from_millis(50),
            reconnect_max: Duration::from_secs(2),
        }
    }
}

/// Settings of the gamepad input.
#[derive(Debug, Clone, PartialEq)]
pub struct GamepadConfig {
    /// Device path (e.g. `/dev/input/js0`).
    pub device: String,
    /// Axis/button → signal/event mapping.
    pub mapping: GamepadMapping,
    /// How often to retry opening a lost device.
    pub reconnect_interval: Duration,
}

impl Default for GamepadConfig {
    fn default() -> Self {
        GamepadConfig {
            device: "/dev/input/js0".into(),
            mapping: GamepadMapping::default(),
            reconnect_interval: Duration::from_millis(500),
        }
    }
}
