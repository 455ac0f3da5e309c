//! The paper's presets: network shapes, buffer sizes and Algorithm 1 settings.

use crate::learner::LearnerConfig;
use crate::mapping::MAX_DIMS;
use crate::model::{ModelKind, Shape};
use crate::nn::Mlp;
use crate::optim::OptimizerConfig;

/// Continuous Cart-Pole: state (x m, x' m/s, theta rad, theta' rad/s) →
/// 64 tanh → 64 tanh → force fraction in [-1, 1] (force = 10 N * a).
pub mod cartpole {
    use super::*;

    /// State dimension.
    pub const S: usize = 4;
    /// First hidden width.
    pub const H1: usize = 64;
    /// Second hidden width.
    pub const H2: usize = 64;
    /// Action dimension.
    pub const A: usize = 1;
    /// Buffer capacity `K`.
    pub const K: usize = 200;

    /// The learner type of this preset.
    pub type Learner = crate::learner::Learner<S, H1, H2, A, K>;
    /// The policy network type of this preset.
    pub type Policy = Mlp<S, H1, H2, A>;

    /// The authors' final code: SGD lr 0.003, N 50, b 10, replay from 5, e 1.
    pub const fn config() -> LearnerConfig {
        let mut low = [0.0; MAX_DIMS];
        let mut high = [0.0; MAX_DIMS];
        low[0] = -1.0;
        high[0] = 1.0;
        LearnerConfig {
            optimizer: OptimizerConfig::sgd(0.003),
            error_magnitude: 1.0,
            batch_size: 50,
            buffer_update_interval: 10,
            min_replay: 5,
            buffer_capacity: 0,
            use_buffer: true,
            action_low: low,
            action_high: high,
            single_step: 1.0,
            average_ticks: 0,
            twin_immediate_after: 0,
            label_low_slack: [0.0; MAX_DIMS],
            heads: 1,
            turn_episodes: 0,
            batch_delay: 0,
        }
    }

    /// The policy's shape descriptor.
    pub fn shape() -> Shape {
        Shape::new(ModelKind::Policy, &Policy::SHAPE)
    }
}

/// Car Racing from pixels: frozen encoder (256-value latent) → 300 tanh →
/// 300 tanh → 3 tanh = (steer, gas, brake). The tanh outputs are clipped to
/// the bounds, as the authors did: steer [-1, 1], gas [0, 1], brake [0, 1]
/// (a negative gas or brake output means 0). Labels are clipped the same way.
pub mod car_racing {
    use super::*;

    /// Learner input: the encoder's latent.
    pub const S: usize = crate::encoder::LATENT;
    /// First hidden width.
    pub const H1: usize = 300;
    /// Second hidden width.
    pub const H2: usize = 300;
    /// Action dimension (steer, gas, brake).
    pub const A: usize = 3;
    /// Largest buffer capacity of the preset's types (the paper's 1000 and
    /// the refined 8000 are set at run time, `LearnerConfig::buffer_capacity`).
    pub const K: usize = REFINED_K as usize;
    /// The paper's buffer capacity.
    pub const PAPER_K: u32 = 1000;
    /// Lower action bounds.
    pub const ACTION_LOW: [f32; 3] = [-1.0, 0.0, 0.0];
    /// Upper action bounds.
    pub const ACTION_HIGH: [f32; 3] = [1.0, 1.0, 1.0];

    /// The head's tanh outputs clipped to the action bounds (steer, gas, brake).
    pub fn clip_action(y: &[f32; A]) -> [f32; A] {
        core::array::from_fn(|d| crate::math::clamp(y[d], ACTION_LOW[d], ACTION_HIGH[d]))
    }

    /// Heads beyond the first this preset's learner has room for
    /// ([`LearnerConfig::heads`] up to `1 + EXTRA_HEADS`; 2.7 MB each).
    pub const EXTRA_HEADS: usize = 2;
    /// The learner type of this preset for heads of `I` inputs ([`S`] or
    /// [`MOTION_S`]; box it on a thread with a large stack).
    pub type LearnerOf<const I: usize> = crate::learner::Learner<I, H1, H2, A, K, EXTRA_HEADS>;
    /// The learner type of this preset (box it on a thread with a large stack).
    pub type Learner = LearnerOf<S>;
    /// The policy head type of this preset.
    pub type Policy = Mlp<S, H1, H2, A>;
    /// Learner input with the view's motion: the latent, then its change over
    /// [`crate::motion::MOTION_FRAMES`] frames (`--motion`, in
    /// `--settings refined`).
    pub const MOTION_S: usize = crate::motion::MOTION_INPUT;
    /// The learner type of a head that also sees the view's motion.
    pub type MotionLearner = LearnerOf<MOTION_S>;
    /// A head that also sees the view's motion.
    pub type MotionPolicy = Mlp<MOTION_S, H1, H2, A>;
    /// The refined settings' heads see the view's motion beside its latent:
    /// the change of the latent over the last
    /// [`crate::motion::MOTION_FRAMES`] frames, so a drift towards the
    /// edge, a bend coming and the way back onto the road show over time,
    /// not in one frame.
    pub const REFINED_MOTION: bool = true;

