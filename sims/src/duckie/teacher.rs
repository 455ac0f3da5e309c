//! The privileged lane-following teacher: pure pursuit of the right lane's
//! centre on the true pose, as a Duckie action (velocity fraction, steering).

use super::track::{Track, RIGHT_LANE_D};
use super::world::Pose;
use dcoach_hw::Kinematics;

/// Pure-pursuit settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LaneFollower {
    /// Forward speed, m/s.
    pub speed: f64,
    /// Look-ahead distance along the lane, metres.
    pub lookahead: f64,
    /// Lateral offset of the followed line, metres (+ left of the centre line).
    pub lane_d: f64,
}

impl Default for LaneFollower {
    /// 0.3 m/s, 0.2 m look-ahead, the right lane's centre.
    fn default() -> Self {
        LaneFollower {
            speed: 0.3,
            lookahead: 0.2,
            lane_d: RIGHT_LANE_D,
        }
    }
}

impl LaneFollower {
    /// (v m/s, omega rad/s) at `pose`, whose centre-line arc length is `s`.
    pub fn twist(&self, track: &Track, pose: &Pose, s: f64) -> (f64, f64) {
        let (tx, ty, _) = track.pose_at(s + self.lookahead, self.lane_d);
        let (dx, dy) = (tx - pose.x, ty - pose.y);
        let (sn, c) = (libm::sin(pose.theta), libm::cos(pose.theta));
        let xr = c * dx + sn * dy;
        let yr = -sn * dx + c * dy;
        let d2 = (xr * xr + yr * yr).max(1e-6);
        let kappa = 2.0 * yr / d2;
        if xr <= 0.0 {
            // The target is behind: turn towards it on the spot-ish.
            return (0.3 * self.speed, if yr >= 0.0 { 4.0 } else { -4.0 });
        }
        (self.speed, self.speed * kappa)
    }

    /// The Duckie action (velocity fraction, steering), each in [-1, 1], for
    /// the kinematics' `v_max` and `omega_max`.
    pub fn action(&self, track: &Track, pose: &Pose, s: f64, kin: &Kinematics) -> [f32; 2] {
        let (v, w) = self.twist(track, pose, s);
        [
            (v / kin.v_max as f64).clamp(-1.0, 1.0) as f32,
            (w / kin.omega_max as f64).clamp(-1.0, 1.0) as f32,
        ]
    }
}
