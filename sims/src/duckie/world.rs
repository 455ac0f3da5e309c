//! The Duckie lane world: a differential-drive robot on a road loop, its
//! episode rules and the track-fraction metric.
//!
//! Motion uses the hardware layer's kinematics ([`dcoach_hw::Kinematics`]):
//! the actuator maps the action to wheel commands with the *assumed*
//! calibration (as on the robot), and the world turns wheel commands back
//! into (v, omega) with the robot's *actual* calibration, so a trim error
//! drifts the simulated robot as it drifts a real one. One wheel command is
//! one step of `1 / rate_hz` seconds (the camera rate), integrated exactly
//! along the arc.

use super::camera::{CameraModel, Renderer};
use super::track::{wrap_angle, Track, HALF, LAYOUTS, RIGHT_LANE_D, YELLOW_W};
use dcoach_hw::{EpisodeEnd, Kinematics, StepOutcome};
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;

/// The Duckiebot's camera rate, frames (and control ticks) per second.
pub const DUCKIE_HZ: f64 = 30.0;
/// Episode time limit, seconds (the paper's).
pub const EPISODE_SECONDS: f64 = 30.0;

/// Which of the paper's two tasks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DuckieTask {
    /// Drive anywhere on the road: the episode fails when the robot's centre
    /// leaves the road (past the outer edge of a white line).
    Free,
    /// Drive in the right lane: the episode fails when the robot's centre
    /// crosses the yellow centre line or the right white line's outer edge.
    RightLane,
}

impl DuckieTask {
    /// Parses `free` or `right-lane`.
    pub fn parse(s: &str) -> Result<Self, String> {
        match s {
            "free" => Ok(DuckieTask::Free),
            "right-lane" | "right_lane" | "lane" => Ok(DuckieTask::RightLane),
            other => Err(format!(
                "--task: unknown task \"{other}\"; expected free or right-lane"
            )),
        }
    }
    /// The name used in summaries.
    pub fn name(self) -> &'static str {
        match self {
            DuckieTask::Free => "free",
            DuckieTask::RightLane => "right-lane",
        }
    }
    /// Lateral band (min, max) of the robot's centre that keeps the episode
    /// alive, metres from the centre line (+ left).
    pub fn band(self) -> (f64, f64) {
        match self {
            DuckieTask::Free => (-HALF, HALF),
            DuckieTask::RightLane => (-HALF, YELLOW_W / 2.0),
        }
    }
}

/// Settings of the world.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DuckieConfig {
    /// The task.
    pub task: DuckieTask,
    /// Layout index into [`LAYOUTS`]; `None`: a random layout per episode.
    pub track: Option<usize>,
    /// Steps per second.
    pub rate_hz: f64,
    /// Episode time limit, seconds.
    pub episode_seconds: f64,
    /// The robot's true kinematics (what the wheels really do).
    pub actual: Kinematics,
    /// The camera.
    pub camera: CameraModel,
    /// Start poses: lateral offset drawn from the right lane's centre ± this, metres.
    pub start_lateral: f64,
    /// Start poses: heading error drawn from ± this, radians.
    pub start_heading: f64,
    /// Per-episode lighting factor drawn from 1 ± this.
    pub lighting: f32,
}

impl Default for DuckieConfig {
    fn default() -> Self {
        DuckieConfig {
            task: DuckieTask::RightLane,
            track: None,
            rate_hz: DUCKIE_HZ,
            episode_seconds: EPISODE_SECONDS,
            actual: Kinematics::DUCKIETOWN_DEFAULT,
            camera: CameraModel::default(),
            start_lateral: 0.04,
            start_heading: 0.25,
            lighting: 0.15,
        }
    }
}

/// Position (m) and heading (rad, counter-clockwise from east) of the robot's
/// axle centre.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose {
    /// x, metres.
    pub x: f64,
    /// y, metres.
    pub y: f64,
    /// Heading, radians.
    pub theta: f64,
}

