//! Duckietown differential-drive kinematics and the Duckie actuator (`no_std`,
//! pure: the Duckie simulator uses the same code).
//!
//! Sign convention (as in ROS): forward velocity `v > 0` drives forward;
//! angular rate `omega > 0` turns **left** (counter-clockwise seen from
//! above). The Duckie policy's steering action follows it: steering `+1` =
//! full left turn.
//!
//! # Calibration ranges
//!
//! [`Kinematics::check`] refuses a calibration with a value outside its
//! allowed range (or not finite), naming the key, the value and the range:
//! a negative `gain` reverses both wheels, a huge one turns a 5 % throttle
//! into full speed, a `trim` past the gain reverses one wheel. The ranges are
//! wide enough for any Duckiebot (DB17–DB21) and a robot with other wheels or
//! motors; [`Kinematics::warnings`] (printed by `hw-check`) flags a value
//! that is allowed but outside its *typical* range, the band a calibrated
//! Duckiebot falls in, as probably a typo or a bad calibration run.
//!
//! | key | unit | allowed | typical (no warning) | Duckietown default |
//! |---|---|---|---|---|
//! | `gain` | — (wheel speed factor) | 0.05 ..= 3.0 | 0.5 ..= 1.5 | 1.0 |
//! | `trim` | — (left/right balance) | -0.5 ..= 0.5, and \|trim\| < gain | -0.1 ..= 0.1 | 0.0 |
//! | `baseline` | m (wheel to wheel) | 0.05 ..= 0.3 | 0.08 ..= 0.15 | 0.1 |
//! | `radius` | m (wheel radius) | 0.01 ..= 0.1 | 0.025 ..= 0.04 | 0.0318 |
//! | `k` | — (motor constant) | 10 ..= 60 | 20 ..= 35 | 27 |
//! | `limit` | — (wheel command limit) | 0.05 ..= 1.0 | 0.3 ..= 1.0 | 1.0 |
//! | `v_max` | m/s (velocity action 1.0) | 0.05 ..= 2.0 | 0.1 ..= 1.2 | 1.0 |
//! | `omega_max` | rad/s (steering action 1.0) | 0.1 ..= 20 | 1 ..= 12 | 8.0 |
//!
//! The bounds are inclusive. The warning rule: a value warns when it lies
//! outside its typical band. The typical bands contain the defaults and sit
//! well inside the allowed ranges, so a value at or near an edge of its
//! range warns, except `limit = 1.0` (full power, the default).
//! [`CALIBRATION_RANGES`] holds the table.

use crate::{Actuator, ErrorType, WheelMotors};
use core::fmt;

/// The allowed and typical values of one calibration key (see the
/// [module docs](self)).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalibrationRange {
    /// The key, as in Duckietown's YAML and [`Kinematics`]'s field.
    pub key: &'static str,
    /// What it is, with its unit.
    pub what: &'static str,
    /// Smallest allowed value (inclusive).
    pub min: f32,
    /// Largest allowed value (inclusive).
    pub max: f32,
    /// Typical band: an allowed value outside it is warned about.
    pub typical: (f32, f32),
    /// Duckietown's default.
    pub default: f32,
}

/// The ranges of every [`Kinematics`] field, in field order (the table in
/// the [module docs](self)).
pub static CALIBRATION_RANGES: [CalibrationRange; 8] = [
    CalibrationRange {
        key: "gain",
        what: "the wheels' speed factor, dimensionless",
        min: 0.05,
        max: 3.0,
        typical: (0.5, 1.5),
        default: 1.0,
    },
    CalibrationRange {
        key: "trim",
        what: "the left/right balance, dimensionless; > 0 speeds up the right wheel",
        min: -0.5,
        max: 0.5,
        typical: (-0.1, 0.1),
        default: 0.0,
    },
    CalibrationRange {
        key: "baseline",
        what: "the distance between the wheels, in m",
        min: 0.05,
        max: 0.3,
        typical: (0.08, 0.15),
        default: 0.1,
    },
    CalibrationRange {
        key: "radius",
        what: "the wheel radius, in m",
        min: 0.01,
        max: 0.1,
        typical: (0.025, 0.04),
        default: 0.0318,
    },
    CalibrationRange {
        key: "k",
        what: "the motor constant, dimensionless",
        min: 10.0,
        max: 60.0,
        typical: (20.0, 35.0),
        default: 27.0,
    },
    CalibrationRange {
        key: "limit",
        what: "the wheel command limit, a fraction of full power",
        min: 0.05,
        max: 1.0,
        typical: (0.3, 1.0),
        default: 1.0,
    },
    CalibrationRange {
        key: "v_max",
        what: "the forward speed for a velocity action of 1.0, in m/s",
        min: 0.05,
        max: 2.0,
        typical: (0.1, 1.2),
        default: 1.0,
    },
    CalibrationRange {
        key: "omega_max",
        what: "the turn rate for a steering action of 1.0, in rad/s",
        min: 0.1,
        max: 20.0,
        typical: (1.0, 12.0),
        default: 8.0,
    },
];

