//! Algorithm 1 of D-COACH: learning a policy from corrective feedback.

use crate::buffer::{Correction, CorrectionBuffer};
use crate::mapping::MAX_DIMS;
use crate::math::clamp;
use crate::nn::{Activations, BatchWork, Mlp, BATCH_ROWS};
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
    /// Heads learning the same corrections, each from its own initial
    /// weights and mini-batch draws; the deployed policy is the mean of
    /// their outputs (0 or 1: one head, the paper's; at most
    /// [`Learner::MAX_HEADS`]; logs written before this field read as 0).
    #[serde(default)]
    pub heads: u8,
    /// With several heads, they take turns driving while teaching, this many
    /// episodes each, so each is corrected on the states it drives into
    /// ([`Learner::act_turn`]; 0: the first head always drives; logs written
    /// before this field read as 0).
    #[serde(default)]
    pub turn_episodes: u32,
    /// Control steps between drawing a tick's mini-batch steps and adding
    /// the change they make to the weights (0: taken at once, the paper's
    /// Algorithm 1 to the letter; D > 0: drawn at tick t from the state of
    /// tick t, taken off the control thread on those weights and added at
    /// tick t + D on top of the immediate steps made in between:
    /// [`Learner::learn_deferred`], `offload::Offload`; logs and checkpoints
    /// written before this field read as 0).
    #[serde(default)]
    pub batch_delay: u32,
}

/// The delay `--learner offload` takes unless told (`--batch-delay`), ticks:
/// one, so the worker has a whole control period for a job and the steps
/// stay as close to Algorithm 1 as a second core allows. Longer delays pile
/// up steps computed on the same stale weights; with Adam and small labels
/// (Car Racing's refined settings, D = 10) the teaching then never took off
/// (docs/results.md).
pub const DEFAULT_BATCH_DELAY: u32 = 1;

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

/// One more head of an ensemble ([`LearnerConfig::heads`]): its own weights,
/// weight average, Adam moments and mini-batch draws from the shared buffer.
pub struct Head<const S: usize, const H1: usize, const H2: usize, const A: usize> {
    /// The head's policy.
    pub policy: Mlp<S, H1, H2, A>,
    /// The Polyak average of its weights.
    pub average: Mlp<S, H1, H2, A>,
    pub(crate) adam_m: Mlp<S, H1, H2, A>,
    pub(crate) adam_v: Mlp<S, H1, H2, A>,
    pub(crate) opt_state: OptimizerState,
    pub(crate) rng: Pcg64Mcg,
}

/// Stack size for a thread that builds a large learner on its stack (Car
/// Racing's with room for three heads is about 17 MB, and an unoptimised
/// build copies it a few times on the way into its box), bytes.
pub const LEARNER_STACK: usize = 256 << 20;

/// Seed offset of extra head `j` (1, 2, ...): head `j` of seed `s` starts as
/// a one-head learner of seed `s + j * HEAD_SEED_STEP` would.
pub const HEAD_SEED_STEP: u64 = 1_000_003;

/// Mutable borrows of one head's training state.
struct HeadMut<'a, const S: usize, const H1: usize, const H2: usize, const A: usize> {
    policy: &'a mut Mlp<S, H1, H2, A>,
    average: &'a mut Mlp<S, H1, H2, A>,
    adam_m: &'a mut Mlp<S, H1, H2, A>,
    adam_v: &'a mut Mlp<S, H1, H2, A>,
    opt_state: &'a mut OptimizerState,
    rng: &'a mut Pcg64Mcg,
}

/// Scratch space the heads share: gradient, activations, a chunk of a
/// mini-batch and its labels.
struct Work<const S: usize, const H1: usize, const H2: usize, const A: usize> {
    grad: Mlp<S, H1, H2, A>,
    act: Activations<S, H1, H2, A>,
    batch: BatchWork<S, H1, H2, A>,
    label: [[f32; A]; BATCH_ROWS],
}

/// The D-COACH learner: policy network, optimiser state, correction buffer and
/// its own seeded random stream, and room for `X` more heads learning the
/// same corrections ([`LearnerConfig::heads`]). Every array is sized by the
/// type; nothing allocates.
pub struct Learner<
    const S: usize,
    const H1: usize,
    const H2: usize,
    const A: usize,
    const K: usize,
    const X: usize = 0,
> {
    /// The policy `pi`.
    pub policy: Mlp<S, H1, H2, A>,
    /// The Polyak average of `pi`'s weights (equal to `pi` while
    /// `average_ticks` is 0).
    pub average: Mlp<S, H1, H2, A>,
    pub(crate) adam_m: Mlp<S, H1, H2, A>,
    pub(crate) adam_v: Mlp<S, H1, H2, A>,
    pub(crate) opt_state: OptimizerState,
    work: Work<S, H1, H2, A>,
    /// The correction buffer `B`.
    pub buffer: CorrectionBuffer<S, A, K>,
    pub(crate) rng: Pcg64Mcg,
    pub(crate) cfg: LearnerConfig,
    /// Counters.
    pub stats: LearnerStats,
    /// The extra heads (those past `heads - 1` are kept but idle).
    pub extra: [Head<S, H1, H2, A>; X],
}