/// The Duckie lane world.
#[derive(Debug, Clone)]
pub struct DuckieWorld {
    /// Settings.
    pub cfg: DuckieConfig,
    tracks: Vec<Track>,
    /// Index of the current layout.
    pub track_index: usize,
    /// The robot's pose now.
    pub pose: Pose,
    /// The pose before the last step (where the last action was computed).
    pub prev_pose: Pose,
    /// Centre-line arc length at `pose` (last known on the road).
    pub s: f64,
    /// Centre-line arc length at `prev_pose`.
    pub prev_s: f64,
    /// Lateral offset at `pose`, metres (+ left).
    pub d: f64,
    /// Forward centre-line distance travelled this episode, metres.
    pub travelled: f64,
    /// Steps in this episode.
    pub steps: u32,
    /// Steps since the world was made.
    pub total_steps: u64,
    /// Episodes started.
    pub episodes: u32,
    /// The last step's outcome.
    pub last: StepOutcome,
    /// Last wheel commands (u_l, u_r).
    pub wheels: (f32, f32),
    /// This episode's lighting factor.
    pub light: f32,
    /// Frames rendered (the camera's sequence number).
    pub frame_sequence: u32,
    renderer: Renderer,
    rng: Pcg64Mcg,
}

impl DuckieWorld {
    /// A world seeded by `seed`; starts the first episode.
    pub fn new(cfg: DuckieConfig, seed: u64) -> Self {
        let tracks = (0..LAYOUTS.len()).map(Track::layout).collect();
        let mut w = DuckieWorld {
            renderer: Renderer::new(cfg.camera),
            cfg,
            tracks,
            track_index: 0,
            pose: Pose::default(),
            prev_pose: Pose::default(),
            s: 0.0,
            prev_s: 0.0,
            d: 0.0,
            travelled: 0.0,
            steps: 0,
            total_steps: 0,
            episodes: 0,
            last: StepOutcome::default(),
            wheels: (0.0, 0.0),
            light: 1.0,
            frame_sequence: 0,
            rng: Pcg64Mcg::seed_from_u64(seed ^ 0xD0C4_1E00_0000_0006),
        };
        w.reset();
        w
    }

    /// The current track.
    pub fn track(&self) -> &Track {
        &self.tracks[self.track_index]
    }

    /// The renderer (camera model, palette).
    pub fn renderer(&self) -> &Renderer {
        &self.renderer
    }

    /// Starts a new episode: a layout (fixed or drawn), a start pose in the
    /// right lane at a random place of the loop, a lighting factor.
    pub fn reset(&mut self) {
        self.track_index = match self.cfg.track {
            Some(i) => i % self.tracks.len(),
            None => self.rng.random_range(0..self.tracks.len()),
        };
        let len = self.tracks[self.track_index].length();
        let s = self.rng.random_range(0.0..len);
        let dl = self.cfg.start_lateral;
        let dh = self.cfg.start_heading;
        let d = RIGHT_LANE_D
            + if dl > 0.0 {
                self.rng.random_range(-dl..dl)
            } else {
                0.0
            };
        let eh = if dh > 0.0 {
            self.rng.random_range(-dh..dh)
        } else {
            0.0
        };
        let l = self.cfg.lighting;
        self.light = 1.0
            + if l > 0.0 {
                self.rng.random_range(-l..l)
            } else {
                0.0
            };
        let (x, y, h) = self.track().pose_at(s, d);
        self.start_at(Pose {
            x,
            y,
            theta: wrap_angle(h + eh),
        });
        self.episodes += 1;
    }

    /// Starts an episode from `pose` on the current track (does not count
    /// as a new episode).
    pub fn start_at(&mut self, pose: Pose) {
        self.pose = pose;
        self.prev_pose = pose;
        let loc = self.track().locate(pose.x, pose.y);
        self.s = loc.map(|l| l.s).unwrap_or(0.0);
        self.prev_s = self.s;
        self.d = loc.map(|l| l.d).unwrap_or(f64::INFINITY);
        self.travelled = 0.0;
        self.steps = 0;
        self.wheels = (0.0, 0.0);
        self.last = StepOutcome {
            reward: 0.0,
            end: None,
            progress: 0.0,
        };
    }

