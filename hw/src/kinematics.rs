//! Duckietown differential-drive kinematics and the Duckie actuator (`no_std`,
//! pure: the Duckie simulator uses the same code).
//!
//! Sign convention (as in ROS): forward velocity `v > 0` drives forward;
//! angular rate `omega > 0` turns **left** (counter-clockwise seen from
//! above). The Duckie policy's steering action follows it: steering `+1` =
//! full left turn.

use crate::{Actuator, ErrorType, WheelMotors};

/// Per-robot kinematics calibration (Duckietown's `kinematics` file).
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
    /// Wheel command limit in [0, 1] (commands are clipped to ±limit).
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

    /// Checks the values are usable (finite, positive where they divide);
    /// returns the name of the first bad field.
    pub fn check(&self) -> Result<(), &'static str> {
        let fields = [
            ("gain", self.gain),
            ("trim", self.trim),
            ("baseline", self.baseline),
            ("radius", self.radius),
            ("k", self.k),
            ("limit", self.limit),
            ("v_max", self.v_max),
            ("omega_max", self.omega_max),
        ];
        for (name, v) in fields {
            if !v.is_finite() {
                return Err(name);
            }
        }
        if self.baseline <= 0.0 {
            return Err("baseline");
        }
        if self.radius <= 0.0 {
            return Err("radius");
        }
        if self.k <= 0.0 {
            return Err("k");
        }
        if !(0.0..=1.0).contains(&self.limit) {
            return Err("limit");
        }
        Ok(())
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

    #[test]
    fn check_names_bad_field() {
        let k = Kinematics {
            radius: 0.0,
            ..Kinematics::DUCKIETOWN_DEFAULT
        };
        assert_eq!(k.check(), Err("radius"));
        assert_eq!(Kinematics::DUCKIETOWN_DEFAULT.check(), Ok(()));
    }
}
