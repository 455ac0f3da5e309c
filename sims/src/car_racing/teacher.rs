//! A privileged path-following teacher: pure pursuit on the centreline with a
//! curvature-based speed target and traction control, reading the true pose,
//! speed and track (spec §10).

use super::car::{Car, WHEEL_R};
use super::track::Track;
use super::world::{CarRacing, CarRacingConfig};
use core::f64::consts::PI;

/// Wheelbase of the car, metres.
const WHEELBASE: f64 = 3.24;
/// Rear axle in the car frame (y forward), metres.
const REAR_AXLE_Y: f64 = -1.64;

/// Parameters of the path follower (names as in the golden reference controller).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PursuitParams {
    /// Lookahead per unit speed, seconds (lookahead = la_k·v, metres).
    pub la_k: f64,
    /// Minimum lookahead, metres.
    pub la_min: f64,
    /// Maximum lookahead, metres.
    pub la_max: f64,
    /// Allowed lateral acceleration for the speed target, m/s².
    pub a_lat: f64,
    /// Speed ceiling, m/s.
    pub v_max: f64,
    /// Brake per m/s of excess speed, 1/(m/s).
    pub brake_gain: f64,
    /// Curvature preview horizon per unit speed, seconds (horizon = horizon_k·v, metres).
    pub horizon_k: f64,
    /// Gas when below the speed target, in [0, 1].
    pub gas: f64,
    /// Traction control: no gas while rear-wheel slip exceeds this, m/s.
    pub slip_max: f64,
    /// Gas per m/s below the speed target, 1/(m/s), at most [`PursuitParams::gas`]
    /// (0: [`PursuitParams::gas`] whenever below the target).
    pub gas_gain: f64,
    /// Braking-distance speed profile: a bend beyond the preview horizon
    /// also caps the speed, at `sqrt(v_bend² + 2·decel·d)` for a bend `d`
    /// metres past the horizon, so the car slows gradually before it, m/s²
    /// (0: only bends within the horizon count).
    pub decel: f64,
    /// Longest curvature preview, metres (0: no limit), e.g. to keep the
    /// teacher's braking to bends that are in the camera's view.
    pub horizon_max: f64,
}

impl Default for PursuitParams {
    /// This teacher's parameters: the reference values with `a_lat` 230 and
    /// `horizon_k` 0.45 (tuned on seeds 1000..1029 and 2000..2099).
    fn default() -> Self {
        PursuitParams {
            a_lat: 230.0,
            horizon_k: 0.45,
            ..Self::reference()
        }
    }
}

impl PursuitParams {
    /// The refined settings' teacher (`dcoach-robot --settings refined`):
    /// it takes bends at 140 m/s² instead of 230 (its speed target is
    /// `sqrt(a_lat / curvature)`), eases off the gas near its speed target,
    /// 0.1 per m/s below it (full gas from 10 m/s below; the default floors
    /// it until the target), and slows only for bends at most 20 m ahead,
    /// about what the camera shows (its curvature preview is
    /// `horizon_k·v`, at most this; the default's has no limit).
    pub fn refined() -> Self {
        PursuitParams {
            a_lat: 140.0,
            gas_gain: 0.1,
            horizon_max: 20.0,
            ..Self::default()
        }
    }
}

/// Checks a lateral acceleration for [`PursuitParams::a_lat`], m/s²: it must
/// be positive and finite (the speed target is `sqrt(a_lat / curvature)`).
pub fn check_lateral_accel(a_lat: f64) -> Result<f64, String> {
    if a_lat > 0.0 && a_lat.is_finite() {
        Ok(a_lat)
    } else {
        Err(format!("{a_lat} m/s² is not positive; give e.g. 150"))
    }
}

/// `v` if it is zero or positive and finite, else an error naming it in
/// `unit` with an `example` of a good value.
fn zero_or_positive(v: f64, unit: &str, example: &str) -> Result<f64, String> {
    if v >= 0.0 && v.is_finite() {
        Ok(v)
    } else {
        Err(format!(
            "{v} {unit} is not zero or positive; give e.g. {example}"
        ))
    }
}

