//! `robot.toml`: the robot's one configuration file, and
//! Duckietown's kinematics calibration file.
//!
//! [`load`] reads and validates a file; [`parse`] does the same for a
//! string. Validation collects every problem and names each by its key and
//! the allowed values, e.g.
//! `motors.driver: unknown value "i2c"; expected one of "pca9685", "serial"`.
//! Relative paths in the file are taken relative to the file's folder.
//! See `config/robot.db21.toml` and `config/robot.db19.toml`.

use dcoach_hw::joystick::{AxisMap, ButtonAction, ButtonMap, GamepadMapping};
use dcoach_hw::kinematics::{CalibrationRange, Kinematics, CALIBRATION_RANGES};
use dcoach_hw::settings::{
    CameraConfig, CaptureFormat, GamepadConfig, GpioDirection, HatVersion, Pca9685Config,
    SerialMotorConfig,
};
use dcoach_hw::signals::ControlEvents;
use serde::Deserialize;
use std::fmt;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// The learning preset named in the file (the agent interprets it).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Preset {
    /// `"cartpole"`.
    Cartpole,
    /// `"car_racing"`.
    CarRacing,
    /// `"duckie"`.
    Duckie,
}

impl Preset {
    /// The name as written in `robot.toml`.
    pub const fn name(self) -> &'static str {
        match self {
            Preset::Cartpole => "cartpole",
            Preset::CarRacing => "car_racing",
            Preset::Duckie => "duckie",
        }
    }
}

/// Which motor driver to use, with its settings.
#[derive(Debug, Clone, PartialEq)]
pub enum MotorsConfig {
    /// Stock HAT: PCA9685 on I²C (`motors.driver = "pca9685"`).
    Pca9685(Pca9685Config),
    /// Serial microcontroller (`motors.driver = "serial"`).
    Serial(SerialMotorConfig),
}

/// Where files live.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Paths {
    /// Folder for checkpoints.
    pub checkpoint_dir: PathBuf,
    /// Folder for session logs.
    pub log_dir: PathBuf,
    /// Frozen image encoder file, if the preset uses one.
    pub encoder: Option<PathBuf>,
    /// Policy to start from (model file), if any.
    pub policy: Option<PathBuf>,
}

/// A validated `robot.toml`.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotConfig {
    /// Robot name (free text, for logs).
    pub name: String,
    /// Control ticks per second, in Hz.
    pub tick_rate_hz: f64,
    /// Learning preset.
    pub preset: Preset,
    /// Camera, if the file has a `[camera]` section.
    pub camera: Option<CameraConfig>,
    /// Motor driver and its settings.
    pub motors: MotorsConfig,
    /// Gamepad and its mapping.
    pub gamepad: GamepadConfig,
    /// Kinematics: the calibration file's values (or Duckietown's defaults)
    /// plus `v_max`/`omega_max`.
    pub kinematics: Kinematics,
    /// The calibration file read, if any.
    pub calibration_path: Option<PathBuf>,
    /// File locations.
    pub paths: Paths,
}

/// Why a configuration was rejected: every problem, each naming its key.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ConfigError {
    /// The file, if one was read.
    pub file: Option<PathBuf>,
    /// `(key, message)` pairs; key is dotted (`motors.serial.baud`), or
    /// empty for a syntax error.
    pub problems: Vec<(String, String)>,
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let file = self.file.as_ref().map(|p| p.display().to_string());
        let file = file.as_deref().unwrap_or("robot.toml");
        for (i, (k, m)) in self.problems.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            if k.is_empty() {
                write!(f, "{file}: {m}")?;
            } else {
                write!(f, "{file}: {k}: {m}")?;
            }
        }
        Ok(())
    }
}

impl std::error::Error for ConfigError {}

