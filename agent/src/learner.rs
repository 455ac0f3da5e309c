//! Algorithm 1 of D-COACH: learning a policy from corrective feedback.

use crate::buffer::{Correction, CorrectionBuffer};
use crate::mapping::MAX_DIMS;
use crate::math::clamp;
use crate::nn::{Activations, Mlp, Scratch};
use crate::optim::{self, OptimizerConfig, OptimizerState};
use bytemuck::Zeroable;
use rand::SeedableRng;
use rand_pcg::Pcg64Mcg;
use serde::{Deserialize, Serialize};

/// Settings of Algorithm 1 (the paper's e, b, N, minimum replay size) and the
/// action bounds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LearnerConfig {
    /// Optimiser and learning rate.
    pub optimizer: OptimizerConfig,
    /// Error magnitude `e` in `y = a + e*h`.
    pub error_magnitude: f32,
    /// Mini-batch size `N` drawn from the buffer.
    pub batch_size: u16,
    /// Buffer update interval `b`: replay every `b` control steps.
    pub buffer_update_interval: u32,
    /// The buffer must hold at least this many pairs before any replay.
    pub min_replay: u16,
    /// Buffer capacity in use, pairs (the paper's `K`; 0 or more than the
    /// type's `K` = the type's `K`).
    pub buffer_capacity: u32,
    /// `false` gives the paper's "without buffer" ablation: only the
    /// single-pair update remains.
    pub use_buffer: bool,
    /// Lower action bound per dimension (labels and actions clipped to it).
    pub action_low: [f32; MAX_DIMS],
    /// Upper action bound per dimension.
    pub action_high: [f32; MAX_DIMS],
    /// Weight of the loss in Algorithm 1's immediate step on each new pair
    /// alone (1: the paper's; 0: no such step, the pair is learnt through the
    /// buffer's mini-batches only; with SGD, the step's size relative to `lr`).
    pub single_step: f32,
    /// Polyak averaging of the policy's weights: the average moves
    /// `1 / average_ticks` of the way to the weights on every control step
    /// (0: off). The policy acts while teaching; the average is what is
    /// scored, saved and deployed ([`Learner::deployed`]).
    pub average_ticks: u32,
    /// Control steps from the start before a correction's mirror twin joins
    /// the immediate step ([`Learner::learn_with_twin`]); before then the
    /// twin joins the buffer only and the pair's step has its full weight
    /// (0: from the first step; logs written before this field read as 0).
    #[serde(default)]
    pub twin_immediate_after: u32,
    /// How far below [`LearnerConfig::action_low`] a label may go, per
    /// dimension, in action units (0: labels clipped to the bounds, the
    /// paper's); the action itself stays within the bounds, so "less brake"
    /// on a light brake teaches the output to go below 0, not to rest on it
    /// (logs written before this field read as 0).
    #[serde(default)]
    pub label_low_slack: [f32; MAX_DIMS],
}

/// What one call to [`Learner::learn`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LearnReport {
    /// A correction was received (h != 0).
    pub corrected: bool,
    /// Gradient steps taken (0 to 3).
    pub updates: u8,
}

/// Counters over the learner's life.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct LearnerStats {
    /// Corrections received.
    pub corrections: u64,
    /// Single-pair updates.
    pub single_updates: u64,
    /// Mini-batch updates from the buffer.
    pub batch_updates: u64,
}

/// The D-COACH learner: policy network, optimiser state, correction buffer and
/// its own seeded random stream. Every array is sized by the type; nothing
/// allocates.
pub struct Learner<const S: usize, const H1: usize, const H2: usize, const A: usize, const K: usize>
{
    /// The policy `pi`.
    pub policy: Mlp<S, H1, H2, A>,
    /// The Polyak average of `pi`'s weights (equal to `pi` while
    /// `average_ticks` is 0).
    pub average: Mlp<S, H1, H2, A>,
    grad: Mlp<S, H1, H2, A>,
    pub(crate) adam_m: Mlp<S, H1, H2, A>,
    pub(crate) adam_v: Mlp<S, H1, H2, A>,
    pub(crate) opt_state: OptimizerState,
    act: Activations<S, H1, H2, A>,
    scratch: Scratch<H1, H2, A>,
    /// The correction buffer `B`.
    pub buffer: CorrectionBuffer<S, A, K>,
    pub(crate) rng: Pcg64Mcg,
    pub(crate) cfg: LearnerConfig,
    /// Counters.
    pub stats: LearnerStats,
}