/// Checks a gas gain for [`PursuitParams::gas_gain`], 1/(m/s): it must be
/// zero (full gas whenever below the speed target) or positive and finite.
pub fn check_gas_gain(gain: f64) -> Result<f64, String> {
    zero_or_positive(gain, "per m/s", "0.1 (0: full gas below the target)")
}

/// Checks a preview limit for [`PursuitParams::horizon_max`], metres: it
/// must be zero (no limit) or positive and finite.
pub fn check_horizon_max(m: f64) -> Result<f64, String> {
    zero_or_positive(m, "m", "20 (0: no limit)")
}

impl PursuitParams {
    /// The golden reference controller's parameters (`controller_params`).
    pub fn reference() -> Self {
        PursuitParams {
            la_k: 0.4,
            la_min: 6.0,
            la_max: 30.0,
            a_lat: 170.0,
            v_max: 110.0,
            brake_gain: 0.05,
            horizon_k: 0.6,
            gas: 1.0,
            slip_max: 6.0,
            gas_gain: 0.0,
            decel: 0.0,
            horizon_max: 0.0,
        }
    }
}

/// Pure-pursuit centreline follower with its nearest-point hint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathFollower {
    /// Parameters.
    pub params: PursuitParams,
    /// The speed target of the last [`PathFollower::action`], m/s.
    pub v_target: f64,
    hint: Option<usize>,
}

fn wrap(a: f64) -> f64 {
    (a + PI).rem_euclid(2.0 * PI) - PI
}

impl PathFollower {
    /// A follower with `params`.
    pub fn new(params: PursuitParams) -> Self {
        PathFollower {
            params,
            v_target: 0.0,
            hint: None,
        }
    }

    /// Forgets the nearest-point hint (call when a new track starts).
    pub fn reset(&mut self) {
        self.hint = None;
    }

    /// Index of the centreline point nearest to `p` (metres), searched near
    /// the last one.
    pub fn nearest(&mut self, track: &Track, p: [f64; 2]) -> usize {
        let n = track.len();
        let d2 = |i: usize| {
            let q = track.points[i % n];
            (q.x - p[0]).powi(2) + (q.y - p[1]).powi(2)
        };
        let (lo, hi) = match self.hint {
            Some(h) if h < n => (h + n - 10, h + n + 40),
            _ => (0, n),
        };
        let mut best = lo % n;
        let mut bd = f64::MAX;
        for i in lo..hi {
            let d = d2(i % n);
            if d < bd {
                bd = d;
                best = i % n;
            }
        }
        // Lost (e.g. far off the road): fall back to a full search.
        if bd > 400.0 && self.hint.is_some() {
            for i in 0..n {
                let d = d2(i);
                if d < bd {
                    bd = d;
                    best = i;
                }
            }
        }
        self.hint = Some(best);
        best
    }