impl CalibrationRange {
    /// The range of `key`, if it is a calibration key.
    pub fn of(key: &str) -> Option<&'static CalibrationRange> {
        CALIBRATION_RANGES.iter().find(|r| r.key == key)
    }
    /// True if `x` is allowed (finite and within `min..=max`).
    pub fn allows(&self, x: f32) -> bool {
        x.is_finite() && x >= self.min && x <= self.max
    }
    /// True if `x` is within the typical band.
    pub fn is_typical(&self, x: f32) -> bool {
        x >= self.typical.0 && x <= self.typical.1
    }
    /// `Err` naming the key, the value and the range if `x` is not allowed.
    pub fn check(&'static self, x: f32) -> Result<(), CalibrationError> {
        if self.allows(x) {
            Ok(())
        } else {
            Err(CalibrationError::OutOfRange {
                range: self,
                value: x,
            })
        }
    }
}

/// A calibration value [`Kinematics::check`] refuses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CalibrationError {
    /// A value not finite or outside its allowed range.
    OutOfRange {
        /// The key's range.
        range: &'static CalibrationRange,
        /// The value given.
        value: f32,
    },
    /// `|trim| >= gain`: one wheel would stand still or run backwards.
    TrimExceedsGain {
        /// The trim given.
        trim: f32,
        /// The gain given.
        gain: f32,
    },
}

impl CalibrationError {
    /// The key at fault (`"trim"` for [`TrimExceedsGain`](Self::TrimExceedsGain)).
    pub fn key(&self) -> &'static str {
        match self {
            CalibrationError::OutOfRange { range, .. } => range.key,
            CalibrationError::TrimExceedsGain { .. } => "trim",
        }
    }
}

impl fmt::Display for CalibrationError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CalibrationError::OutOfRange { range: r, value } => {
                let (key, lo, hi, what, def) = (r.key, r.min, r.max, r.what, r.default);
                if value.is_finite() {
                    write!(f, "{key} = {value:?}: outside {lo:?}..={hi:?}")?;
                } else {
                    write!(f, "{key} = {value:?}: not a finite number; allowed {lo:?}..={hi:?}")?;
                }
                write!(f, " ({what}; Duckietown default {def:?})")
            }
            CalibrationError::TrimExceedsGain { trim, gain } => write!(
                f,
                "trim = {trim:?} with gain = {gain:?}: |trim| must be less than gain, else the {} wheel stands still or runs backwards (a calibrated Duckiebot has |trim| below 0.1)",
                if *trim > 0.0 { "left" } else { "right" }
            ),
        }
    }
}

/// A calibration value that is allowed but unusual (outside its typical
/// band); see [`Kinematics::warnings`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalibrationWarning {
    /// The key's range.
    pub range: &'static CalibrationRange,
    /// The value given.
    pub value: f32,
}

impl fmt::Display for CalibrationWarning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let r = self.range;
        write!(
            f,
            "{} = {:?} is unusual: a calibrated Duckiebot has {:?}..={:?} (allowed {:?}..={:?}; {}; Duckietown default {:?})",
            r.key, self.value, r.typical.0, r.typical.1, r.min, r.max, r.what, r.default
        )
    }
}