    /// Selects layout `index` for the following episodes (and this one, from
    /// a fresh start pose).
    pub fn set_track(&mut self, index: usize) {
        self.cfg.track = Some(index % self.tracks.len());
        self.reset();
    }

    /// Fraction of the track length travelled this episode, in [0, 1].
    pub fn track_fraction(&self) -> f64 {
        (self.travelled / self.track().length()).clamp(0.0, 1.0)
    }

    /// One step of `1 / rate_hz` s with wheel commands (u_l, u_r) in [-1, 1].
    pub fn step_wheels(&mut self, u_l: f32, u_r: f32) -> StepOutcome {
        let clean = |u: f32| if u.is_nan() { 0.0 } else { u.clamp(-1.0, 1.0) };
        let (u_l, u_r) = (clean(u_l), clean(u_r));
        self.wheels = (u_l, u_r);
        let (v, w) = self.cfg.actual.forward(u_l, u_r);
        let (v, w) = (v as f64, w as f64);
        let dt = 1.0 / self.cfg.rate_hz;
        self.prev_pose = self.pose;
        self.prev_s = self.s;
        let p = &mut self.pose;
        if w.abs() < 1e-9 {
            p.x += v * dt * libm::cos(p.theta);
            p.y += v * dt * libm::sin(p.theta);
        } else {
            let r = v / w;
            let th1 = p.theta + w * dt;
            p.x += r * (libm::sin(th1) - libm::sin(p.theta));
            p.y -= r * (libm::cos(th1) - libm::cos(p.theta));
            p.theta = th1;
        }
        p.theta = wrap_angle(p.theta);
        self.steps += 1;
        self.total_steps += 1;
        let len = self.track().length();
        let before = self.travelled;
        let loc = self.track().locate(self.pose.x, self.pose.y);
        let mut end = None;
        match loc {
            Some(l) => {
                let mut ds = l.s - self.s;
                if ds > len / 2.0 {
                    ds -= len;
                } else if ds < -len / 2.0 {
                    ds += len;
                }
                self.travelled += ds;
                self.s = l.s;
                self.d = l.d;
                let (lo, hi) = self.cfg.task.band();
                if l.d < lo || l.d > hi {
                    end = Some(EpisodeEnd::Failed);
                }
            }
            None => {
                self.d = f64::INFINITY;
                end = Some(EpisodeEnd::Failed);
            }
        }
        if end.is_none() {
            if self.travelled >= len {
                end = Some(EpisodeEnd::Completed);
            } else if self.steps as f64 >= self.cfg.episode_seconds * self.cfg.rate_hz - 1e-9 {
                end = Some(EpisodeEnd::TimeLimit);
            }
        }
        let frac_before = (before / len).clamp(0.0, 1.0);
        let frac = self.track_fraction();
        self.last = StepOutcome {
            reward: 100.0 * (frac - frac_before),
            end,
            progress: frac,
        };
        self.last
    }

    /// Renders the camera's view of the current pose into `out[..frame_len]`.
    pub fn render(&mut self, out: &mut [u8]) {
        let track = &self.tracks[self.track_index];
        self.renderer.render(
            track,
            self.pose.x,
            self.pose.y,
            self.pose.theta,
            self.light,
            out,
        );
        self.frame_sequence = self.frame_sequence.wrapping_add(1);
    }