    /// The authors' final code: SGD lr 0.003, N 100, b 10, replay from 20, e 1, K 1000.
    pub const fn config() -> LearnerConfig {
        let mut low = [0.0; MAX_DIMS];
        let mut high = [0.0; MAX_DIMS];
        let mut d = 0;
        while d < A {
            low[d] = ACTION_LOW[d];
            high[d] = ACTION_HIGH[d];
            d += 1;
        }
        LearnerConfig {
            optimizer: OptimizerConfig::sgd(0.003),
            error_magnitude: 1.0,
            batch_size: 100,
            buffer_update_interval: 10,
            min_replay: 20,
            buffer_capacity: PAPER_K,
            use_buffer: true,
            action_low: low,
            action_high: high,
            single_step: 1.0,
            average_ticks: 0,
            twin_immediate_after: 0,
            label_low_slack: [0.0; MAX_DIMS],
            heads: 1,
            turn_episodes: 0,
            batch_delay: 0,
        }
    }

    /// Error magnitude of the refined settings.
    pub const REFINED_E: f32 = 0.2;
    /// Buffer capacity of the refined settings, pairs.
    pub const REFINED_K: u32 = 8000;
    /// Adam learning rate of the refined settings.
    pub const REFINED_LR: f32 = 3e-5;
    /// Weight-average horizon of the refined settings, control steps.
    pub const REFINED_AVERAGE_TICKS: u32 = 2000;
    /// Control steps (6 simulated minutes at Car Racing's 20.5 Hz,
    /// `dcoach_sims::World::tick_rate_hz`; the desk run checks) before the refined settings'
    /// mirror twins join the immediate step: until then they join the buffer
    /// only, so the pair's step is not halved and cancelled on the steering
    /// while the car first learns to drive.
    pub const REFINED_TWIN_IMMEDIATE_AFTER: u32 = 7380;
    /// Heads of the refined settings: two learn the same corrections and
    /// the mean of both is deployed (`LearnerConfig::heads`); a run's few
    /// lost tracks are fewer when two heads vote.
    pub const REFINED_HEADS: u8 = 2;
    /// Episodes (tracks) each of the refined settings' heads drives in turn
    /// while teaching (`LearnerConfig::turn_episodes`): each is then
    /// corrected on the states it drives into, not only on the first's.
    pub const REFINED_TURN_EPISODES: u32 = 1;

    /// This project's refined settings (docs/results.md has the measurements):
    /// the paper's with e 0.2 instead of 1 (labels near the teacher's action,
    /// not at the bounds), heads that see the view's motion beside its
    /// latent ([`REFINED_MOTION`]: [`MotionLearner`], chosen by the desk run,
    /// not by this config), K 8000 instead of 1000 (each correction and its
    /// mirror twin, about eight tracks of corrections instead of two), Adam at [`REFINED_LR`] instead of SGD at
    /// 0.003, and the policy deployed as the average of its weights over
    /// [`REFINED_AVERAGE_TICKS`] steps (about 100 s), [`REFINED_HEADS`] heads
    /// learning the same corrections and taking turns at driving
    /// ([`REFINED_TURN_EPISODES`]), their mean deployed. The learner's data
    /// only: the desk run pairs it with the simulators' refined teacher
    /// (`dcoach_sims::car_racing::teacher::PursuitParams::refined`,
    /// `FeedbackSettings::CAR_RACING_REFINED`); the runs with these
    /// settings also teach each correction's left–right mirror
    /// (`rgb96_observer::PixelObserver::mirror`, `--mirror`), in the immediate step
    /// only after [`REFINED_TWIN_IMMEDIATE_AFTER`].
    pub const fn refined() -> LearnerConfig {
        let mut c = config();
        c.error_magnitude = REFINED_E;
        c.buffer_capacity = REFINED_K;
        c.optimizer = OptimizerConfig::adam(REFINED_LR);
        c.average_ticks = REFINED_AVERAGE_TICKS;
        c.twin_immediate_after = REFINED_TWIN_IMMEDIATE_AFTER;
        c.heads = REFINED_HEADS;
        c.turn_episodes = REFINED_TURN_EPISODES;
        c
    }

    /// The policy head's shape descriptor.
    pub fn shape() -> Shape {
        shape_of::<S>()
    }

    /// The shape descriptor of a head of input `I` ([`S`] or [`MOTION_S`]).
    pub fn shape_of<const I: usize>() -> Shape {
        Shape::new(ModelKind::Policy, &Mlp::<I, H1, H2, A>::SHAPE)
    }
}