/// Per-robot kinematics calibration (Duckietown's `kinematics` file).
///
/// Any values can be built; [`check`](Self::check) tells whether they are
/// within the documented ranges (see the [module docs](self)).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kinematics {
    /// Overall gain (dimensionless).
    pub gain: f32,
    /// Left/right balance (dimensionless; > 0 makes the right wheel faster).
    pub trim: f32,
    /// Distance between the wheels in metres.
    pub baseline: f32,
    /// Wheel radius in metres.
    pub radius: f32,
    /// Motor constant (dimensionless; wheel angular rate per unit command).
    pub k: f32,
    /// Wheel command limit in (0, 1] (commands are clipped to ±limit).
    pub limit: f32,
    /// Forward speed for a velocity action of 1.0, in m/s.
    pub v_max: f32,
    /// Angular rate for a steering action of 1.0, in rad/s.
    pub omega_max: f32,
}

impl Default for Kinematics {
    fn default() -> Self {
        Kinematics::DUCKIETOWN_DEFAULT
    }
}

impl Kinematics {
    /// Duckietown's defaults (gain 1, trim 0, b 0.1 m, r 0.0318 m, k 27,
    /// limit 1, v_max 1 m/s, omega_max 8 rad/s).
    pub const DUCKIETOWN_DEFAULT: Kinematics = Kinematics {
        gain: 1.0,
        trim: 0.0,
        baseline: 0.1,
        radius: 0.0318,
        k: 27.0,
        limit: 1.0,
        v_max: 1.0,
        omega_max: 8.0,
    };

    /// Inverse kinematics: forward speed `v` (m/s) and angular rate `omega`
    /// (rad/s, + = left) → wheel commands `(u_l, u_r)`, each in
    /// [-limit, limit].
    pub fn inverse(&self, v: f32, omega: f32) -> (f32, f32) {
        let k_r = (self.gain + self.trim) / self.k;
        let k_l = (self.gain - self.trim) / self.k;
        let omega_r = (v + 0.5 * omega * self.baseline) / self.radius;
        let omega_l = (v - 0.5 * omega * self.baseline) / self.radius;
        let lim = self.limit.abs();
        let u_r = clip(omega_r * k_r, lim);
        let u_l = clip(omega_l * k_l, lim);
        (u_l, u_r)
    }

    /// Forward kinematics (no clipping): wheel commands → `(v, omega)` in
    /// m/s and rad/s; the inverse of [`inverse`](Self::inverse) where the
    /// commands were not clipped.
    pub fn forward(&self, u_l: f32, u_r: f32) -> (f32, f32) {
        let k_r = (self.gain + self.trim) / self.k;
        let k_l = (self.gain - self.trim) / self.k;
        let omega_r = if k_r != 0.0 { u_r / k_r } else { 0.0 };
        let omega_l = if k_l != 0.0 { u_l / k_l } else { 0.0 };
        let v = self.radius * (omega_r + omega_l) * 0.5;
        let omega = self.radius * (omega_r - omega_l) / self.baseline;
        (v, omega)
    }

    /// Maps a Duckie action (velocity fraction, steering), each in [-1, 1]
    /// (clamped; NaN → 0), to wheel commands.
    pub fn action_to_wheels(&self, velocity: f32, steering: f32) -> (f32, f32) {
        let v = sanitize(velocity) * self.v_max;
        let omega = sanitize(steering) * self.omega_max;
        self.inverse(v, omega)
    }

    /// The values in field order, as [`CALIBRATION_RANGES`] lists them.
    pub fn values(&self) -> [f32; 8] {
        [
            self.gain,
            self.trim,
            self.baseline,
            self.radius,
            self.k,
            self.limit,
            self.v_max,
            self.omega_max,
        ]
    }

    /// Checks every value is finite and within its allowed range (the table
    /// in the [module docs](self)), and that `|trim| < gain`; the error
    /// names the first bad key, its value and the range.
    pub fn check(&self) -> Result<(), CalibrationError> {
        for (r, x) in CALIBRATION_RANGES.iter().zip(self.values()) {
            r.check(x)?;
        }
        if self.trim.abs() >= self.gain {
            return Err(CalibrationError::TrimExceedsGain {
                trim: self.trim,
                gain: self.gain,
            });
        }
        Ok(())
    }