impl<const S: usize, const H1: usize, const H2: usize, const A: usize, const K: usize>
    Learner<S, H1, H2, A, K>
{
    /// A learner with Glorot-uniform weights drawn from `seed`. Large presets
    /// should be placed with [`Learner::new_boxed`]-style helpers of the std
    /// runtime or in a `static`.
    pub fn new(cfg: LearnerConfig, seed: u64) -> Self {
        assert!(A <= MAX_DIMS, "at most MAX_DIMS action dimensions");
        let mut l = Learner {
            policy: Mlp::zeroed(),
            average: Mlp::zeroed(),
            grad: Mlp::zeroed(),
            adam_m: Mlp::zeroed(),
            adam_v: Mlp::zeroed(),
            opt_state: OptimizerState::default(),
            act: Activations::zeroed(),
            scratch: Scratch::zeroed(),
            buffer: CorrectionBuffer::new(),
            rng: Pcg64Mcg::seed_from_u64(0),
            cfg,
            stats: LearnerStats::default(),
        };
        l.reset(seed);
        l
    }

    /// Re-initialises weights, optimiser, buffer and random streams from `seed`.
    pub fn reset(&mut self, seed: u64) {
        let mut init = Pcg64Mcg::seed_from_u64(seed);
        self.policy.init(&mut init);
        self.average
            .params_mut()
            .copy_from_slice(self.policy.params());
        self.adam_m.zero();
        self.adam_v.zero();
        self.opt_state = OptimizerState::default();
        self.buffer.clear();
        self.buffer.set_capacity(self.cfg.buffer_capacity as usize);
        self.rng = Pcg64Mcg::seed_from_u64(seed ^ 0xB0FF_E85A_3917_0C4D);
        self.stats = LearnerStats::default();
    }

    /// The configuration.
    pub fn config(&self) -> &LearnerConfig {
        &self.cfg
    }

    /// Changes the configuration (e.g. the learning rate) without touching
    /// weights; a smaller buffer capacity keeps the newest pairs.
    pub fn set_config(&mut self, cfg: LearnerConfig) {
        if self.cfg.average_ticks == 0 && cfg.average_ticks > 0 {
            self.average
                .params_mut()
                .copy_from_slice(self.policy.params());
        }
        self.cfg = cfg;
        self.buffer.set_capacity(cfg.buffer_capacity as usize);
    }

    /// The policy to score, save and deploy: the weight average if
    /// `average_ticks` > 0, else `pi` itself.
    pub fn deployed(&self) -> &Mlp<S, H1, H2, A> {
        Self::pick_deployed(&self.cfg, &self.policy, &self.average)
    }

    /// The average if `cfg` averages, else the policy (borrows only these two).
    fn pick_deployed<'a>(
        cfg: &LearnerConfig,
        policy: &'a Mlp<S, H1, H2, A>,
        average: &'a Mlp<S, H1, H2, A>,
    ) -> &'a Mlp<S, H1, H2, A> {
        if cfg.average_ticks > 0 {
            average
        } else {
            policy
        }
    }

    /// `a = clip(pi(s))` per dimension to the action bounds.
    pub fn act(&mut self, s: &[f32; S], a: &mut [f32; A]) {
        self.policy.forward(s, &mut self.act);
        self.clip_output(a);
    }

    /// [`Learner::act`] through the [`Learner::deployed`] policy.
    pub fn act_deployed(&mut self, s: &[f32; S], a: &mut [f32; A]) {
        Self::pick_deployed(&self.cfg, &self.policy, &self.average).forward(s, &mut self.act);
        self.clip_output(a);
    }

    /// The last forward pass's output clipped to the action bounds.
    fn clip_output(&self, a: &mut [f32; A]) {
        for (d, ad) in a.iter_mut().enumerate() {
            *ad = clamp(
                self.act.y[d],
                self.cfg.action_low[d],
                self.cfg.action_high[d],
            );
        }
    }

    /// The label `y = clip(a + e*h)` per dimension, to the bounds widened
    /// below by [`LearnerConfig::label_low_slack`].
    pub fn label(&self, a: &[f32; A], h: &[f32; A]) -> [f32; A] {
        let e = self.cfg.error_magnitude;
        core::array::from_fn(|d| {
            clamp(
                a[d] + e * h[d],
                self.cfg.action_low[d] - self.cfg.label_low_slack[d],
                self.cfg.action_high[d],
            )
        })
    }

    /// One control step of Algorithm 1 at global step `t`: `s` is the state
    /// the executed action `a` was computed from, `h` the teacher's
    /// correction (all zero: none).
    pub fn learn(&mut self, t: u64, s: &[f32; S], a: &[f32; A], h: &[f32; A]) -> LearnReport {
        self.learn_with_twin(t, s, a, h, None)
    }

    /// [`Learner::learn`] with a mirror twin of the state: when `h` is a
    /// correction, `twin = (s', m)` adds the pair `(s', m ⊙ y)` too, e.g. the
    /// left–right mirrored view with the steering label negated (`m` holds
    /// ±1 per dimension; the action bounds must be symmetric where it is −1).
    /// The twin joins the immediate step and the buffer beside the pair; before
    /// step [`LearnerConfig::twin_immediate_after`] it joins the buffer only,
    /// pushed after this step's replay.
    pub fn learn_with_twin(
        &mut self,
        t: u64,
        s: &[f32; S],
        a: &[f32; A],
        h: &[f32; A],
        twin: Option<(&[f32; S], &[f32; A])>,
    ) -> LearnReport {
        let mut rep = LearnReport::default();
        let use_buffer = self.cfg.use_buffer;
        let min = (self.cfg.min_replay as usize).max(1);
        // A twin held back from the immediate step (early in the run).
        let mut late_twin = None;
        if h.iter().any(|v| *v != 0.0) {
            rep.corrected = true;
            self.stats.corrections += 1;
            let pair = Correction {
                state: *s,
                label: self.label(a, h),
            };
            let mut twin = twin.map(|(ts, m)| Correction {
                state: *ts,
                label: core::array::from_fn(|d| m[d] * pair.label[d]),
            });
            if t < self.cfg.twin_immediate_after as u64 {
                late_twin = twin.take();
            }
            if self.cfg.single_step > 0.0 {
                self.train_single(&pair, twin.as_ref());
                rep.updates += 1;
            }
            if use_buffer && self.buffer.len() >= min {
                self.train_batch();
                rep.updates += 1;
            }
            if use_buffer {
                self.buffer.push(pair);
                if let Some(tw) = twin {
                    self.buffer.push(tw);
                }
            }
        }
        let b = self.cfg.buffer_update_interval.max(1) as u64;
        if use_buffer && t.is_multiple_of(b) && self.buffer.len() >= min {
            self.train_batch();
            rep.updates += 1;
        }
        if self.cfg.average_ticks > 0 {
            let beta = 1.0 / self.cfg.average_ticks as f32;
            for (m, w) in self
                .average
                .params_mut()
                .iter_mut()
                .zip(self.policy.params())
            {
                *m += beta * (*w - *m);
            }
        }
        if let Some(tw) = late_twin.filter(|_| use_buffer) {
            self.buffer.push(tw);
        }
        rep
    }

    fn train_single(&mut self, pair: &Correction<S, A>, twin: Option<&Correction<S, A>>) {
        self.grad.zero();
        let n = 1 + twin.is_some() as usize;
        let scale = self.cfg.single_step / (n * A) as f32;
        self.accumulate(pair, scale);
        if let Some(tw) = twin {
            self.accumulate(tw, scale);
        }
        self.apply_grad();
        self.stats.single_updates += 1;
    }

    fn train_batch(&mut self) {
        let n = self.cfg.batch_size.max(1) as usize;
        self.grad.zero();
        let scale = 1.0 / (n * A) as f32;
        for _ in 0..n {
            let pair = match self.buffer.sample(&mut self.rng) {
                Some(p) => *p,
                None => return,
            };
            self.accumulate(&pair, scale);
        }
        self.apply_grad();
        self.stats.batch_updates += 1;
    }

    /// Adds the gradient of `scale * 0.5 * sum_d (pi(s)_d - y_d)^2` to `grad`.
    fn accumulate(&mut self, pair: &Correction<S, A>, scale: f32) {
        self.policy.forward(&pair.state, &mut self.act);
        let dy: [f32; A] = core::array::from_fn(|d| (self.act.y[d] - pair.label[d]) * scale);
        self.policy
            .backward(&self.act, &dy, &mut self.grad, &mut self.scratch);
    }

    fn apply_grad(&mut self) {
        optim::apply(
            &self.cfg.optimizer,
            &mut self.opt_state,
            self.policy.params_mut(),
            self.grad.params(),
            self.adam_m.params_mut(),
            self.adam_v.params_mut(),
        );
    }

    /// Mean of `0.5 * (pi(s) - y)^2` over the buffer's pairs (a diagnostic).
    pub fn buffer_loss(&mut self) -> f32 {
        let mut total = 0.0f32;
        let mut n = 0usize;
        let mut act = Activations::zeroed();
        for p in self.buffer.iter_oldest_first() {
            self.policy.forward(&p.state, &mut act);
            for d in 0..A {
                let e = act.y[d] - p.label[d];
                total += 0.5 * e * e;
            }
            n += A;
        }
        if n == 0 {
            0.0
        } else {
            total / n as f32
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::preset::cartpole;

    /// Steps a learner on a fixed stream, correcting every third step.
    fn step(l: &mut cartpole::Learner, t: u64) {
        let s = [(t as f32 * 0.37).sin(), 0.2, -0.1, (t as f32 * 0.11).cos()];
        let mut a = [0.0];
        l.act(&s, &mut a);
        let h = [if t.is_multiple_of(3) { 1.0 } else { 0.0 }];
        l.learn(t, &s, &a, &h);
    }

    #[test]
    fn a_twin_joins_the_buffer_with_its_label_mirrored_and_none_changes_nothing() {
        let mut l = cartpole::Learner::new(cartpole::config(), 5);
        let mut plain = cartpole::Learner::new(cartpole::config(), 5);
        let (s, tw) = ([0.3, -0.2, 0.1, 0.05], [-0.3, 0.2, -0.1, -0.05]);
        let a = [0.4];
        let rep = l.learn_with_twin(1, &s, &a, &[-1.0], Some((&tw, &[-1.0])));
        assert!(rep.corrected);
        let pairs: Vec<_> = l.buffer.iter_oldest_first().copied().collect();
        assert_eq!(pairs.len(), 2);
        assert_eq!((pairs[0].state, pairs[0].label), (s, [-0.6]));
        assert_eq!((pairs[1].state, pairs[1].label), (tw, [0.6]));
        // No twin: the same as `learn`, bit for bit.
        let mut other = cartpole::Learner::new(cartpole::config(), 5);
        for t in 0..200 {
            step(&mut plain, t);
            let s = [(t as f32 * 0.37).sin(), 0.2, -0.1, (t as f32 * 0.11).cos()];
            let mut a = [0.0];
            other.act(&s, &mut a);
            let h = [if t.is_multiple_of(3) { 1.0 } else { 0.0 }];
            other.learn_with_twin(t, &s, &a, &h, None);
        }
        assert_eq!(plain.policy.params(), other.policy.params());
        // The twin's immediate step pulls its own output towards its label.
        let mut before = [0.0];
        let mut fresh = cartpole::Learner::new(cartpole::config(), 9);
        fresh.act(&tw, &mut before);
        fresh.learn_with_twin(1, &s, &[0.0], &[1.0], Some((&tw, &[-1.0])));
        let mut after = [0.0];
        fresh.act(&tw, &mut after);
        assert!(after[0] < before[0], "{before:?} -> {after:?}");
    }

    #[test]
    fn the_label_slack_lets_labels_below_the_lower_bound_and_not_the_action() {
        let mut c = cartpole::config();
        c.label_low_slack[0] = 0.5;
        let mut l = cartpole::Learner::new(c, 5);
        let plain = cartpole::Learner::new(cartpole::config(), 5);
        let s = [0.3, -0.2, 0.1, 0.05];
        // e 1: a -0.8 asked lower labels -1.8, clipped to -1 - 0.5.
        assert_eq!(l.label(&[-0.8], &[-1.0]), [-1.5]);
        assert_eq!(plain.label(&[-0.8], &[-1.0]), [-1.0]);
        // Upper bound as before.
        assert_eq!(l.label(&[0.8], &[1.0]), [1.0]);
        // Corrected down on every step: the action never leaves the bounds,
        // and with labels below the bound it falls further than without.
        let mut plain = plain;
        let (mut a, mut b) = ([0.0], [0.0]);
        for t in 0..300 {
            l.act(&s, &mut a);
            plain.act(&s, &mut b);
            assert!((-1.0..=1.0).contains(&a[0]), "{a:?}");
            l.learn(t, &s, &a, &[-1.0]);
            plain.learn(t, &s, &b, &[-1.0]);
        }
        l.act(&s, &mut a);
        plain.act(&s, &mut b);
        assert!(a[0] < b[0] - 0.01, "slack {a:?}, none {b:?}");
        assert!(l.buffer.iter_oldest_first().all(|p| p.label[0] >= -1.5));
        assert!(l.buffer.iter_oldest_first().any(|p| p.label[0] < -1.0));
    }

    #[test]
    fn before_twin_immediate_after_a_twin_joins_the_buffer_only() {
        let mut c = cartpole::config();
        c.twin_immediate_after = 100;
        c.average_ticks = 10;
        let mut sched = cartpole::Learner::new(c, 5);
        // The same by hand: `learn`, then the twin pushed after the step.
        let mut by_hand = cartpole::Learner::new(c, 5);
        // Twins in the immediate step from the start.
        let mut always = cartpole::Learner::new(cartpole::config(), 5);
        always.cfg.average_ticks = 10;
        for t in 0..100u64 {
            let s = [(t as f32 * 0.37).sin(), 0.2, -0.1, (t as f32 * 0.11).cos()];
            let tw = [-s[0], -s[1], -s[2], -s[3]];
            let h = [if t.is_multiple_of(3) { 1.0 } else { 0.0 }];
            let mut a = [0.0];
            sched.act(&s, &mut a);
            let ra = sched.learn_with_twin(t, &s, &a, &h, Some((&tw, &[-1.0])));
            let rb = by_hand.learn(t, &s, &a, &h);
            if h[0] != 0.0 {
                let y = by_hand.label(&a, &h);
                by_hand.buffer.push(crate::buffer::Correction {
                    state: tw,
                    label: [-y[0]],
                });
            }
            assert_eq!(ra, rb);
            let mut a2 = [0.0];
            always.act(&s, &mut a2);
            always.learn_with_twin(t, &s, &a2, &h, Some((&tw, &[-1.0])));
        }
        assert_eq!(sched.policy.params(), by_hand.policy.params());
        assert_eq!(sched.deployed().params(), by_hand.deployed().params());
        assert_eq!(sched.buffer.len(), by_hand.buffer.len());
        assert_ne!(sched.policy.params(), always.policy.params());
        // A switch at step 50: the same until then, different after.
        let mut c50 = c;
        c50.twin_immediate_after = 50;
        let mut early = cartpole::Learner::new(c50, 5);
        let mut late = cartpole::Learner::new(c, 5);
        for t in 0..100u64 {
            let s = [(t as f32 * 0.37).sin(), 0.2, -0.1, (t as f32 * 0.11).cos()];
            let tw = [-s[0], -s[1], -s[2], -s[3]];
            let h = [if t.is_multiple_of(3) { 1.0 } else { 0.0 }];
            for l in [&mut early, &mut late] {
                let mut a = [0.0];
                l.act(&s, &mut a);
                l.learn_with_twin(t, &s, &a, &h, Some((&tw, &[-1.0])));
            }
            if t < 50 {
                assert_eq!(early.policy.params(), late.policy.params(), "step {t}");
            }
        }
        assert_ne!(early.policy.params(), late.policy.params());
        assert_eq!(late.policy.params(), sched.policy.params());
    }

    #[test]
    fn weight_average_follows_the_policy_by_one_over_n_per_step() {
        let mut c = cartpole::config();
        c.average_ticks = 4;
        let mut l = cartpole::Learner::new(c, 7);
        let mut expect = l.policy.params().to_vec();
        assert_eq!(
            l.average.params(),
            &expect[..],
            "starts at the initial weights"
        );
        for t in 0..300 {
            step(&mut l, t);
            for (m, w) in expect.iter_mut().zip(l.policy.params()) {
                *m += 0.25 * (*w - *m);
            }
        }
        assert_eq!(l.average.params(), &expect[..]);
        assert_ne!(
            l.average.params(),
            l.policy.params(),
            "the average lags the policy"
        );
        assert_eq!(l.deployed().params(), l.average.params());
    }

    #[test]
    fn without_averaging_the_policy_is_deployed_and_learning_is_unchanged() {
        let mut on = cartpole::config();
        on.average_ticks = 10;
        let mut a = cartpole::Learner::new(cartpole::config(), 3);
        let mut b = cartpole::Learner::new(on, 3);
        for t in 0..200 {
            step(&mut a, t);
            step(&mut b, t);
        }
        assert_eq!(
            a.policy.params(),
            b.policy.params(),
            "the average never feeds back"
        );
        assert_eq!(a.deployed().params(), a.policy.params());
        let s = [0.1, 0.0, 0.05, 0.0];
        let (mut x, mut y) = ([0.0], [0.0]);
        a.act(&s, &mut x);
        a.act_deployed(&s, &mut y);
        assert_eq!(x, y);
        b.act_deployed(&s, &mut y);
        assert_ne!(x, y, "the averaged policy acts differently");
    }
}