// ---- the file as written -------------------------------------------------

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawFile {
    name: Option<String>,
    tick_rate_hz: Option<f64>,
    preset: Option<String>,
    camera: Option<RawCamera>,
    motors: Option<RawMotors>,
    gamepad: Option<RawGamepad>,
    calibration: Option<RawCalibration>,
    paths: Option<RawPaths>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawCamera {
    device: Option<String>,
    width: Option<i64>,
    height: Option<i64>,
    fps: Option<i64>,
    format: Option<String>,
    timeout_ms: Option<i64>,
    buffers: Option<i64>,
    out_width: Option<i64>,
    out_height: Option<i64>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawMotors {
    driver: Option<String>,
    pca9685: Option<RawPca>,
    serial: Option<RawSerial>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawPca {
    i2c_device: Option<String>,
    address: Option<i64>,
    hat: Option<String>,
    pwm_frequency_hz: Option<f64>,
    deadzone: Option<f64>,
    gpio: Option<RawGpio>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawGpio {
    chip: Option<String>,
    in1_line: Option<i64>,
    in2_line: Option<i64>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawSerial {
    device: Option<String>,
    baud: Option<i64>,
    ttl_ms: Option<i64>,
    link_timeout_ms: Option<i64>,
    reconnect_min_ms: Option<i64>,
    reconnect_max_ms: Option<i64>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawGamepad {
    device: Option<String>,
    threshold: Option<f64>,
    reconnect_interval_ms: Option<i64>,
    axes: Option<Vec<RawAxis>>,
    buttons: Option<toml::Table>,
    signal_buttons: Option<Vec<RawSignalButton>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawAxis {
    axis: i64,
    negative: Option<i64>,
    positive: Option<i64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSignalButton {
    button: i64,
    signal: i64,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawCalibration {
    kinematics: Option<String>,
    v_max: Option<f64>,
    omega_max: Option<f64>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawPaths {
    checkpoint_dir: Option<String>,
    log_dir: Option<String>,
    encoder: Option<String>,
    policy: Option<String>,
}

// ---- validation ------------------------------------------------------------

struct V {
    problems: Vec<(String, String)>,
    base: Option<PathBuf>,
}

fn quoted(xs: &[&str]) -> String {
    xs.iter()
        .map(|x| format!("\"{x}\""))
        .collect::<Vec<_>>()
        .join(", ")
}

impl V {
    fn bad(&mut self, key: &str, msg: impl Into<String>) {
        self.problems.push((key.into(), msg.into()));
    }
    fn choice<T: Copy>(
        &mut self,
        key: &str,
        v: Option<&str>,
        default: T,
        allowed: &[(&str, T)],
    ) -> T {
        let Some(v) = v else { return default };
        if let Some((_, t)) = allowed.iter().find(|(n, _)| *n == v) {
            return *t;
        }
        let names: Vec<&str> = allowed.iter().map(|(n, _)| *n).collect();
        self.bad(
            key,
            format!("unknown value \"{v}\"; expected one of {}", quoted(&names)),
        );
        default
    }
    fn int(&mut self, key: &str, v: Option<i64>, default: i64, lo: i64, hi: i64) -> i64 {
        let Some(x) = v else { return default };
        if x < lo || x > hi {
            self.bad(
                key,
                format!("{x} is out of range; expected an integer in {lo}..={hi}"),
            );
            return default;
        }
        x
    }
    fn float(
        &mut self,
        key: &str,
        v: Option<f64>,
        default: f64,
        lo: f64,
        hi: f64,
        what: &str,
    ) -> f64 {
        let Some(x) = v else { return default };
        if !(x.is_finite() && x >= lo && x <= hi) {
            self.bad(
                key,
                format!("{x} is out of range; expected {what} in [{lo}, {hi}]"),
            );
            return default;
        }
        x
    }
    /// A kinematics value given in `robot.toml`, checked against its range
    /// (`dcoach_hw::kinematics::CALIBRATION_RANGES`); the default if refused.
    fn calibration(&mut self, key: &str, field: &str, x: f64) -> f32 {
        let r = CalibrationRange::of(field).expect("a calibration key");
        let y = x as f32;
        if x.is_finite() && r.allows(y) {
            return y;
        }
        let what = if x.is_finite() {
            "outside"
        } else {
            "not a finite number; allowed"
        };
        self.bad(
            key,
            format!(
                "{x:?}: {what} {:?}..={:?} ({}; Duckietown default {:?})",
                r.min, r.max, r.what, r.default
            ),
        );
        r.default
    }
    fn path(&self, p: &str) -> PathBuf {
        let p = PathBuf::from(p);
        match &self.base {
            Some(b) if p.is_relative() => b.join(p),
            _ => p,
        }
    }
    fn device(&mut self, key: &str, v: Option<String>, default: &str) -> String {
        match v {
            Some(s) if s.is_empty() => {
                self.bad(
                    key,
                    "must not be empty; expected a device path such as \"/dev/...\"",
                );
                default.into()
            }
            Some(s) => s,
            None => default.into(),
        }
    }
}

const PRESETS: &[(&str, Preset)] = &[
    ("cartpole", Preset::Cartpole),
    ("car_racing", Preset::CarRacing),
    ("duckie", Preset::Duckie),
];

const BUTTON_EVENTS: &[(&str, ControlEvents)] = &[
    ("start", ControlEvents::START),
    ("emergency_stop", ControlEvents::EMERGENCY_STOP),
    ("toggle_pause", ControlEvents::TOGGLE_PAUSE),
    ("save_checkpoint", ControlEvents::SAVE_CHECKPOINT),
    ("end_episode", ControlEvents::END_EPISODE),
    ("quit", ControlEvents::QUIT),
];

/// Parses and validates `robot.toml` text; relative paths are resolved
/// against `base` (the file's folder) when given.
pub fn parse(text: &str, base: Option<&Path>) -> Result<RobotConfig, ConfigError> {
    let raw: RawFile = toml::from_str(text).map_err(|e| syntax_error(text, &e))?;
    let mut v = V {
        problems: Vec::new(),
        base: base.map(Path::to_path_buf),
    };

    let name = raw.name.unwrap_or_else(|| "duckiebot".into());
    let tick_rate_hz = v.float(
        "tick_rate_hz",
        raw.tick_rate_hz,
        15.0,
        0.1,
        1000.0,
        "a rate in Hz",
    );
    let n_before = v.problems.len();
    let preset = match raw.preset.as_deref() {
        None => {
            v.bad(
                "preset",
                format!(
                    "missing; expected one of {}",
                    quoted(&["cartpole", "car_racing", "duckie"])
                ),
            );
            Preset::Duckie
        }
        p => v.choice("preset", p, Preset::Duckie, PRESETS),
    };
    let preset_ok = v.problems.len() == n_before;

    // [camera]
    let camera = raw.camera.map(|c| camera(&mut v, c));

    // [motors]
    let motors = motors(&mut v, raw.motors.unwrap_or_default());
    // Both sections may be kept in one file; only the chosen driver's is used.

    // [gamepad]
    let gamepad = gamepad(&mut v, raw.gamepad.unwrap_or_default());

    // [calibration]
    let (kinematics, calibration_path) = calibration(&mut v, raw.calibration.unwrap_or_default());

    // [paths]
    let p = raw.paths.unwrap_or_default();
    let paths = Paths {
        checkpoint_dir: v.path(p.checkpoint_dir.as_deref().unwrap_or("checkpoints")),
        log_dir: v.path(p.log_dir.as_deref().unwrap_or("logs")),
        encoder: p.encoder.as_deref().map(|x| v.path(x)),
        policy: p.policy.as_deref().map(|x| v.path(x)),
    };
    if preset_ok && preset == Preset::Duckie {
        match &camera {
            None => v.bad("camera", "the \"duckie\" preset needs a [camera] section"),
            // The agent box-averages the frame to 64x64 (agent::duckie::check_frame).
            Some(c) if c.out_width % 64 != 0 || c.out_height % 64 != 0 => v.bad(
                "camera.out_width",
                format!(
                    "the \"duckie\" preset needs an output frame whose sides are multiples of 64; got {}x{} (use 64x64)",
                    c.out_width, c.out_height
                ),
            ),
            Some(_) => {}
        }
        if paths.encoder.is_none() {
            v.bad(
                "paths.encoder",
                "the \"duckie\" preset needs the frozen image encoder file",
            );
        }
    }

    if !v.problems.is_empty() {
        return Err(ConfigError {
            file: None,
            problems: v.problems,
        });
    }
    Ok(RobotConfig {
        name,
        tick_rate_hz,
        preset,
        camera,
        motors,
        gamepad,
        kinematics,
        calibration_path,
        paths,
    })
}

/// `[camera]`: the V4L2 device, capture size and format, the output frame.
fn camera(v: &mut V, c: RawCamera) -> CameraConfig {
    let d = CameraConfig::default();
    let format = v.choice(
        "camera.format",
        c.format.as_deref(),
        d.format,
        &[
            ("mjpeg", CaptureFormat::Mjpeg),
            ("yuyv", CaptureFormat::Yuyv),
            ("grey", CaptureFormat::Grey),
        ],
    );
    let width = v.int("camera.width", c.width, d.width as i64, 16, 8192) as u32;
    let height = v.int("camera.height", c.height, d.height as i64, 16, 8192) as u32;
    let out_width = v.int("camera.out_width", c.out_width, d.out_width as i64, 1, 4096) as u16;
    let out_height = v.int(
        "camera.out_height",
        c.out_height,
        d.out_height as i64,
        1,
        4096,
    ) as u16;
    if out_width as u32 > width || out_height as u32 > height {
        v.bad("camera.out_width", format!("the output {out_width}x{out_height} must not exceed the capture size {width}x{height}"));
    }
    CameraConfig {
        device: v.device("camera.device", c.device, &d.device),
        width,
        height,
        fps: v.int("camera.fps", c.fps, d.fps as i64, 1, 240) as u32,
        format,
        timeout: Duration::from_millis(
            v.int("camera.timeout_ms", c.timeout_ms, 500, 1, 60_000) as u64
        ),
        buffers: v.int("camera.buffers", c.buffers, d.buffers as i64, 2, 32) as u32,
        out_width,
        out_height,
    }
}

/// `[motors]`: the chosen driver's section (both may be kept in one file).
fn motors(v: &mut V, rm: RawMotors) -> MotorsConfig {
    #[derive(Clone, Copy)]
    enum Drv {
        Pca,
        Ser,
    }
    let drv = match rm.driver.as_deref() {
        None => {
            v.bad(
                "motors.driver",
                "missing; expected one of \"pca9685\", \"serial\"",
            );
            Drv::Pca
        }
        d => v.choice(
            "motors.driver",
            d,
            Drv::Pca,
            &[("pca9685", Drv::Pca), ("serial", Drv::Ser)],
        ),
    };
    match drv {
        Drv::Pca => {
            let p = rm.pca9685.unwrap_or_default();
            let d = Pca9685Config::default();
            let hat = v.choice(
                "motors.pca9685.hat",
                p.hat.as_deref(),
                d.hat,
                &[
                    ("v1", HatVersion::V1),
                    ("v2", HatVersion::V2),
                    ("v3", HatVersion::V3),
                ],
            );
            let g = p.gpio.unwrap_or_default();
            let gd = GpioDirection::default();
            MotorsConfig::Pca9685(Pca9685Config {
                i2c_device: v.device("motors.pca9685.i2c_device", p.i2c_device, &d.i2c_device),
                address: v.int(
                    "motors.pca9685.address",
                    p.address,
                    d.address as i64,
                    0x03,
                    0x77,
                ) as u8,
                hat,
                pwm_frequency_hz: v.float(
                    "motors.pca9685.pwm_frequency_hz",
                    p.pwm_frequency_hz,
                    1600.0,
                    24.0,
                    1600.0,
                    "a frequency in Hz",
                ) as f32,
                deadzone: v.float(
                    "motors.pca9685.deadzone",
                    p.deadzone,
                    d.deadzone as f64,
                    0.0,
                    1.0,
                    "a wheel-command fraction",
                ) as f32,
                gpio: GpioDirection {
                    chip: v.device("motors.pca9685.gpio.chip", g.chip, &gd.chip),
                    in1_line: v.int(
                        "motors.pca9685.gpio.in1_line",
                        g.in1_line,
                        gd.in1_line as i64,
                        0,
                        1023,
                    ) as u32,
                    in2_line: v.int(
                        "motors.pca9685.gpio.in2_line",
                        g.in2_line,
                        gd.in2_line as i64,
                        0,
                        1023,
                    ) as u32,
                },
            })
        }
        Drv::Ser => {
            let s = rm.serial.unwrap_or_default();
            let d = SerialMotorConfig::default();
            let ms = |x: Duration| x.as_millis() as i64;
            let min = v.int(
                "motors.serial.reconnect_min_ms",
                s.reconnect_min_ms,
                ms(d.reconnect_min),
                1,
                60_000,
            );
            let max = v.int(
                "motors.serial.reconnect_max_ms",
                s.reconnect_max_ms,
                ms(d.reconnect_max),
                1,
                600_000,
            );
            if max < min {
                v.bad(
                    "motors.serial.reconnect_max_ms",
                    format!("{max} is below motors.serial.reconnect_min_ms ({min})"),
                );
            }
            MotorsConfig::Serial(SerialMotorConfig {
                device: v.device("motors.serial.device", s.device, &d.device),
                baud: v.int("motors.serial.baud", s.baud, d.baud as i64, 300, 4_000_000) as u32,
                ttl_ms: v.int("motors.serial.ttl_ms", s.ttl_ms, d.ttl_ms as i64, 1, 5_000) as u16,
                link_timeout: Duration::from_millis(v.int(
                    "motors.serial.link_timeout_ms",
                    s.link_timeout_ms,
                    ms(d.link_timeout),
                    1,
                    60_000,
                ) as u64),
                reconnect_min: Duration::from_millis(min as u64),
                reconnect_max: Duration::from_millis(max.max(min) as u64),
            })
        }
    }
}

/// `[gamepad]`: the device, the axis and button mapping.
fn gamepad(v: &mut V, g: RawGamepad) -> GamepadConfig {
    let gd = GamepadConfig::default();
    let mut mapping = GamepadMapping {
        threshold: v.float(
            "gamepad.threshold",
            g.threshold,
            gd.mapping.threshold as f64,
            0.01,
            0.99,
            "a fraction of full deflection",
        ) as f32,
        ..GamepadMapping::default()
    };
    if let Some(axes) = g.axes {
        mapping.axes.clear();
        for (i, a) in axes.iter().enumerate() {
            let k = format!("gamepad.axes[{i}]");
            let axis = v.int(&format!("{k}.axis"), Some(a.axis), 0, 0, 31) as u8;
            let neg = a
                .negative
                .map(|s| v.int(&format!("{k}.negative"), Some(s), 0, 0, 31) as u8);
            let pos = a
                .positive
                .map(|s| v.int(&format!("{k}.positive"), Some(s), 0, 0, 31) as u8);
            if mapping
                .axes
                .push(AxisMap {
                    axis,
                    negative: neg,
                    positive: pos,
                })
                .is_err()
            {
                v.bad(
                    "gamepad.axes",
                    format!(
                        "at most {} axis mappings",
                        dcoach_hw::joystick::MAX_AXIS_MAPS
                    ),
                );
                break;
            }
        }
    }
    if let Some(buttons) = g.buttons {
        mapping.buttons.clear();
        for (name, val) in buttons.iter() {
            let key = format!("gamepad.buttons.{name}");
            let Some((_, ev)) = BUTTON_EVENTS.iter().find(|(n, _)| n == name) else {
                let names: Vec<&str> = BUTTON_EVENTS.iter().map(|(n, _)| *n).collect();
                v.bad(
                    &key,
                    format!("unknown action; expected one of {}", quoted(&names)),
                );
                continue;
            };
            let Some(b) = val.as_integer() else {
                v.bad(&key, "expected a button number (integer 0..=63)");
                continue;
            };
            let b = v.int(&key, Some(b), 0, 0, 63) as u8;
            if mapping
                .buttons
                .push(ButtonMap {
                    button: b,
                    action: ButtonAction::Events(*ev),
                })
                .is_err()
            {
                v.bad("gamepad.buttons", "too many button mappings");
            }
        }
    }
    for (i, sb) in g.signal_buttons.unwrap_or_default().iter().enumerate() {
        let k = format!("gamepad.signal_buttons[{i}]");
        let button = v.int(&format!("{k}.button"), Some(sb.button), 0, 0, 63) as u8;
        let signal = v.int(&format!("{k}.signal"), Some(sb.signal), 0, 0, 31) as u8;
        if mapping
            .buttons
            .push(ButtonMap {
                button,
                action: ButtonAction::Signal(signal),
            })
            .is_err()
        {
            v.bad("gamepad.signal_buttons", "too many button mappings");
        }
    }
    GamepadConfig {
        device: v.device("gamepad.device", g.device, &gd.device),
        mapping,
        reconnect_interval: Duration::from_millis(v.int(
            "gamepad.reconnect_interval_ms",
            g.reconnect_interval_ms,
            500,
            10,
            60_000,
        ) as u64),
    }
}

/// `[calibration]`: the kinematics file and its overrides (the Duckietown
/// defaults without one).
fn calibration(v: &mut V, c: RawCalibration) -> (Kinematics, Option<PathBuf>) {
    let mut kinematics = Kinematics::DUCKIETOWN_DEFAULT;
    let calibration_path = c.kinematics.as_deref().map(|p| v.path(p));
    if let Some(p) = &calibration_path {
        match dcoach_agent::files::read_text_bounded(p, dcoach_agent::files::MAX_TEXT_BYTES) {
            Ok(text) => match parse_kinematics_yaml(&text) {
                Ok(k) => kinematics = k,
                Err(e) => v.bad("calibration.kinematics", format!("{}: {e}", p.display())),
            },
            Err(e) => v.bad(
                "calibration.kinematics",
                format!("cannot read {}: {e}; point it at the robot's kinematics YAML (Duckietown: /data/config/calibrations/kinematics/<robot>.yaml) or remove the key to use the defaults", p.display()),
            ),
        }
    }
    if let Some(x) = c.v_max {
        kinematics.v_max = v.calibration("calibration.v_max", "v_max", x);
    }
    if let Some(x) = c.omega_max {
        kinematics.omega_max = v.calibration("calibration.omega_max", "omega_max", x);
    }
    (kinematics, calibration_path)
}

/// The sections `robot.toml` knows at the top level, as `RawFile` has
/// them (the other top-level keys are plain values: `name`, `tick_rate_hz`,
/// `preset`).
pub const SECTIONS: &[&str] = &["camera", "motors", "gamepad", "calibration", "paths"];

/// The dotted name of a table header line (`[motors.serial]`,
/// `[[gamepad.axes]]`, with spaces, quotes or a comment after it), or
/// `None` if the line is not a header (e.g. a line of an array value).
fn header_name(line: &str) -> Option<String> {
    let l = line.trim_start();
    let inner = l.strip_prefix("[[").or_else(|| l.strip_prefix('['))?;
    let (inner, _) = inner.split_once(']')?;
    let mut parts = Vec::new();
    for part in inner.split('.') {
        let p = part.trim();
        let bare = p.trim_matches(|c| c == '"' || c == '\'');
        let ok = !bare.is_empty()
            && (bare.len() + 2 == p.len()
                || bare
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-'));
        if !ok {
            return None;
        }
        parts.push(bare);
    }
    Some(parts.join("."))
}

/// Turns a TOML/serde error into a problem naming the dotted key (found
/// from the error's position: the nearest `[table]` above plus the key on
/// that line) and the line number. An error on a header line is the
/// header's own: an unknown top-level section is named as such, with the
/// known ones (`unknown section [lidar]; known sections: [camera], ...`),
/// an unknown sub-section under its parent.
fn syntax_error(text: &str, e: &toml::de::Error) -> ConfigError {
    let msg = e
        .message()
        .replace("expected i64", "expected an integer")
        .replace("expected f64", "expected a number");
    let Some(span) = e.span() else {
        return ConfigError {
            file: None,
            problems: vec![(String::new(), msg)],
        };
    };
    let start = span.start.min(text.len());
    let line_no = text[..start].matches('\n').count() + 1;
    let line_start = text[..start].rfind('\n').map(|i| i + 1).unwrap_or(0);
    let line = text[line_start..].lines().next().unwrap_or("");
    if let Some(header) = header_name(line) {
        return ConfigError {
            file: None,
            problems: vec![header_error(&header, msg, line_no)],
        };
    }
    let table = text[..line_start].lines().rev().find_map(header_name);
    let key = line
        .split_once('=')
        .map(|(k, _)| k.trim().to_string())
        .filter(|k| !k.is_empty() && !k.starts_with('['));
    let path = match (table, key) {
        (Some(t), Some(k)) => format!("{t}.{k}"),
        (None, Some(k)) => k,
        (Some(t), None) => t,
        (None, None) => String::new(),
    };
    ConfigError {
        file: None,
        problems: vec![(path, format!("{msg} (line {line_no})"))],
    }
}

/// The problem for an error on the header line of `[header]`.
fn header_error(header: &str, msg: String, line_no: usize) -> (String, String) {
    let unknown = msg
        .strip_prefix("unknown field `")
        .and_then(|m| m.split_once('`'))
        .map(|(field, rest)| (field.to_string(), rest.to_string()));
    let segments: Vec<&str> = header.split('.').collect();
    let Some((field, rest)) = unknown else {
        return (header.to_string(), format!("{msg} (line {line_no})"));
    };
    let Some(i) = segments.iter().position(|s| *s == field) else {
        return (header.to_string(), format!("{msg} (line {line_no})"));
    };
    let section = segments[..=i].join(".");
    if i == 0 {
        let known: Vec<String> = SECTIONS.iter().map(|s| format!("[{s}]")).collect();
        return (
            String::new(),
            format!(
                "unknown section [{section}]; known sections: {} (line {line_no})",
                known.join(", ")
            ),
        );
    }
    let parent = segments[..i].join(".");
    let expected = rest.trim_start_matches(',').trim();
    let expected = if expected.is_empty() {
        String::new()
    } else {
        format!("; {expected} in [{parent}]")
    };
    (
        parent,
        format!("unknown section [{section}]{expected} (line {line_no})"),
    )
}

/// Reads and validates a `robot.toml` file.
pub fn load(path: impl AsRef<Path>) -> Result<RobotConfig, ConfigError> {
    let path = path.as_ref();
    let text = dcoach_agent::files::read_text_bounded(path, dcoach_agent::files::MAX_TEXT_BYTES)
        .map_err(|e| ConfigError {
            file: Some(path.to_path_buf()),
            problems: vec![(String::new(), format!("cannot read the file: {e}"))],
        })?;
    parse(&text, path.parent()).map_err(|mut e| {
        e.file = Some(path.to_path_buf());
        e
    })
}

/// Parses Duckietown's kinematics calibration YAML as it is written
/// (`/data/config/calibrations/kinematics/<robot>.yaml`): a flat mapping with
/// `gain`, `trim`, `baseline`, `radius`, `k`, `limit` (and optionally
/// `v_max`, `omega_max`). Missing keys keep Duckietown's defaults; other keys
/// (`calibration_time`, …) are ignored. Nested mappings and lists are not
/// part of this file and are rejected when they sit under a known key.
///
/// Every value must be within its range (`Kinematics::check`; the table is
/// in `dcoach_hw::kinematics`' docs and in docs/robot-hardware.md): the
/// error names each bad key with its line, value and allowed range, e.g.
/// `line 3: gain = -1.0: outside 0.05..=3.0 (the wheels' speed factor,
/// dimensionless; Duckietown default 1.0)`.
pub fn parse_kinematics_yaml(text: &str) -> Result<Kinematics, String> {
    let mut k = Kinematics::DUCKIETOWN_DEFAULT;
    let mut under_known = false;
    // The line each key was read from (0: not in the file), in field order.
    let mut lines = [0usize; CALIBRATION_RANGES.len()];
    for (n, line) in text.lines().enumerate() {
        let n = n + 1;
        let body = strip_comment(line);
        if body.trim().is_empty() || body.trim() == "---" || body.trim() == "..." {
            continue;
        }
        if body.starts_with(' ') || body.starts_with('\t') || body.trim_start().starts_with("- ") {
            if under_known {
                return Err(format!(
                    "line {n}: a nested value under a kinematics key; expected `key: number`"
                ));
            }
            continue;
        }
        let Some((key, value)) = body.split_once(':') else {
            return Err(format!("line {n}: expected `key: value`"));
        };
        let key = key.trim().trim_matches(|c| c == '"' || c == '\'');
        let value = value.trim().trim_matches(|c| c == '"' || c == '\'');
        let slot = match key {
            "gain" => &mut k.gain,
            "trim" => &mut k.trim,
            "baseline" => &mut k.baseline,
            "radius" => &mut k.radius,
            "k" => &mut k.k,
            "limit" => &mut k.limit,
            "v_max" => &mut k.v_max,
            "omega_max" => &mut k.omega_max,
            _ => {
                under_known = false;
                continue;
            }
        };
        under_known = true;
        if let Some(i) = CALIBRATION_RANGES.iter().position(|r| r.key == key) {
            lines[i] = n;
        }
        if value.is_empty() {
            return Err(format!("line {n}: `{key}` has no value; expected a number"));
        }
        *slot = value
            .parse::<f32>()
            .map_err(|_| format!("line {n}: `{key}: {value}` is not a number"))?;
    }
    let at = |line: usize, e: &dyn fmt::Display| match line {
        0 => e.to_string(),
        n => format!("line {n}: {e}"),
    };
    let mut problems: Vec<String> = CALIBRATION_RANGES
        .iter()
        .zip(k.values())
        .zip(lines)
        .filter_map(|((r, x), line)| r.check(x).err().map(|e| at(line, &e)))
        .collect();
    if problems.is_empty() {
        if let Err(e) = k.check() {
            // Only |trim| < gain is left to fail: name the trim's line.
            let line = if lines[1] > 0 { lines[1] } else { lines[0] };
            problems.push(at(line, &e));
        }
    }
    if problems.is_empty() {
        Ok(k)
    } else {
        Err(problems.join("; "))
    }
}

fn strip_comment(line: &str) -> &str {
    let mut quote = None;
    let b = line.as_bytes();
    for (i, &c) in b.iter().enumerate() {
        match (quote, c) {
            (None, b'"' | b'\'') => quote = Some(c),
            (Some(q), _) if c == q => quote = None,
            (None, b'#') if i == 0 || b[i - 1] == b' ' || b[i - 1] == b'\t' => return &line[..i],
            _ => {}
        }
    }
    line
}

#[cfg(test)]
mod tests {
    use super::*;

    const MIN: &str = r#"
preset = "cartpole"
[motors]
driver = "serial"
"#;

    #[test]
    fn minimal_file_gets_defaults() {
        let c = parse(MIN, None).unwrap();
        assert_eq!(c.preset, Preset::Cartpole);
        assert_eq!(c.tick_rate_hz, 15.0);
        assert!(
            matches!(c.motors, MotorsConfig::Serial(ref s) if s.device == "/dev/ttyACM0" && s.ttl_ms == 250)
        );
        assert_eq!(c.gamepad, GamepadConfig::default());
        assert_eq!(c.kinematics, Kinematics::DUCKIETOWN_DEFAULT);
        assert!(c.camera.is_none());
    }

    #[test]
    fn errors_name_key_and_allowed_values() {
        let text = r#"
preset = "duckie_town"
tick_rate_hz = 0
[camera]
format = "h264"
width = 64
height = 48
out_width = 128
[motors]
driver = "i2c"
[gamepad.buttons]
start = 0
launch = 3
"#;
        let e = parse(text, None).unwrap_err();
        let s = e.to_string();
        for want in [
            r#"robot.toml: preset: unknown value "duckie_town"; expected one of "cartpole", "car_racing", "duckie""#,
            "tick_rate_hz: 0 is out of range",
            r#"camera.format: unknown value "h264"; expected one of "mjpeg", "yuyv", "grey""#,
            "camera.out_width: the output 128x64 must not exceed the capture size 64x48",
            r#"motors.driver: unknown value "i2c"; expected one of "pca9685", "serial""#,
            r#"gamepad.buttons.launch: unknown action; expected one of "start", "emergency_stop""#,
        ] {
            assert!(s.contains(want), "missing {want:?} in\n{s}");
        }
        assert_eq!(e.problems.len(), 6, "{s}");
        let text = "preset = \"duckie\"\n[camera]\nout_width = 32\n[motors]\ndriver = \"serial\"\n[paths]\nencoder = \"e\"\n";
        let e = parse(text, None).unwrap_err();
        assert!(e.to_string().contains("multiples of 64; got 32x64"), "{e}");
    }

    #[test]
    fn unknown_keys_and_bad_types_are_rejected() {
        let e = parse(
            "preset = \"cartpole\"\n[motors]\ndriver = \"serial\"\nspeed = 3\n",
            None,
        )
        .unwrap_err();
        assert!(
            e.to_string()
                .starts_with("robot.toml: motors.speed: unknown field `speed`, expected one of"),
            "{e}"
        );
        assert!(e.to_string().contains("(line 4)"), "{e}");
        let e = parse("preset = \"cartpole\"\n[motors]\ndriver = 3\n", None).unwrap_err();
        assert!(
            e.to_string()
                .contains("motors.driver: invalid type: integer `3`, expected a string"),
            "{e}"
        );
        let e = parse("preset = \"cartpole\"\n[motors]\ndriver = \"serial\"\n[motors.serial]\nbaud = \"fast\"\n", None).unwrap_err();
        assert!(
            e.to_string().contains(
                "motors.serial.baud: invalid type: string \"fast\", expected an integer (line 5)"
            ),
            "{e}"
        );
        let e = parse("[motors]\ndriver = \"serial\"\n", None).unwrap_err();
        assert!(e.to_string().contains("preset: missing"), "{e}");
    }

    #[test]
    fn duckietown_kinematics_yaml_as_written() {
        // The shape Duckietown's calibration writes.
        let y = "baseline: 0.1\ncalibration_time: 2018-09-21-17:39:43\ngain: 0.85 # tuned\nk: 27.0\nlimit: 1.0\nradius: 0.0318\ntrim: -0.02\n";
        let k = parse_kinematics_yaml(y).unwrap();
        assert_eq!(
            (k.gain, k.trim, k.baseline, k.radius, k.k, k.limit),
            (0.85, -0.02, 0.1, 0.0318, 27.0, 1.0)
        );
        assert_eq!((k.v_max, k.omega_max), (1.0, 8.0));
        assert!(parse_kinematics_yaml("gain: fast\n")
            .unwrap_err()
            .contains("line 1"));
        assert!(parse_kinematics_yaml("radius: 0\n")
            .unwrap_err()
            .contains("radius"));
        assert!(parse_kinematics_yaml("gain:\n  - 1\n").is_err());
        // Unknown nested sections are skipped.
        let k = parse_kinematics_yaml("meta:\n  by: me\ngain: 1.1\n").unwrap();
        assert_eq!(k.gain, 1.1);
    }

    #[test]
    fn calibration_file_is_read_relative_to_the_config() {
        let dir = std::env::temp_dir().join(format!("dcoach-cfg-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("cal")).unwrap();
        std::fs::write(dir.join("cal/bot.yaml"), "gain: 0.9\ntrim: 0.05\n").unwrap();
        let text = format!("{MIN}[calibration]\nkinematics = \"cal/bot.yaml\"\nomega_max = 6.0\n");
        std::fs::write(dir.join("robot.toml"), &text).unwrap();
        let c = load(dir.join("robot.toml")).unwrap();
        assert_eq!(
            (c.kinematics.gain, c.kinematics.trim, c.kinematics.omega_max),
            (0.9, 0.05, 6.0)
        );
        std::fs::remove_file(dir.join("cal/bot.yaml")).unwrap();
        let e = load(dir.join("robot.toml")).unwrap_err();
        assert!(
            e.to_string()
                .contains("calibration.kinematics: cannot read"),
            "{e}"
        );
        let _ = std::fs::remove_dir_all(dir);
    }

    #[test]
    fn unknown_section_is_named_not_blamed_on_the_previous_one() {
        // Issue 32: this said "paths: unknown field `lidar`".
        let text =
            format!("{MIN}[paths]\nlog_dir = \"logs\"\n[lidar]\ndevice = \"/dev/ttyUSB0\"\n");
        let e = parse(&text, None).unwrap_err();
        assert_eq!(
            e.to_string(),
            "robot.toml: unknown section [lidar]; known sections: [camera], [motors], [gamepad], [calibration], [paths] (line 7)"
        );
        assert_eq!(e.problems[0].0, "");
        // First table in the file, with a comment; an array of tables.
        for (t, line) in [
            ("[lidar] # the scanner\nrange = 3\n", 1),
            ("[[lidar]]\nrange = 3\n", 1),
        ] {
            let e = parse(&format!("{t}{MIN}"), None).unwrap_err();
            let s = e.to_string();
            assert!(
                s.starts_with("robot.toml: unknown section [lidar]; known sections: [camera]"),
                "{s}"
            );
            assert!(s.ends_with(&format!("(line {line})")), "{s}");
        }
        // An unknown sub-section is named under its parent, whatever came before.
        let e = parse(&format!("{MIN}[paths]\n[motors.lidar]\nx = 1\n"), None).unwrap_err();
        assert_eq!(
            e.to_string(),
            "robot.toml: motors: unknown section [motors.lidar]; expected one of `driver`, `pca9685`, `serial` in [motors] (line 6)"
        );
        // A key in a header with a comment after it gets the header's name.
        let e = parse(
            &format!("{MIN}[motors.pca9685.gpio]   # HAT v3 only\nchip = 3\n"),
            None,
        )
        .unwrap_err();
        assert!(
            e.to_string()
                .starts_with("robot.toml: motors.pca9685.gpio.chip: invalid type: integer `3`"),
            "{e}"
        );
        // Unknown keys inside a known section keep their dotted name.
        let e = parse(&format!("{MIN}[paths]\nlidar = 1\n"), None).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("robot.toml: paths.lidar: unknown field `lidar`"),
            "{e}"
        );
    }

    #[test]
    fn known_sections_are_the_files_sections() {
        for s in SECTIONS {
            let text = format!("preset = \"cartpole\"\n[{s}]\n");
            if let Err(e) = parse(&text, None) {
                assert!(!e.to_string().contains("unknown"), "[{s}]: {e}");
            }
        }
        // The list matches what the parser expects at the top level.
        let e = parse("x = 1\n", None).unwrap_err().to_string();
        for s in SECTIONS {
            assert!(e.contains(&format!("`{s}`")), "{s} in {e}");
        }
        assert_eq!(header_name("  [1, 2],"), None);
        assert_eq!(header_name("[ a . \"b\" ] # c").as_deref(), Some("a.b"));
    }

    #[test]
    fn a_calibration_path_to_a_device_is_refused_not_read_to_the_end() {
        // Issue 32: /dev/zero was read into memory without limit.
        let text = "preset = \"cartpole\"\n[calibration]\nkinematics = \"/dev/zero\"\n";
        let t0 = std::time::Instant::now();
        let e = parse(text, None).unwrap_err().to_string();
        assert!(
            e.contains("calibration.kinematics") && e.contains("more than 16 MiB"),
            "{e}"
        );
        assert!(t0.elapsed().as_secs() < 20);
    }

    #[test]
    fn kinematics_yaml_values_outside_their_range_are_refused() {
        // Issue 32: all of these were accepted (only finiteness was checked).
        let e = parse_kinematics_yaml("gain: -1\n").unwrap_err();
        assert_eq!(
            e,
            "line 1: gain = -1.0: outside 0.05..=3.0 (the wheels' speed factor, dimensionless; Duckietown default 1.0)"
        );
        let e = parse_kinematics_yaml("baseline: 0.1\ngain: 1e30\n").unwrap_err();
        assert!(
            e.starts_with("line 2: gain = 1e30: outside 0.05..=3.0"),
            "{e}"
        );
        let e = parse_kinematics_yaml("trim: 5\n").unwrap_err();
        assert!(
            e.starts_with("line 1: trim = 5.0: outside -0.5..=0.5"),
            "{e}"
        );
        let e = parse_kinematics_yaml("v_max: 50\nomega_max: 300\nk: 0.5\n").unwrap_err();
        for want in [
            "line 1: v_max = 50.0: outside 0.05..=2.0",
            "line 2: omega_max = 300.0: outside 0.1..=20.0",
            "line 3: k = 0.5: outside 10.0..=60.0",
        ] {
            assert!(e.contains(want), "{want} in {e}");
        }
        let e = parse_kinematics_yaml("gain: 0.3\ntrim: 0.3\n").unwrap_err();
        assert!(
            e.starts_with("line 2: trim = 0.3 with gain = 0.3: |trim| must be less than gain"),
            "{e}"
        );
        let e = parse_kinematics_yaml("limit: nan\n").unwrap_err();
        assert!(e.contains("limit = NaN: not a finite number"), "{e}");
        // The shipped file and the edges of the ranges are accepted.
        let shipped = include_str!("../../config/calibrations/kinematics/default.yaml");
        assert_eq!(
            parse_kinematics_yaml(shipped),
            Ok(Kinematics::DUCKIETOWN_DEFAULT)
        );
        let k = parse_kinematics_yaml("gain: 3\ntrim: -0.5\nradius: 0.01\n").unwrap();
        assert_eq!((k.gain, k.trim, k.radius), (3.0, -0.5, 0.01));
        assert_eq!(k.warnings().count(), 3);
    }

    #[test]
    fn calibration_values_in_robot_toml_are_range_checked() {
        let e = parse(
            &format!("{MIN}[calibration]\nv_max = 9.0\nomega_max = 90.0\n"),
            None,
        )
        .unwrap_err();
        assert_eq!(
            e.to_string(),
            "robot.toml: calibration.v_max: 9.0: outside 0.05..=2.0 (the forward speed for a velocity action of 1.0, in m/s; Duckietown default 1.0)\n\
             robot.toml: calibration.omega_max: 90.0: outside 0.1..=20.0 (the turn rate for a steering action of 1.0, in rad/s; Duckietown default 8.0)"
        );
        for bad in ["0.0", "-1.0", "1e300", "nan", "inf"] {
            let e = parse(&format!("{MIN}[calibration]\nv_max = {bad}\n"), None).unwrap_err();
            assert!(
                e.to_string().starts_with("robot.toml: calibration.v_max: "),
                "{bad}: {e}"
            );
        }
        let c = parse(
            &format!("{MIN}[calibration]\nv_max = 0.05\nomega_max = 20.0\n"),
            None,
        )
        .unwrap();
        assert_eq!((c.kinematics.v_max, c.kinematics.omega_max), (0.05, 20.0));
        // A bad calibration file is named with the key, line, value and range.
        let dir = std::env::temp_dir().join(format!("dcoach-cfg-range-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("bot.yaml"), "baseline: 0.1\ngain: -1\n").unwrap();
        std::fs::write(
            dir.join("robot.toml"),
            format!("{MIN}[calibration]\nkinematics = \"bot.yaml\"\n"),
        )
        .unwrap();
        let e = load(dir.join("robot.toml")).unwrap_err().to_string();
        assert!(
            e.contains(&format!(
                "robot.toml: calibration.kinematics: {}: line 2: gain = -1.0: outside 0.05..=3.0",
                dir.join("bot.yaml").display()
            )),
            "{e}"
        );
        let _ = std::fs::remove_dir_all(dir);
    }
}