    /// The allowed values outside their typical band (see the
    /// [module docs](self)), in field order; values [`check`](Self::check)
    /// refuses are not listed.
    pub fn warnings(&self) -> impl Iterator<Item = CalibrationWarning> {
        CALIBRATION_RANGES
            .iter()
            .zip(self.values())
            .filter(|(r, x)| r.allows(*x) && !r.is_typical(*x))
            .map(|(range, value)| CalibrationWarning { range, value })
    }
}

fn sanitize(x: f32) -> f32 {
    if x.is_nan() {
        0.0
    } else {
        x.clamp(-1.0, 1.0)
    }
}

fn clip(x: f32, lim: f32) -> f32 {
    if x.is_nan() {
        0.0
    } else {
        x.clamp(-lim, lim)
    }
}

/// The Duckie actuator: a 2-D action (forward velocity fraction, steering),
/// each in [-1, 1], through [`Kinematics`] to any [`WheelMotors`].
#[derive(Debug)]
pub struct DuckieDrive<M> {
    motors: M,
    kinematics: Kinematics,
    last: (f32, f32),
}

impl<M: WheelMotors> DuckieDrive<M> {
    /// Wraps `motors` with `kinematics`.
    pub fn new(motors: M, kinematics: Kinematics) -> Self {
        DuckieDrive {
            motors,
            kinematics,
            last: (0.0, 0.0),
        }
    }
    /// The kinematics in use.
    pub fn kinematics(&self) -> &Kinematics {
        &self.kinematics
    }
    /// The wheel commands `(u_l, u_r)` last sent, each in [-1, 1].
    pub fn last_wheels(&self) -> (f32, f32) {
        self.last
    }
    /// The wrapped motors.
    pub fn motors(&mut self) -> &mut M {
        &mut self.motors
    }
    /// Returns the wrapped motors.
    pub fn into_inner(self) -> M {
        self.motors
    }
}

impl<M: WheelMotors> ErrorType for DuckieDrive<M> {
    type Error = M::Error;
}

