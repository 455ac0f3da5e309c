//! The paper's simulated-teacher feedback model (D-COACH, ISER 2018).
//!
//! A privileged controller proposes `a_teacher`; the model turns the gap to
//! the agent's executed action into a decoupled correction
//! `h_d = sign(a_teacher_d - a_agent_d)` (optionally silent inside a dead
//! zone around the teacher's action), gives it with probability
//! `P_h = alpha * exp(-tau * t)` (t = control steps since teaching began), and
//! with probability `P_err` makes it wrong, as the authors coded it: every
//! dimension flips independently with `p = 1 - (1 - P_err)^(1/A)`, so that at
//! least one of the `A` dimensions is flipped with probability `P_err`.

use dcoach_hw::TeacherSignals;
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;

/// Most action dimensions the feedback model handles.
pub const MAX_DIMS: usize = 16;

/// Settings of the simulated feedback model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FeedbackSettings {
    /// `alpha` in `P_h = alpha * exp(-tau * t)`, in [0, 1].
    pub alpha: f64,
    /// `tau` in `P_h = alpha * exp(-tau * t)`, per control step, >= 0.
    pub tau: f64,
    /// Probability that a given correction has at least one wrong dimension, in [0, 1).
    pub p_err: f64,
    /// Per action dimension: the teacher leaves it alone while
    /// `|a_teacher - a_agent|` is at most this (action units); 0 = the
    /// paper's teacher, who corrects every difference.
    pub dead_zone: [f64; MAX_DIMS],
}

impl FeedbackSettings {
    /// The paper's Cart-Pole schedule: alpha 0.6, tau 3e-4, no errors.
    pub const CART_POLE: FeedbackSettings = FeedbackSettings {
        alpha: 0.6,
        tau: 3e-4,
        p_err: 0.0,
        dead_zone: [0.0; MAX_DIMS],
    };
    /// The paper's Car Racing schedule: alpha 0.6, tau 1.5e-5, no errors.
    pub const CAR_RACING: FeedbackSettings = FeedbackSettings {
        alpha: 0.6,
        tau: 1.5e-5,
        p_err: 0.0,
        dead_zone: [0.0; MAX_DIMS],
    };

    /// The refined settings' Car Racing teacher (`--settings refined`): the
    /// paper's schedule with a dead zone per dimension (steer, gas, brake),
    /// action units: 0.05 on the steering, 0.1 on the gas, which the
    /// teacher's gas gain makes follow the speed by 0.1 per m/s, none on the
    /// brake, so a light brake held against the teacher is corrected too.
    pub const CAR_RACING_REFINED: FeedbackSettings = FeedbackSettings {
        dead_zone: {
            let mut d = [0.0; MAX_DIMS];
            d[0] = 0.05;
            d[1] = 0.1;
            d
        },
        ..FeedbackSettings::CAR_RACING
    };

    /// Duckie Racing (the paper gives none; Car Racing's): alpha 0.6, tau 1.5e-5, no errors.
    pub const DUCKIE: FeedbackSettings = FeedbackSettings::CAR_RACING;

    /// Probability of feedback at global step `t`.
    pub fn feedback_probability(&self, t: u64) -> f64 {
        self.alpha * libm::exp(-self.tau * t as f64)
    }

    /// Per-dimension flip probability for `dims` action dimensions.
    pub fn flip_probability(&self, dims: usize) -> f64 {
        if self.p_err <= 0.0 || dims == 0 {
            0.0
        } else {
            1.0 - libm::pow(1.0 - self.p_err, 1.0 / dims as f64)
        }
    }
}

/// The simulated teacher's feedback model with its own seeded random stream.
#[derive(Debug, Clone)]
pub struct FeedbackModel {
    settings: FeedbackSettings,
    flip_p: f64,
    dims: usize,
    rng: Pcg64Mcg,
    /// Corrections given so far.
    pub given: u64,
    /// Corrections with at least one flipped dimension so far.
    pub wrong: u64,
}

impl FeedbackModel {
    /// A model for `dims` action dimensions (at most 16), seeded by `seed`.
    pub fn new(settings: FeedbackSettings, dims: usize, seed: u64) -> Self {
        assert!(dims <= MAX_DIMS, "at most 16 action dimensions");
        FeedbackModel {
            settings,
            flip_p: settings.flip_probability(dims),
            dims,
            rng: Pcg64Mcg::seed_from_u64(seed ^ 0x7EAC_4E55_F00D_0001),
            given: 0,
            wrong: 0,
        }
    }

    /// The settings in use.
    pub fn settings(&self) -> &FeedbackSettings {
        &self.settings
    }