impl<
        const S: usize,
        const H1: usize,
        const H2: usize,
        const A: usize,
        const K: usize,
        const X: usize,
    > Learner<S, H1, H2, A, K, X>
{
    /// Most heads this type holds (`1 + X`).
    pub const MAX_HEADS: usize = 1 + X;

    /// A learner with Glorot-uniform weights drawn from `seed`. Large presets
    /// are built on a thread with a [`LEARNER_STACK`] stack and boxed, or
    /// placed in a `static`.
    pub fn new(cfg: LearnerConfig, seed: u64) -> Self {
        assert!(A <= MAX_DIMS, "at most MAX_DIMS action dimensions");
        let cfg = Self::fitted(cfg);
        let mut l = Learner {
            policy: Mlp::zeroed(),
            average: Mlp::zeroed(),
            adam_m: Mlp::zeroed(),
            adam_v: Mlp::zeroed(),
            opt_state: OptimizerState::default(),
            work: Work {
                grad: Mlp::zeroed(),
                act: Activations::zeroed(),
                batch: BatchWork::zeroed(),
                label: [[0.0; A]; BATCH_ROWS],
            },
            buffer: CorrectionBuffer::new(),
            rng: Pcg64Mcg::seed_from_u64(0),
            cfg,
            stats: LearnerStats::default(),
            extra: core::array::from_fn(|_| Head {
                policy: Mlp::zeroed(),
                average: Mlp::zeroed(),
                adam_m: Mlp::zeroed(),
                adam_v: Mlp::zeroed(),
                opt_state: OptimizerState::default(),
                rng: Pcg64Mcg::seed_from_u64(0),
            }),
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
        self.rng = Pcg64Mcg::seed_from_u64(seed ^ RNG_SALT);
        self.stats = LearnerStats::default();
        for (j, h) in self.extra.iter_mut().enumerate() {
            let hs = seed.wrapping_add((j as u64 + 1).wrapping_mul(HEAD_SEED_STEP));
            h.policy.init(&mut Pcg64Mcg::seed_from_u64(hs));
            h.average.params_mut().copy_from_slice(h.policy.params());
            h.adam_m.zero();
            h.adam_v.zero();
            h.opt_state = OptimizerState::default();
            h.rng = Pcg64Mcg::seed_from_u64(hs ^ RNG_SALT);
        }
    }

    /// `cfg` with its head count within 1..=[`Self::MAX_HEADS`], so that the
    /// config a checkpoint records says how many heads it holds (every
    /// config the learner takes passes through here).
    pub(crate) fn fitted(mut cfg: LearnerConfig) -> LearnerConfig {
        cfg.heads = (cfg.heads as usize).clamp(1, Self::MAX_HEADS) as u8;
        cfg
    }

    /// Heads in use: `cfg.heads`, within 1..=[`Self::MAX_HEADS`] ([`Self::fitted`]).
    pub fn heads(&self) -> usize {
        self.cfg.heads as usize
    }

    /// The deployed network of every head in use, the learner's own first;
    /// the deployed policy is the mean of their outputs.
    pub fn deployed_heads(&self) -> impl Iterator<Item = &Mlp<S, H1, H2, A>> {
        Self::deployed_in(&self.cfg, &self.policy, &self.average, self.extra_in_use())
    }

    /// The policy `pi` of every head in use, the learner's own first.
    pub fn policies(&self) -> impl Iterator<Item = &Mlp<S, H1, H2, A>> {
        core::iter::once(&self.policy).chain(self.extra_in_use().iter().map(|h| &h.policy))
    }

    /// The extra heads in use.
    fn extra_in_use(&self) -> &[Head<S, H1, H2, A>] {
        &self.extra[..self.heads() - 1]
    }

    /// The deployed networks of the learner's own head (`policy`, `average`)
    /// and of `extra` (borrows only these).
    fn deployed_in<'a>(
        cfg: &'a LearnerConfig,
        policy: &'a Mlp<S, H1, H2, A>,
        average: &'a Mlp<S, H1, H2, A>,
        extra: &'a [Head<S, H1, H2, A>],
    ) -> impl Iterator<Item = &'a Mlp<S, H1, H2, A>> {
        core::iter::once(Self::pick_deployed(cfg, policy, average)).chain(
            extra
                .iter()
                .map(move |h| Self::pick_deployed(cfg, &h.policy, &h.average)),
        )
    }

    /// Runs `f` on each head in use, the learner's own first, with the
    /// shared scratch space, buffer and config.
    fn each_head(
        &mut self,
        mut f: impl FnMut(
            &mut Work<S, H1, H2, A>,
            HeadMut<'_, S, H1, H2, A>,
            &CorrectionBuffer<S, A, K>,
            &LearnerConfig,
        ),
    ) {
        let n = self.heads() - 1;
        // The same fields of the learner (its own head) and of an extra head.
        macro_rules! head_mut {
            ($h:expr) => {
                HeadMut {
                    policy: &mut $h.policy,
                    average: &mut $h.average,
                    adam_m: &mut $h.adam_m,
                    adam_v: &mut $h.adam_v,
                    opt_state: &mut $h.opt_state,
                    rng: &mut $h.rng,
                }
            };
        }
        f(&mut self.work, head_mut!(self), &self.buffer, &self.cfg);
        for h in self.extra[..n].iter_mut() {
            f(&mut self.work, head_mut!(h), &self.buffer, &self.cfg);
        }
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
            for h in self.extra.iter_mut() {
                h.average.params_mut().copy_from_slice(h.policy.params());
            }
        }
        self.cfg = Self::fitted(cfg);
        self.buffer.set_capacity(cfg.buffer_capacity as usize);
    }

    /// Copies `other`'s settings and every head's policy and weight average
    /// into this learner (not the buffer, optimiser state, counters or random
    /// streams): a snapshot of the policy to score apart from the run.
    pub fn copy_policies_from(&mut self, other: &Self) {
        self.cfg = other.cfg;
        self.policy
            .params_mut()
            .copy_from_slice(other.policy.params());
        self.average
            .params_mut()
            .copy_from_slice(other.average.params());
        for (h, o) in self.extra.iter_mut().zip(&other.extra) {
            h.policy.params_mut().copy_from_slice(o.policy.params());
            h.average.params_mut().copy_from_slice(o.average.params());
        }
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

    /// `a = clip(pi(s))` per dimension to the action bounds (the learner's
    /// own head, which drives while teaching unless the heads take turns:
    /// [`Learner::act_turn`]).
    pub fn act(&mut self, s: &[f32; S], a: &mut [f32; A]) {
        self.act_head(0, s, a);
    }

    /// The head that drives in episode `episode` (counted from 0 over the
    /// whole teaching, [`LearnerConfig::turn_episodes`]): 0, the learner's
    /// own, unless the heads take turns.
    pub fn driver(&self, episode: u64) -> usize {
        match self.cfg.turn_episodes {
            0 => 0,
            n => ((episode / n as u64) % self.heads() as u64) as usize,
        }
    }

    /// The action that drives in episode `episode`: [`Learner::act`] through
    /// [`Learner::driver`]`(episode)`'s policy.
    pub fn act_turn(&mut self, episode: u64, s: &[f32; S], a: &mut [f32; A]) {
        self.act_head(self.driver(episode), s, a);
    }

    /// [`Learner::act`] through head `j`'s policy (0: the learner's own; past
    /// the heads in use: the last in use).
    pub fn act_head(&mut self, j: usize, s: &[f32; S], a: &mut [f32; A]) {
        let j = j.min(self.heads() - 1);
        let net = if j == 0 {
            &self.policy
        } else {
            &self.extra[j - 1].policy
        };
        net.forward(s, &mut self.work.act);
        let y = self.work.act.y;
        self.clip_output(&y, a);
    }

    /// The mean of every head's policy output (not their averages), clipped
    /// (one head: [`Learner::act`]'s action).
    pub fn act_mean(&mut self, s: &[f32; S], a: &mut [f32; A]) {
        let n = self.heads();
        let extra = self.extra[..n - 1].iter().map(|h| &h.policy);
        let nets = core::iter::once(&self.policy).chain(extra);
        let y = mean_output(nets, n, s, &mut self.work.act);
        self.clip_output(&y, a);
    }

    /// [`Learner::act`] through the deployed policy: the mean of the
    /// [`Learner::deployed_heads`]' outputs, clipped.
    pub fn act_deployed(&mut self, s: &[f32; S], a: &mut [f32; A]) {
        let n = self.heads();
        let extra = &self.extra[..n - 1];
        let nets = Self::deployed_in(&self.cfg, &self.policy, &self.average, extra);
        let y = mean_output(nets, n, s, &mut self.work.act);
        self.clip_output(&y, a);
    }

    /// `y` clipped to the action bounds.
    fn clip_output(&self, y: &[f32; A], a: &mut [f32; A]) {
        for (d, ad) in a.iter_mut().enumerate() {
            *ad = clamp(y[d], self.cfg.action_low[d], self.cfg.action_high[d]);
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
        self.learn_into(t, s, a, h, twin, None)
    }

    /// [`Learner::learn_with_twin`] with the tick's mini-batch steps drawn
    /// into `job` instead of taken ([`LearnerConfig::batch_delay`]): the
    /// immediate step is taken here; each mini-batch step due draws its
    /// pairs from the buffer as it stands at that point of the step, and
    /// `job` keeps the weights and optimiser moments they are to be taken on
    /// (`job.steps` 0: none due); the optimiser's step count moves on by the
    /// job's steps at once. [`BatchJob::compute`] takes them,
    /// [`Learner::apply_change`] adds the change.
    pub fn learn_deferred(
        &mut self,
        t: u64,
        s: &[f32; S],
        a: &[f32; A],
        h: &[f32; A],
        twin: Option<(&[f32; S], &[f32; A])>,
        job: &mut BatchJob<S, H1, H2, A, X>,
    ) -> LearnReport {
        job.steps = 0;
        let rep = self.learn_into(t, s, a, h, twin, Some(&mut *job));
        if job.steps > 0 {
            job.tick = t;
            job.computed = false;
            job.heads = self.heads() as u8;
            let steps = job.steps;
            let mut j = 0;
            self.each_head(|_, h, _, cfg| {
                let jh = job.head_mut(j);
                j += 1;
                jh.change.params_mut().copy_from_slice(h.policy.params());
                jh.state = *h.opt_state;
                if cfg.optimizer.kind == crate::optim::OptimizerKind::Adam {
                    jh.adam_m.params_mut().copy_from_slice(h.adam_m.params());
                    jh.adam_v.params_mut().copy_from_slice(h.adam_v.params());
                }
                // The job's steps count from here on: later steps' bias
                // corrections see them, as they would inline.
                for _ in 0..steps {
                    h.opt_state.advance(&cfg.optimizer);
                }
            });
        }
        rep
    }

    /// Adds a computed [`BatchJob`]'s change to the weights (and, with Adam,
    /// the moments) of each head it holds (a job not computed adds nothing).
    pub fn apply_change(&mut self, job: &BatchJob<S, H1, H2, A, X>) {
        if !job.computed {
            return;
        }
        let n = (job.heads as usize).min(self.heads());
        let mut j = 0;
        self.each_head(|_, h, _, cfg| {
            if j >= n {
                return;
            }
            let jh = job.head(j);
            j += 1;
            let add = |w: &mut Mlp<S, H1, H2, A>, d: &Mlp<S, H1, H2, A>| {
                for (w, d) in w.params_mut().iter_mut().zip(d.params()) {
                    *w += *d;
                }
            };
            add(h.policy, &jh.change);
            if cfg.optimizer.kind == crate::optim::OptimizerKind::Adam {
                add(h.adam_m, &jh.adam_m);
                add(h.adam_v, &jh.adam_v);
            }
        });
    }

    /// Draws one mini-batch step of every head into `job` (the pairs each
    /// head would train on now).
    fn draw_batch(&mut self, job: &mut BatchJob<S, H1, H2, A, X>) {
        let n = self.cfg.batch_size.max(1) as usize;
        assert!(
            n <= BATCH_ROWS,
            "a deferred mini-batch holds at most BATCH_ROWS pairs"
        );
        let k = job.steps as usize;
        job.steps += 1;
        job.rows = n as u16;
        let mut j = 0;
        self.each_head(|_, h, buffer, _| {
            let jh = job.head_mut(j);
            j += 1;
            for r in k * n..(k + 1) * n {
                // The buffer is not empty when a step is due.
                if let Some(p) = buffer.sample(&mut *h.rng) {
                    jh.x[r] = p.state;
                    jh.y[r] = p.label;
                }
            }
        });
        self.stats.batch_updates += 1;
    }

    fn learn_into(
        &mut self,
        t: u64,
        s: &[f32; S],
        a: &[f32; A],
        h: &[f32; A],
        twin: Option<(&[f32; S], &[f32; A])>,
        mut job: Option<&mut BatchJob<S, H1, H2, A, X>>,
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
                self.each_head(|w, h, _, cfg| train_single(w, h, cfg, &pair, twin.as_ref()));
                self.stats.single_updates += 1;
                rep.updates += 1;
            }
            if use_buffer && self.buffer.len() >= min {
                self.batch_step(job.as_deref_mut());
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
            self.batch_step(job);
            rep.updates += 1;
        }
        if self.cfg.average_ticks > 0 {
            let beta = 1.0 / self.cfg.average_ticks as f32;
            self.each_head(|_, h, _, _| {
                for (m, w) in h.average.params_mut().iter_mut().zip(h.policy.params()) {
                    *m += beta * (*w - *m);
                }
            });
        }
        if let Some(tw) = late_twin.filter(|_| use_buffer) {
            self.buffer.push(tw);
        }
        rep
    }

    /// Adds the pair `(s, y)` to the correction buffer only (no step), e.g. a
    /// view shifted sideways with its steering label moved towards the road.
    pub fn remember(&mut self, s: &[f32; S], y: &[f32; A]) {
        if self.cfg.use_buffer {
            self.buffer.push(Correction {
                state: *s,
                label: *y,
            });
        }
    }

    /// A mini-batch step of every head: taken now, or drawn into `job`.
    fn batch_step(&mut self, job: Option<&mut BatchJob<S, H1, H2, A, X>>) {
        match job {
            Some(j) => self.draw_batch(j),
            None => self.train_batch(),
        }
    }

    /// One mini-batch step of every head, each drawing its own batch.
    fn train_batch(&mut self) {
        self.each_head(|w, h, buffer, cfg| train_batch(w, h, cfg, buffer));
        self.stats.batch_updates += 1;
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

/// The mean of the `n` networks' outputs for `s`.
fn mean_output<'a, const S: usize, const H1: usize, const H2: usize, const A: usize>(
    nets: impl Iterator<Item = &'a Mlp<S, H1, H2, A>>,
    n: usize,
    s: &[f32; S],
    act: &mut Activations<S, H1, H2, A>,
) -> [f32; A] {
    let mut y = [0.0f32; A];
    for net in nets {
        net.forward(s, act);
        for (yd, o) in y.iter_mut().zip(act.y) {
            *yd += o;
        }
    }
    y.map(|v| v / n as f32)
}

/// Salt of the mini-batch sampler's seed.
const RNG_SALT: u64 = 0xB0FF_E85A_3917_0C4D;

/// Algorithm 1's immediate step of head `h` on a new pair (and its twin).
fn train_single<const S: usize, const H1: usize, const H2: usize, const A: usize>(
    w: &mut Work<S, H1, H2, A>,
    mut h: HeadMut<'_, S, H1, H2, A>,
    cfg: &LearnerConfig,
    pair: &Correction<S, A>,
    twin: Option<&Correction<S, A>>,
) {
    h.policy.prepare_backward(&mut w.batch);
    let mut rows = 0;
    for p in core::iter::once(pair).chain(twin) {
        w.batch.x[rows] = p.state;
        w.label[rows] = p.label;
        rows += 1;
    }
    let scale = cfg.single_step / (rows * A) as f32;
    accumulate(w, h.policy, rows, scale, true);
    apply_grad(w, &mut h, cfg);
}

/// One step of head `h` on a mini-batch of `N` pairs it draws from `buffer`
/// (in chunks of up to [`BATCH_ROWS`], the same gradient bit for bit).
fn train_batch<const S: usize, const H1: usize, const H2: usize, const A: usize, const K: usize>(
    w: &mut Work<S, H1, H2, A>,
    h: HeadMut<'_, S, H1, H2, A>,
    cfg: &LearnerConfig,
    buffer: &CorrectionBuffer<S, A, K>,
) {
    if buffer.is_empty() {
        return;
    }
    let rng = &mut *h.rng;
    mini_batch_step(
        w,
        h.policy,
        h.adam_m,
        h.adam_v,
        h.opt_state,
        cfg,
        |w, _, rows| {
            for r in 0..rows {
                // Not empty (above): a pair every draw.
                if let Some(pair) = buffer.sample(rng) {
                    w.batch.x[r] = pair.state;
                    w.label[r] = pair.label;
                }
            }
        },
    );
}

/// One optimiser step of `policy` on a mini-batch of `N` pairs
/// (`cfg.batch_size`), in chunks of up to [`BATCH_ROWS`]: `fill(w, from,
/// rows)` puts pairs `from..from + rows` into `w.batch.x` / `w.label`. The
/// same gradient bit for bit whatever the chunks; the immediate step's
/// mini-batch and a deferred job's both come here.
fn mini_batch_step<const S: usize, const H1: usize, const H2: usize, const A: usize>(
    w: &mut Work<S, H1, H2, A>,
    policy: &mut Mlp<S, H1, H2, A>,
    adam_m: &mut Mlp<S, H1, H2, A>,
    adam_v: &mut Mlp<S, H1, H2, A>,
    state: &mut OptimizerState,
    cfg: &LearnerConfig,
    mut fill: impl FnMut(&mut Work<S, H1, H2, A>, usize, usize),
) {
    let n = cfg.batch_size.max(1) as usize;
    policy.prepare_backward(&mut w.batch);
    let scale = 1.0 / (n * A) as f32;
    let mut done = 0;
    while done < n {
        let rows = BATCH_ROWS.min(n - done);
        fill(w, done, rows);
        accumulate(w, policy, rows, scale, done == 0);
        done += rows;
    }
    optim::apply(
        &cfg.optimizer,
        state,
        policy.params_mut(),
        w.grad.params(),
        adam_m.params_mut(),
        adam_v.params_mut(),
    );
}

/// Adds the gradient of `scale * 0.5 * sum_d (pi(s)_d - y_d)^2` over the
/// first `rows` pairs of `w.batch.x` / `w.label` to `w.grad` (with `fresh`,
/// `w.grad` starts from zero).
fn accumulate<const S: usize, const H1: usize, const H2: usize, const A: usize>(
    w: &mut Work<S, H1, H2, A>,
    policy: &Mlp<S, H1, H2, A>,
    rows: usize,
    scale: f32,
    fresh: bool,
) {
    policy.forward_rows(rows, &mut w.batch);
    for r in 0..rows {
        for d in 0..A {
            w.batch.dy[r][d] = (w.batch.y[r][d] - w.label[r][d]) * scale;
        }
    }
    policy.backward_rows(rows, &mut w.batch, &mut w.grad, fresh);
}

/// The optimiser's step of head `h` along `w.grad`.
fn apply_grad<const S: usize, const H1: usize, const H2: usize, const A: usize>(
    w: &Work<S, H1, H2, A>,
    h: &mut HeadMut<'_, S, H1, H2, A>,
    cfg: &LearnerConfig,
) {
    optim::apply(
        &cfg.optimizer,
        h.opt_state,
        h.policy.params_mut(),
        w.grad.params(),
        h.adam_m.params_mut(),
        h.adam_v.params_mut(),
    );
}

/// Pairs a [`BatchJob`] holds per head: two mini-batches of up to
/// [`BATCH_ROWS`] (a correction's step and the periodic one can fall on the
/// same tick).
pub const JOB_ROWS: usize = 2 * BATCH_ROWS;

/// One head's part of a [`BatchJob`].
#[derive(Clone, Copy)]
pub struct JobHead<const S: usize, const H1: usize, const H2: usize, const A: usize> {
    /// The head's weights when the job was drawn; once computed, the
    /// change its steps make to them.
    pub change: Mlp<S, H1, H2, A>,
    /// Adam's first moments when drawn; once computed, their change (zero
    /// with SGD).
    pub adam_m: Mlp<S, H1, H2, A>,
    /// Adam's second moments when drawn; once computed, their change.
    pub adam_v: Mlp<S, H1, H2, A>,
    /// The head's optimiser state when drawn (before the job's steps).
    pub state: OptimizerState,
    x: [[f32; S]; JOB_ROWS],
    y: [[f32; A]; JOB_ROWS],
}

/// One tick's mini-batch steps ([`LearnerConfig::batch_delay`]): drawn on
/// the control thread by [`Learner::learn_deferred`] with the weights and
/// optimiser moments of that tick, taken anywhere by [`BatchJob::compute`],
/// and added by [`Learner::apply_change`]. Sized by the type (about
/// `(1 + X) * (12 * PARAMS + JOB_ROWS * 4 * (S + A))` bytes): allocate it
/// once, at start-up ([`BatchJob::boxed`]).
#[derive(Clone, Copy)]
pub struct BatchJob<
    const S: usize,
    const H1: usize,
    const H2: usize,
    const A: usize,
    const X: usize,
> {
    /// The control step that drew it; its change is added at
    /// `tick + batch_delay`.
    pub tick: u64,
    /// Mini-batch steps it holds (0 to 2).
    pub steps: u8,
    /// Heads it holds.
    pub heads: u8,
    /// Pairs per mini-batch, `N`.
    pub rows: u16,
    /// The steps are taken: each head's `change`, `adam_m` and `adam_v`
    /// hold changes.
    pub computed: bool,
    /// The learner's own head.
    pub first: JobHead<S, H1, H2, A>,
    /// The extra heads (those past `heads - 1` unused).
    pub extra: [JobHead<S, H1, H2, A>; X],
}

// SAFETY: every field is an integer, a bool, an f32 array, an
// `OptimizerState` (an integer and two f32) or an `Mlp` (itself
// `Zeroable`), for which all-zero bytes are a valid value.
unsafe impl<const S: usize, const H1: usize, const H2: usize, const A: usize> Zeroable
    for JobHead<S, H1, H2, A>
{
}
// SAFETY: as above; `computed: false` is the zero bool.
unsafe impl<const S: usize, const H1: usize, const H2: usize, const A: usize, const X: usize>
    Zeroable for BatchJob<S, H1, H2, A, X>
{
}

/// Scratch space of [`BatchJob::compute`]: the weights and moments the
/// steps move, and the products' buffers. Allocate it once
/// ([`JobScratch::boxed`]); it carries nothing from job to job.
pub struct JobScratch<const S: usize, const H1: usize, const H2: usize, const A: usize> {
    work: Work<S, H1, H2, A>,
    next: Mlp<S, H1, H2, A>,
    next_m: Mlp<S, H1, H2, A>,
    next_v: Mlp<S, H1, H2, A>,
}

// SAFETY: every field is zeroable (Work holds `Mlp`s, activations and f32 arrays).
unsafe impl<const S: usize, const H1: usize, const H2: usize, const A: usize> Zeroable
    for JobScratch<S, H1, H2, A>
{
}

/// A zero `T` on the heap, never on the stack (jobs are megabytes).
#[cfg(feature = "std")]
fn zeroed_box<T: Zeroable>() -> std::boxed::Box<T> {
    // SAFETY: all-zero bytes are a valid `T` (`Zeroable`).
    unsafe { std::boxed::Box::<T>::new_zeroed().assume_init() }
}

#[cfg(feature = "std")]
impl<const S: usize, const H1: usize, const H2: usize, const A: usize, const X: usize>
    BatchJob<S, H1, H2, A, X>
{
    /// An empty job on the heap, without passing through the stack.
    pub fn boxed() -> std::boxed::Box<Self> {
        zeroed_box()
    }
}

#[cfg(feature = "std")]
impl<const S: usize, const H1: usize, const H2: usize, const A: usize> JobScratch<S, H1, H2, A> {
    /// Scratch space on the heap, every page written.
    pub fn boxed() -> std::boxed::Box<Self> {
        let mut b: std::boxed::Box<Self> = zeroed_box();
        b.next.zero();
        b.next_m.zero();
        b.next_v.zero();
        b
    }
}

impl<const S: usize, const H1: usize, const H2: usize, const A: usize, const X: usize>
    BatchJob<S, H1, H2, A, X>
{
    /// Writes zeros over the whole job (so a fresh allocation's pages are
    /// touched at start-up, not inside a tick).
    pub fn clear(&mut self) {
        self.tick = 0;
        self.steps = 0;
        self.heads = 0;
        self.rows = 0;
        self.computed = false;
        for h in core::iter::once(&mut self.first).chain(self.extra.iter_mut()) {
            h.change.zero();
            h.adam_m.zero();
            h.adam_v.zero();
            h.state = OptimizerState::default();
            h.x.fill([0.0; S]);
            h.y.fill([0.0; A]);
        }
    }

    /// Head `j`'s part (0: the learner's own).
    pub fn head(&self, j: usize) -> &JobHead<S, H1, H2, A> {
        if j == 0 {
            &self.first
        } else {
            &self.extra[j - 1]
        }
    }

    /// Head `j`'s part, mutable.
    pub fn head_mut(&mut self, j: usize) -> &mut JobHead<S, H1, H2, A> {
        if j == 0 {
            &mut self.first
        } else {
            &mut self.extra[j - 1]
        }
    }

    /// Takes the job's steps, one after another, on the weights and
    /// optimiser moments it was drawn with, and leaves in each head's
    /// `change`, `adam_m` and `adam_v` the difference they make (each step
    /// exactly as an immediate mini-batch step takes it: the same chunks,
    /// kernels and optimiser).
    pub fn compute(&mut self, cfg: &LearnerConfig, scratch: &mut JobScratch<S, H1, H2, A>) {
        if self.computed {
            return;
        }
        let n = self.rows.max(1) as usize;
        // The job's N, whatever `cfg` says now.
        let mut cfg = *cfg;
        cfg.batch_size = n as u16;
        let adam = cfg.optimizer.kind == crate::optim::OptimizerKind::Adam;
        let JobScratch {
            work,
            next,
            next_m,
            next_v,
        } = scratch;
        let steps = self.steps as usize;
        for j in 0..self.heads as usize {
            let jh = self.head_mut(j);
            next.params_mut().copy_from_slice(jh.change.params());
            if adam {
                next_m.params_mut().copy_from_slice(jh.adam_m.params());
                next_v.params_mut().copy_from_slice(jh.adam_v.params());
            }
            let mut state = jh.state;
            for k in 0..steps {
                let (x, y) = (&jh.x, &jh.y);
                mini_batch_step(
                    work,
                    next,
                    next_m,
                    next_v,
                    &mut state,
                    &cfg,
                    |w, from, rows| {
                        let at = k * n + from;
                        w.batch.x[..rows].copy_from_slice(&x[at..at + rows]);
                        w.label[..rows].copy_from_slice(&y[at..at + rows]);
                    },
                );
            }
            let diff = |out: &mut Mlp<S, H1, H2, A>, moved: &Mlp<S, H1, H2, A>| {
                for (c, w) in out.params_mut().iter_mut().zip(moved.params()) {
                    *c = *w - *c;
                }
            };
            diff(&mut jh.change, next);
            if adam {
                diff(&mut jh.adam_m, next_m);
                diff(&mut jh.adam_v, next_v);
            }
        }
        self.computed = true;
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
    fn a_remembered_pair_joins_the_buffer_and_moves_no_weight() {
        let mut l = cartpole::Learner::new(cartpole::config(), 5);
        let w0 = l.policy.params().to_vec();
        l.remember(&[0.3, -0.2, 0.1, 0.05], &[0.7]);
        assert_eq!(l.policy.params(), &w0[..]);
        let pairs: Vec<_> = l.buffer.iter_oldest_first().copied().collect();
        assert_eq!(pairs.len(), 1);
        assert_eq!(
            (pairs[0].state, pairs[0].label),
            ([0.3, -0.2, 0.1, 0.05], [0.7])
        );
        // Without a buffer (the paper's ablation) nothing is kept.
        let mut c = cartpole::config();
        c.use_buffer = false;
        let mut nb = cartpole::Learner::new(c, 5);
        nb.remember(&[0.0; 4], &[0.1]);
        assert_eq!(nb.buffer.iter_oldest_first().count(), 0);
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
    fn the_heads_take_turns_driving_when_asked() {
        type Three = super::Learner<4, 64, 64, 1, 200, 2>;
        let mut c = cartpole::config();
        c.heads = 2;
        c.turn_episodes = 3;
        let mut l = Box::new(Three::new(c, 5));
        // Episodes 0..12, three each.
        let drivers: [usize; 12] = core::array::from_fn(|e| l.driver(e as u64));
        assert_eq!(
            drivers,
            [0, 0, 0, 1, 1, 1, 0, 0, 0, 1, 1, 1],
            "two of three slots"
        );
        let s = [0.1, -0.3, 0.05, 0.2];
        let (mut x, mut y0, mut y1) = ([0.0], [0.0], [0.0]);
        l.act_head(0, &s, &mut y0);
        l.act_head(1, &s, &mut y1);
        assert_ne!(y0, y1);
        l.act(&s, &mut x);
        assert_eq!(x, y0, "act: the first head");
        l.act_turn(4, &s, &mut x);
        assert_eq!(x, y1);
        l.act_turn(7, &s, &mut x);
        assert_eq!(x, y0);
        // Labels are built around the action that drove: corrections in an
        // episode the second head drives move it up from its own action.
        let before = y1;
        let h = [1.0];
        for t in 0..3 {
            l.act_turn(4, &s, &mut x);
            l.learn(t, &s, &x, &h);
        }
        l.act_head(1, &s, &mut y1);
        assert!(y1[0] > before[0], "{y1:?} {before:?}");
        // No turns, or one head: the first always drives.
        c.turn_episodes = 0;
        l.set_config(c);
        assert!((0..12).all(|e| l.driver(e) == 0));
        c.turn_episodes = 3;
        c.heads = 1;
        l.set_config(c);
        assert!((0..12).all(|e| l.driver(e) == 0));
    }

    #[test]
    fn extra_heads_learn_as_learners_of_offset_seeds_and_deploy_their_mean() {
        use super::{Learner, HEAD_SEED_STEP};
        type Two = Learner<4, 64, 64, 1, 200, 2>;
        let mut c = cartpole::config();
        c.average_ticks = 20;
        c.heads = 2;
        let mut two = Box::new(Two::new(c, 5));
        assert_eq!(two.heads(), 2);
        // The same corrections, on the first head's actions, to two
        // one-head learners of seeds 5 and 5 + HEAD_SEED_STEP.
        let mut one = cartpole::config();
        one.average_ticks = 20;
        let mut a = cartpole::Learner::new(one, 5);
        let mut b = cartpole::Learner::new(one, 5 + HEAD_SEED_STEP);
        // Room for a third head, left idle: it must not move.
        let idle = two.extra[1].policy.params().to_vec();
        for t in 0..400u64 {
            let s = [(t as f32 * 0.37).sin(), 0.2, -0.1, (t as f32 * 0.11).cos()];
            let tw = [-s[0], -s[1], -s[2], -s[3]];
            let h = [if t.is_multiple_of(3) { 1.0 } else { 0.0 }];
            let (mut x, mut xa) = ([0.0], [0.0]);
            two.act(&s, &mut x);
            a.act(&s, &mut xa);
            assert_eq!(x, xa, "the first head drives, step {t}");
            let twin = Some((&tw, &[-1.0f32]));
            let r = two.learn_with_twin(t, &s, &x, &h, twin);
            assert_eq!(r, a.learn_with_twin(t, &s, &x, &h, twin));
            b.learn_with_twin(t, &s, &x, &h, twin);
        }
        assert_eq!(two.policy.params(), a.policy.params());
        assert_eq!(two.extra[0].policy.params(), b.policy.params());
        assert_eq!(two.extra[0].average.params(), b.average.params());
        assert_eq!(two.extra[1].policy.params(), &idle[..]);
        assert_ne!(a.policy.params(), b.policy.params());
        assert_eq!(two.stats, a.stats, "steps counted once per ensemble step");
        let heads: Vec<_> = two.deployed_heads().collect();
        assert_eq!(heads.len(), 2);
        assert_eq!(heads[1].params(), b.deployed().params());
        // Deployed: the mean of both heads' outputs.
        let s = [0.1, -0.3, 0.05, 0.2];
        let (mut m, mut ya, mut yb) = ([0.0], [0.0], [0.0]);
        let is_mean = |m: [f32; 1], ya: [f32; 1], yb: [f32; 1]| {
            assert!(
                (m[0] - 0.5 * (ya[0] + yb[0])).abs() < 1e-6,
                "{m:?} {ya:?} {yb:?}"
            );
        };
        two.act_deployed(&s, &mut m);
        a.act_deployed(&s, &mut ya);
        b.act_deployed(&s, &mut yb);
        is_mean(m, ya, yb);
        // act_mean: the mean of both policies' (not averages') outputs.
        two.act_mean(&s, &mut m);
        a.act(&s, &mut ya);
        b.act(&s, &mut yb);
        is_mean(m, ya, yb);
        assert_ne!(ya, yb);
        // heads 1 in a type with room for more: the one-head learner.
        let mut solo = Box::new(Two::new(one, 5));
        let mut plain = cartpole::Learner::new(one, 5);
        for t in 0..200 {
            step(&mut plain, t);
            let s = [(t as f32 * 0.37).sin(), 0.2, -0.1, (t as f32 * 0.11).cos()];
            let mut x = [0.0];
            solo.act(&s, &mut x);
            let h = [if t.is_multiple_of(3) { 1.0 } else { 0.0 }];
            solo.learn(t, &s, &x, &h);
        }
        assert_eq!(solo.heads(), 1);
        assert_eq!(solo.policy.params(), plain.policy.params());
        assert_eq!(solo.deployed_heads().count(), 1);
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