impl<M: WheelMotors> Actuator for DuckieDrive<M> {
    fn dim(&self) -> usize {
        2
    }
    fn command(&mut self, action: &[f32]) -> Result<(), Self::Error> {
        let v = action.first().copied().unwrap_or(0.0);
        let s = action.get(1).copied().unwrap_or(0.0);
        let (l, r) = self.kinematics.action_to_wheels(v, s);
        self.last = (l, r);
        self.motors.set_wheels(l, r)
    }
    fn stop(&mut self) -> Result<(), Self::Error> {
        self.last = (0.0, 0.0);
        self.motors.release()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Default)]
    struct Rec {
        wheels: (f32, f32),
        released: u32,
    }
    impl ErrorType for Rec {
        type Error = core::convert::Infallible;
    }
    impl WheelMotors for Rec {
        fn set_wheels(&mut self, l: f32, r: f32) -> Result<(), Self::Error> {
            self.wheels = (l, r);
            Ok(())
        }
        fn release(&mut self) -> Result<(), Self::Error> {
            self.released += 1;
            Ok(())
        }
    }

    fn close(a: f32, b: f32) -> bool {
        (a - b).abs() < 1e-5
    }

    #[test]
    fn duckietown_formula() {
        let k = Kinematics::DUCKIETOWN_DEFAULT;
        // Straight at lane-following speed: both wheels (0.19/0.0318)/27.
        let (l, r) = k.inverse(0.19, 0.0);
        assert!(close(l, 0.19 / 0.0318 / 27.0) && close(l, r));
        // Positive omega turns left: right wheel faster.
        let (l, r) = k.inverse(0.1, 1.0);
        assert!(r > l);
        assert!(close(r, (0.1 + 0.05) / 0.0318 / 27.0));
        assert!(close(l, (0.1 - 0.05) / 0.0318 / 27.0));
        // Trim > 0 speeds up the right wheel.
        let t = Kinematics { trim: 0.1, ..k };
        let (l, r) = t.inverse(0.2, 0.0);
        assert!(close(r / l, 1.1 / 0.9));
        // Clipping at limit.
        let c = Kinematics { limit: 0.5, ..k };
        assert_eq!(c.inverse(10.0, 0.0), (0.5, 0.5));
        assert_eq!(c.inverse(-10.0, 0.0), (-0.5, -0.5));
    }

    #[test]
    fn forward_inverts_inverse() {
        let k = Kinematics {
            trim: 0.05,
            gain: 0.9,
            ..Kinematics::DUCKIETOWN_DEFAULT
        };
        let (l, r) = k.inverse(0.15, -1.3);
        let (v, w) = k.forward(l, r);
        assert!(close(v, 0.15) && close(w, -1.3), "{v} {w}");
    }

    #[test]
    fn actuator_maps_and_stops() {
        let mut d = DuckieDrive::new(Rec::default(), Kinematics::DUCKIETOWN_DEFAULT);
        assert_eq!(d.dim(), 2);
        d.command(&[0.1, 0.0]).unwrap();
        let (l, r) = d.motors().wheels;
        assert!(close(l, 0.1 / 0.0318 / 27.0) && close(l, r));
        d.command(&[0.0, 0.1]).unwrap(); // steering +: turn left in place
        let (l, r) = d.motors().wheels;
        assert!(r > 0.0 && l < 0.0 && close(l, -r));
        d.command(&[f32::NAN, 5.0]).unwrap(); // NaN → 0, 5 → 1 (omega_max)
        let (l, r) = d.motors().wheels;
        let u = 8.0 * 0.05 / 0.0318 / 27.0;
        assert!(close(l, -u) && close(r, u), "{l} {r}");
        d.command(&[1.0, 1.0]).unwrap(); // past the limit: clipped
        assert_eq!(d.motors().wheels.1, 1.0);
        d.stop().unwrap();
        d.stop().unwrap();
        assert_eq!(d.motors().released, 2);
        assert_eq!(d.last_wheels(), (0.0, 0.0));
    }

    fn refused(k: Kinematics) -> std::string::String {
        std::format!("{}", k.check().unwrap_err())
    }

    #[test]
    fn check_refuses_values_outside_their_range() {
        let d = Kinematics::DUCKIETOWN_DEFAULT;
        assert_eq!(d.check(), Ok(()));
        // Issue 32's cases: each was accepted (only finiteness was checked).
        assert_eq!(
            refused(Kinematics { gain: -1.0, ..d }),
            "gain = -1.0: outside 0.05..=3.0 (the wheels' speed factor, dimensionless; Duckietown default 1.0)"
        );
        let e = refused(Kinematics { gain: 1e30, ..d });
        assert!(e.starts_with("gain = 1e30: outside 0.05..=3.0"), "{e}");
        let e = refused(Kinematics { trim: 5.0, ..d });
        assert!(e.starts_with("trim = 5.0: outside -0.5..=0.5"), "{e}");
        let e = refused(Kinematics { v_max: 100.0, ..d });
        assert!(e.starts_with("v_max = 100.0: outside 0.05..=2.0"), "{e}");
        assert!(e.contains("in m/s"), "{e}");
        let e = refused(Kinematics {
            omega_max: 1000.0,
            ..d
        });
        assert!(
            e.starts_with("omega_max = 1000.0: outside 0.1..=20.0"),
            "{e}"
        );
        let e = refused(Kinematics { radius: 0.0, ..d });
        assert!(e.starts_with("radius = 0.0: outside 0.01..=0.1"), "{e}");
        let e = refused(Kinematics { k: f32::NAN, ..d });
        assert!(
            e.starts_with("k = NaN: not a finite number; allowed 10.0..=60.0"),
            "{e}"
        );
        let e = refused(Kinematics { limit: 0.0, ..d });
        assert!(e.starts_with("limit = 0.0: outside 0.05..=1.0"), "{e}");
        let e = refused(Kinematics { baseline: 1.0, ..d });
        assert!(e.starts_with("baseline = 1.0: outside 0.05..=0.3"), "{e}");
        // A trim within its range but not below the gain reverses a wheel.
        let k = Kinematics {
            gain: 0.3,
            trim: 0.3,
            ..d
        };
        assert!(
            k.inverse(0.2, 0.0).0 <= 0.0,
            "the left wheel does not drive"
        );
        assert_eq!(k.check().unwrap_err().key(), "trim");
        let e = refused(k);
        assert!(
            e.starts_with(
                "trim = 0.3 with gain = 0.3: |trim| must be less than gain, else the left wheel"
            ),
            "{e}"
        );
        let e = refused(Kinematics {
            gain: 0.2,
            trim: -0.25,
            ..d
        });
        assert!(e.contains("the right wheel"), "{e}");
        assert_eq!(
            Kinematics { gain: 1e30, ..d }.check().unwrap_err().key(),
            "gain"
        );
    }

    #[test]
    fn ranges_are_inclusive_and_hold_the_defaults() {
        let d = Kinematics::DUCKIETOWN_DEFAULT;
        assert_eq!(
            CALIBRATION_RANGES.map(|r| r.key),
            [
                "gain",
                "trim",
                "baseline",
                "radius",
                "k",
                "limit",
                "v_max",
                "omega_max"
            ]
        );
        for (i, r) in CALIBRATION_RANGES.iter().enumerate() {
            assert_eq!(r.default, d.values()[i], "{}", r.key);
            assert!(
                r.min <= r.typical.0
                    && r.typical.0 <= r.default
                    && r.default <= r.typical.1
                    && r.typical.1 <= r.max,
                "{}",
                r.key
            );
            assert_eq!(CalibrationRange::of(r.key), Some(r));
            // Set only field i (the others stay at the defaults).
            let with = |x: f32| {
                let mut v = d.values();
                v[i] = x;
                Kinematics {
                    gain: v[0],
                    trim: v[1],
                    baseline: v[2],
                    radius: v[3],
                    k: v[4],
                    limit: v[5],
                    v_max: v[6],
                    omega_max: v[7],
                }
            };
            for ok in [r.min, r.max, r.default] {
                assert_eq!(with(ok).check(), Ok(()), "{} = {ok}", r.key);
            }
            let step = (r.max - r.min) * 1e-3;
            for bad in [r.min - step, r.max + step, f32::INFINITY, f32::NAN] {
                let e = with(bad).check().unwrap_err();
                assert_eq!(e.key(), r.key, "{} = {bad}", r.key);
                let s = std::format!("{e}");
                assert!(s.starts_with(&std::format!("{} = ", r.key)), "{s}");
                assert!(
                    s.contains(&std::format!("{:?}..={:?}", r.min, r.max)),
                    "{s}"
                );
            }
            // The edges warn, except where the edge is the default (limit 1).
            for edge in [r.min, r.max] {
                let w: std::vec::Vec<_> = with(edge).warnings().collect();
                if edge == r.default {
                    assert!(w.is_empty(), "{} = {edge}: {w:?}", r.key);
                } else {
                    assert_eq!(w.len(), 1, "{} = {edge}", r.key);
                    assert_eq!(w[0].range.key, r.key);
                }
            }
        }
        assert_eq!(CalibrationRange::of("speed"), None);
        assert_eq!(d.warnings().count(), 0);
    }

    #[test]
    fn unusual_values_warn_naming_the_key() {
        let d = Kinematics::DUCKIETOWN_DEFAULT;
        let k = Kinematics {
            gain: 2.5,
            trim: 0.2,
            ..d
        };
        assert_eq!(k.check(), Ok(()));
        let w: std::vec::Vec<_> = k.warnings().map(|w| std::format!("{w}")).collect();
        assert_eq!(w.len(), 2, "{w:?}");
        assert!(
            w[0].starts_with(
                "gain = 2.5 is unusual: a calibrated Duckiebot has 0.5..=1.5 (allowed 0.05..=3.0;"
            ),
            "{w:?}"
        );
        assert!(w[1].starts_with("trim = 0.2 is unusual"), "{w:?}");
        // A tuned but ordinary calibration does not warn.
        let k = Kinematics {
            gain: 0.85,
            trim: -0.02,
            v_max: 0.5,
            omega_max: 4.0,
            ..d
        };
        assert_eq!(k.warnings().count(), 0);
        // A refused value is the error's, not a warning.
        assert_eq!(Kinematics { gain: 50.0, ..d }.warnings().count(), 0);
    }
}