    /// Bytes of one camera frame.
    pub fn frame_len(&self) -> usize {
        self.renderer.frame_len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Arc length of the start of the first straight tile.
    fn straight(w: &DuckieWorld) -> f64 {
        w.track()
            .tiles
            .iter()
            .find(|t| t.kind == super::super::track::TileKind::Straight)
            .unwrap()
            .s0
    }

    fn world(task: DuckieTask, track: usize) -> DuckieWorld {
        DuckieWorld::new(
            DuckieConfig {
                task,
                track: Some(track),
                ..DuckieConfig::default()
            },
            3,
        )
    }

    #[test]
    fn straight_wheels_drive_straight_and_count_progress() {
        let mut w = world(DuckieTask::Free, 1);
        let (x, y, h) = w.track().pose_at(straight(&w), RIGHT_LANE_D);
        w.start_at(Pose { x, y, theta: h });
        let k = w.cfg.actual;
        let (l, r) = k.inverse(0.3, 0.0);
        for _ in 0..30 {
            assert!(w.step_wheels(l, r).end.is_none());
        }
        // One second at 0.3 m/s along the first straight.
        assert!((w.travelled - 0.3).abs() < 1e-4, "{}", w.travelled);
        assert!((w.d - RIGHT_LANE_D).abs() < 1e-6);
        let expect = 0.3 / w.track().length();
        assert!((w.last.progress - expect).abs() < 1e-4);
    }

    #[test]
    fn tasks_fail_at_their_lines() {
        // Turning left across the yellow line fails the lane task, not the free one.
        for (task, fails) in [(DuckieTask::RightLane, true), (DuckieTask::Free, false)] {
            let mut w = world(task, 1);
            let (x, y, h) = w.track().pose_at(straight(&w), RIGHT_LANE_D);
            w.start_at(Pose {
                x,
                y,
                theta: h + 0.6,
            });
            let (l, r) = w.cfg.actual.inverse(0.3, 0.0);
            let mut end = None;
            for _ in 0..40 {
                end = w.step_wheels(l, r).end;
                if end.is_some() {
                    break;
                }
            }
            assert_eq!(
                end == Some(EpisodeEnd::Failed),
                fails,
                "{task:?}: {end:?} d {}",
                w.d
            );
        }
        // Driving straight off the road fails both.
        let mut w = world(DuckieTask::Free, 0);
        let (x, y, h) = w.track().pose_at(0.3, 0.0);
        w.start_at(Pose {
            x,
            y,
            theta: h - 1.2,
        });
        let (l, r) = w.cfg.actual.inverse(0.3, 0.0);
        let mut end = None;
        for _ in 0..60 {
            end = w.step_wheels(l, r).end;
            if end.is_some() {
                break;
            }
        }
        assert_eq!(end, Some(EpisodeEnd::Failed));
    }

    #[test]
    fn standing_still_times_out_after_30_seconds() {
        let mut w = world(DuckieTask::RightLane, 2);
        let mut n = 0;
        loop {
            n += 1;
            if let Some(e) = w.step_wheels(0.0, 0.0).end {
                assert_eq!(e, EpisodeEnd::TimeLimit);
                break;
            }
        }
        assert_eq!(n, 900);
        assert_eq!(w.last.progress, 0.0);
    }

    #[test]
    fn trim_error_drifts_like_the_real_robot() {
        let mut cfg = DuckieConfig {
            track: Some(1),
            ..DuckieConfig::default()
        };
        // The robot's right motor needs 5 % more command than assumed (its
        // calibration would say trim 0.05): uncalibrated, it drifts right.
        cfg.actual.trim = 0.05;
        let mut w = DuckieWorld::new(cfg, 1);
        let (x, y, h) = w.track().pose_at(straight(&w), RIGHT_LANE_D);
        w.start_at(Pose { x, y, theta: h });
        let (l, r) = Kinematics::DUCKIETOWN_DEFAULT.inverse(0.3, 0.0);
        for _ in 0..30 {
            w.step_wheels(l, r);
        }
        assert!(w.d < RIGHT_LANE_D - 0.01, "drifted right: d {}", w.d);
        // Calibrated (assumed = actual), it drives straight.
        let (x, y, h) = w.track().pose_at(straight(&w), RIGHT_LANE_D);
        w.start_at(Pose { x, y, theta: h });
        let (l, r) = w.cfg.actual.inverse(0.3, 0.0);
        for _ in 0..30 {
            w.step_wheels(l, r);
        }
        assert!((w.d - RIGHT_LANE_D).abs() < 1e-6);
    }

    #[test]
    fn resets_are_seeded() {
        let a = DuckieWorld::new(DuckieConfig::default(), 5);
        let b = DuckieWorld::new(DuckieConfig::default(), 5);
        let c = DuckieWorld::new(DuckieConfig::default(), 6);
        assert_eq!(a.pose, b.pose);
        assert_ne!(a.pose, c.pose);
    }
}