    /// Decides the teacher's signals at global step `t` given the teacher's
    /// and the agent's action; writes decoupled signals (`2d` = larger,
    /// `2d + 1` = smaller) into `out.held`. Draws the same number of random
    /// numbers whatever the outcome, so runs stay aligned across settings.
    pub fn correct(&mut self, t: u64, teacher: &[f32], agent: &[f32], out: &mut TeacherSignals) {
        out.held = 0;
        let give = self.rng.random::<f64>() < self.settings.feedback_probability(t);
        let mut flipped = false;
        for d in 0..self.dims {
            let flip = self.rng.random::<f64>() < self.flip_p;
            if !give {
                continue;
            }
            let diff = teacher[d] - agent[d];
            let mut h: i8 = if (diff.abs() as f64) <= self.settings.dead_zone[d] {
                0
            } else if diff > 0.0 {
                1
            } else if diff < 0.0 {
                -1
            } else {
                0
            };
            if flip && h != 0 {
                h = -h;
                flipped = true;
            }
            if h != 0 {
                out.hold(TeacherSignals::decoupled(d as u8, h));
            }
        }
        if give && out.held != 0 {
            self.given += 1;
            if flipped {
                self.wrong += 1;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flip_probability_matches_the_authors_values() {
        let s = FeedbackSettings {
            p_err: 0.1,
            ..FeedbackSettings::CAR_RACING
        };
        assert!((s.flip_probability(3) - 0.0345).abs() < 1e-3);
        let s = FeedbackSettings { p_err: 0.2, ..s };
        assert!((s.flip_probability(3) - 0.0717).abs() < 1e-3);
        assert!((s.flip_probability(1) - 0.2).abs() < 1e-12);
    }

    #[test]
    fn feedback_rate_and_error_rate_follow_the_settings() {
        let s = FeedbackSettings {
            alpha: 0.6,
            tau: 0.0,
            p_err: 0.2,
            dead_zone: [0.0; MAX_DIMS],
        };
        let mut m = FeedbackModel::new(s, 3, 7);
        let mut sig = TeacherSignals::NONE;
        let n = 200_000;
        for t in 0..n {
            m.correct(t, &[1.0, 0.5, -0.5], &[0.0, 0.0, 0.0], &mut sig);
        }
        let rate = m.given as f64 / n as f64;
        let err = m.wrong as f64 / m.given as f64;
        assert!((rate - 0.6).abs() < 0.01, "rate {rate}");
        assert!((err - 0.2).abs() < 0.01, "err {err}");
    }

    #[test]
    fn correction_points_towards_the_teacher() {
        let mut m = FeedbackModel::new(
            FeedbackSettings {
                alpha: 1.0,
                tau: 0.0,
                p_err: 0.0,
                dead_zone: [0.0; MAX_DIMS],
            },
            2,
            1,
        );
        let mut sig = TeacherSignals::NONE;
        m.correct(0, &[0.5, -0.5], &[0.0, 0.0], &mut sig);
        assert!(sig.is_held(0) && !sig.is_held(1));
        assert!(sig.is_held(3) && !sig.is_held(2));
    }

    #[test]
    fn the_dead_zone_silences_small_differences_only() {
        let mut m = FeedbackModel::new(
            FeedbackSettings {
                alpha: 1.0,
                tau: 0.0,
                p_err: 0.0,
                dead_zone: [0.1; MAX_DIMS],
            },
            3,
            1,
        );
        let mut sig = TeacherSignals::NONE;
        m.correct(0, &[0.05, -0.3, 0.58], &[0.0, 0.0, 0.5], &mut sig);
        // 0.05 and 0.08 are inside the zone; -0.3 is outside (dimension 1 "smaller").
        assert_eq!(sig.held, 1u32 << TeacherSignals::decoupled(1, -1));
        assert_eq!(m.given, 1);
        m.correct(1, &[0.05, 0.0, 0.5], &[0.0, 0.0, 0.5], &mut sig);
        assert_eq!((sig.held, m.given), (0, 1));
        // Per dimension: no zone on the last one, so its 0.08 is corrected.
        let mut zones = [0.1; MAX_DIMS];
        zones[2] = 0.0;
        let mut m = FeedbackModel::new(
            FeedbackSettings {
                dead_zone: zones,
                ..*m.settings()
            },
            3,
            1,
        );
        m.correct(0, &[0.05, -0.3, 0.58], &[0.0, 0.0, 0.5], &mut sig);
        let want =
            (1u32 << TeacherSignals::decoupled(1, -1)) | (1u32 << TeacherSignals::decoupled(2, 1));
        assert_eq!(sig.held, want);
    }
}