    /// The action (steer, gas, brake) for the car on the track.
    pub fn action(&mut self, track: &Track, car: &Car) -> [f32; 3] {
        let pr = self.params;
        let n = track.len();
        let pos = car.position();
        let i0 = self.nearest(track, pos);
        let v = car.speed();
        // Lookahead target along the centreline.
        let la = (pr.la_k * v).clamp(pr.la_min, pr.la_max);
        let rear = car.to_world([0.0, REAR_AXLE_Y]);
        let mut target = [track.points[i0].x, track.points[i0].y];
        for j in i0..i0 + n {
            let q = track.points[j % n];
            target = [q.x, q.y];
            if (q.x - rear[0]).hypot(q.y - rear[1]) >= la + 1.64 {
                break;
            }
        }
        let (s, c) = car.angle.sin_cos();
        let d = [target[0] - rear[0], target[1] - rear[1]];
        let lx = c * d[0] + s * d[1];
        let ly = -s * d[0] + c * d[1];
        let l2 = (lx * lx + ly * ly).max(1e-6);
        let kappa = 2.0 * lx / l2;
        let steer = (WHEELBASE * kappa).atan().clamp(-1.0, 1.0);
        // Speed target from the sharpest curvature within the preview horizon.
        let mut horizon = (pr.horizon_k * v).max(5.0);
        if pr.horizon_max > 0.0 {
            horizon = horizon.min(pr.horizon_max);
        }
        let mut v_target = pr.v_max;
        let steps = (horizon / 3.5).ceil() as usize + 1;
        // With a braking profile, bends up to the distance needed to brake
        // from v_max count too (points are 3.5 m apart).
        let far = if pr.decel > 0.0 {
            steps + ((pr.v_max * pr.v_max / (2.0 * pr.decel)) / 3.5).ceil() as usize
        } else {
            steps
        };
        for k in 0..far.min(n) {
            let a = track.points[(i0 + k + n - 1) % n].beta;
            let b = track.points[(i0 + k + 1) % n].beta;
            let curv = wrap(b - a).abs() / 7.0;
            if curv > 1e-6 {
                let v_bend = (pr.a_lat / curv).sqrt();
                // Past the horizon: the speed from which the car brakes to
                // v_bend over the metres between.
                let cap = if k < steps {
                    v_bend
                } else {
                    let past = 3.5 * (k + 1 - steps) as f64;
                    (v_bend * v_bend + 2.0 * pr.decel * past).sqrt()
                };
                v_target = v_target.min(cap);
            }
        }
        self.v_target = v_target;
        let mut gas = 0.0;
        let mut brake = 0.0;
        if v < v_target {
            gas = if pr.gas_gain > 0.0 {
                (pr.gas_gain * (v_target - v)).min(pr.gas)
            } else {
                pr.gas
            };
            // Traction control on the driven rear wheels.
            let lv = car.local_velocity();
            let slip = (car.wheels[2].omega.max(car.wheels[3].omega)) * WHEEL_R - lv[1];
            if slip > pr.slip_max {
                gas = 0.0;
            }
        } else {
            brake = (pr.brake_gain * (v - v_target)).clamp(0.0, 0.85);
        }
        [steer as f32, gas as f32, brake as f32]
    }
}

/// Result of one teacher episode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpisodeResult {
    /// Track seed.
    pub seed: u64,
    /// Episode return (Gymnasium's score).
    pub score: f64,
    /// Steps taken.
    pub steps: u32,
    /// Tiles visited.
    pub tiles_visited: usize,
    /// Tiles of the track.
    pub tiles_total: usize,
    /// Whether the lap was finished.
    pub lap_finished: bool,
}

/// Drives one episode on `seed` with the path follower (no feedback model).
pub fn run_teacher_episode(
    world: &mut CarRacing,
    follower: &mut PathFollower,
    seed: u64,
) -> EpisodeResult {
    world.reset(seed);
    follower.reset();
    let mut score = 0.0;
    loop {
        let a = follower.action(&world.track, &world.car);
        let s = world.step(a);
        score += s.reward;
        if let Some(end) = s.end {
            return EpisodeResult {
                seed,
                score,
                steps: world.steps,
                tiles_visited: world.visited_count,
                tiles_total: world.n_tiles(),
                lap_finished: end == super::world::EndReason::LapFinished,
            };
        }
    }
}

/// Scores the path follower on each seed (physics only, no rendering unless `render`).
pub fn evaluate_teacher(
    params: PursuitParams,
    seeds: impl IntoIterator<Item = u64>,
    render: bool,
) -> Vec<EpisodeResult> {
    let cfg = CarRacingConfig {
        render,
        ..Default::default()
    };
    let mut world = CarRacing::new(cfg, 0);
    let mut f = PathFollower::new(params);
    seeds
        .into_iter()
        .map(|s| run_teacher_episode(&mut world, &mut f, s))
        .collect()
}
