//! Exploration for the encoder's frame database: the lane follower drives
//! with noise, wanders across the lanes and now and then hands over to a
//! burst of random actions, so the frames cover on-lane, off-centre and
//! leaving-the-road views (the authors recorded frames while exploring).

use super::teacher::LaneFollower;
use super::track::{HALF, RIGHT_LANE_D};
use super::world::{DuckieConfig, DuckieTask, DuckieWorld};
use dcoach_hw::Kinematics;
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;

/// Noise of the exploring driver.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExploreNoise {
    /// Half-width of the uniform steering perturbation, action units.
    pub steer: f32,
    /// Probability per step of a burst of one random action (10-40 steps).
    pub burst_prob: f64,
    /// Probability per step of picking a new followed lateral offset.
    pub retarget_prob: f64,
}

impl Default for ExploreNoise {
    fn default() -> Self {
        ExploreNoise {
            steer: 0.15,
            burst_prob: 0.01,
            retarget_prob: 0.01,
        }
    }
}

/// A noisy driver on a free-driving world (episodes restart off the road).
pub struct Explorer {
    /// The world (task free, random layouts).
    pub world: DuckieWorld,
    follower: LaneFollower,
    noise: ExploreNoise,
    kin: Kinematics,
    rng: Pcg64Mcg,
    burst: u32,
    burst_action: [f32; 2],
    /// Episodes started.
    pub episodes: u32,
}

impl Explorer {
    /// An explorer seeded by `seed`.
    pub fn new(noise: ExploreNoise, seed: u64) -> Self {
        let cfg = DuckieConfig {
            task: DuckieTask::Free,
            start_lateral: 0.08,
            start_heading: 0.5,
            lighting: 0.25,
            ..DuckieConfig::default()
        };
        Explorer {
            world: DuckieWorld::new(cfg, seed),
            follower: LaneFollower::default(),
            noise,
            kin: Kinematics::DUCKIETOWN_DEFAULT,
            rng: Pcg64Mcg::seed_from_u64(seed ^ 0xE8F1_0BE5_D0C4_0001),
            burst: 0,
            burst_action: [0.0; 2],
            episodes: 1,
        }
    }

    /// One step of driving; returns true if the episode restarted.
    pub fn step(&mut self) -> bool {
        if self.rng.random::<f64>() < self.noise.retarget_prob {
            self.follower.lane_d = self.rng.random_range(-(HALF - 0.03)..(HALF - 0.03));
        }
        let a = if self.burst > 0 {
            self.burst -= 1;
            self.burst_action
        } else if self.rng.random::<f64>() < self.noise.burst_prob {
            self.burst = self.rng.random_range(10..40);
            self.burst_action = [
                self.rng.random_range(0.05..0.5),
                self.rng.random_range(-0.6..0.6),
            ];
            self.burst_action
        } else {
            let w = &self.world;
            let mut a = self.follower.action(w.track(), &w.pose, w.s, &self.kin);
            let n = self.noise.steer;
            if n > 0.0 {
                a[1] += self.rng.random_range(-n..n);
            }
            a[0] *= self.rng.random_range(0.6..1.3);
            a
        };
        let (l, r) = self.kin.action_to_wheels(a[0], a[1]);
        if self.world.step_wheels(l, r).end.is_some() {
            self.world.reset();
            self.follower.lane_d = RIGHT_LANE_D;
            self.burst = 0;
            self.episodes += 1;
            return true;
        }
        false
    }

    /// Renders the current view into `out[..frame_len]`.
    pub fn frame(&mut self, out: &mut [u8]) {
        self.world.render(out);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exploration_covers_both_lanes_and_restarts() {
        let mut e = Explorer::new(ExploreNoise::default(), 1);
        let (mut left, mut right, mut restarts) = (0, 0, 0);
        for _ in 0..20_000 {
            restarts += e.step() as u32;
            if e.world.d.is_finite() {
                if e.world.d > 0.0 {
                    left += 1;
                } else {
                    right += 1;
                }
            }
        }
        assert!(left > 1000 && right > 1000, "left {left} right {right}");
        assert!(restarts > 3, "restarts {restarts}");
    }
}
