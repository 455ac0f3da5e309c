//! The fixed set of speed measures behind `dcoach bench` and `dcoach-robot
//! bench`: each preset's inference and learning steps on this CPU, this
//! core's fp32 fused-multiply-add peak, and whether each preset's corrected
//! tick fits its control period.
//!
//! Names are stable (scripts and `docs/benchmarks.md` read them); every
//! figure is the median over repeats of the mean time per call, in µs of
//! wall time on the calling thread. Weights and frames are made up: speed
//! does not depend on their values.

use crate::encoder::{Encoder, EncoderWeights, INPUT, LATENT};
use crate::gemm::{self, Kernel};
use crate::learner::{BatchJob, JobScratch};
use crate::offload::Offload;
use crate::preset::{car_racing as cr, cartpole};
use crate::rgb96_observer::PixelPipeline;
use crate::{duckie, LearnerConfig};
use std::hint::black_box;
use std::time::{Duration, Instant};

/// One measure.
#[derive(Debug, Clone)]
pub struct Measure {
    /// Stable name, e.g. `cartpole_train_step`.
    pub name: &'static str,
    /// What it times, in words.
    pub what: &'static str,
    /// Median µs per call.
    pub us: f64,
    /// Floating-point operations per call (the products' multiply-adds × 2),
    /// where the measure is a training step.
    pub flop: Option<f64>,
}

impl Measure {
    /// GFLOP/s of a training step.
    pub fn gflops(&self) -> Option<f64> {
        self.flop.map(|f| f / (self.us * 1e3))
    }
}

/// Whether a preset's control-thread work fits its tick.
#[derive(Debug, Clone)]
pub struct TickFit {
    /// The preset (`cartpole`, `car_racing_paper`, `car_racing_refined`, `duckie`).
    pub preset: &'static str,
    /// The control period, µs.
    pub period_us: f64,
    /// The measure whose time the tick takes (the slowest tick of the preset).
    pub work: &'static str,
    /// That time, µs.
    pub work_us: f64,
}

/// Everything one run measured.
#[derive(Debug, Clone)]
pub struct Report {
    /// The product kernel in use ([`gemm::kernel`]).
    pub kernel: Kernel,
    /// This core's fp32 FMA peak, GFLOP/s.
    pub fma_peak_gflops: f64,
    /// The measures, in a fixed order.
    pub measures: Vec<Measure>,
    /// Each preset's tick against its period.
    pub ticks: Vec<TickFit>,
}

/// Median of `reps` timings of `iters` calls of `f`, µs per call.
pub fn median_us(mut f: impl FnMut(), iters: u32, reps: usize) -> f64 {
    f();
    let mut v: Vec<f64> = (0..reps.max(1))
        .map(|_| {
            let t = Instant::now();
            for _ in 0..iters {
                f();
            }
            t.elapsed().as_secs_f64() * 1e6 / iters as f64
        })
        .collect();
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

/// Multiply-adds of one mini-batch step of `N` samples through an
/// `I-H1-H2-O` network: forward, weight gradients, and the hidden layers'
/// input gradients (the first layer needs none).
pub fn train_step_fma(n: usize, shape: [usize; 4]) -> f64 {
    let [i, h1, h2, o] = shape;
    let layers = (i * h1 + h1 * h2 + h2 * o) as f64;
    let inputs = (h1 * h2 + h2 * o) as f64;
    n as f64 * (2.0 * layers + inputs)
}

/// This core's fp32 fused-multiply-add peak, GFLOP/s: independent chains of
/// vector FMAs with the [`gemm::kernel`]'s instructions, the best of 5 runs
/// (other work on the core only ever lowers it).
pub fn fma_peak_gflops() -> f64 {
    let iters = 2_000_000u64;
    let mut best = Vec::new();
    for _ in 0..5 {
        let t = Instant::now();
        let (s, flop_per_iter) = fma_chains(iters);
        let secs = t.elapsed().as_secs_f64();
        black_box(s);
        best.push(iters as f64 * flop_per_iter / secs / 1e9);
    }
    best.iter().copied().fold(0.0, f64::max)
}

/// Runs the chains; returns their sum and the FLOP per iteration.
fn fma_chains(iters: u64) -> (f32, f64) {
    match gemm::kernel() {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: the kernel in use is AVX2+FMA only where the CPU has both.
        Kernel::Avx2Fma => unsafe { x86_chains(iters) },
        #[cfg(all(target_arch = "aarch64", target_feature = "neon"))]
        // SAFETY: NEON is part of the target.
        Kernel::Neon => unsafe { neon_chains(iters) },
        _ => {
            let mut acc = [1.0f32; 8];
            for _ in 0..iters {
                for a in acc.iter_mut() {
                    *a = crate::math::fma(*a, black_box(0.999_999), 1e-7);
                }
            }
            (acc.iter().sum(), 16.0)
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn x86_chains(iters: u64) -> (f32, f64) {
    use core::arch::x86_64::*;
    let mut acc = [_mm256_set1_ps(1.0); 12];
    let a = _mm256_set1_ps(black_box(0.999_999));
    let b = _mm256_set1_ps(1e-7);
    for _ in 0..iters {
        for v in acc.iter_mut() {
            *v = _mm256_fmadd_ps(*v, a, b);
        }
    }
    let mut s = [0.0f32; 8];
    let mut t = acc[0];
    for v in &acc[1..] {
        t = _mm256_add_ps(t, *v);
    }
    _mm256_storeu_ps(s.as_mut_ptr(), t);
    (s.iter().sum(), 12.0 * 8.0 * 2.0)
}

#[cfg(all(target_arch = "aarch64", target_feature = "neon"))]
unsafe fn neon_chains(iters: u64) -> (f32, f64) {
    use core::arch::aarch64::*;
    let mut acc = [vdupq_n_f32(1.0); 24];
    let a = vdupq_n_f32(black_box(0.999_999));
    let b = vdupq_n_f32(1e-7);
    for _ in 0..iters {
        for v in acc.iter_mut() {
            *v = vfmaq_f32(b, *v, a);
        }
    }
    let mut t = acc[0];
    for v in &acc[1..] {
        t = vaddq_f32(t, *v);
    }
    (vaddvq_f32(t), 24.0 * 4.0 * 2.0)
}

/// Made-up encoder weights (speed does not depend on them).
pub fn made_up_encoder() -> EncoderWeights {
    let mut w: EncoderWeights = bytemuck::Zeroable::zeroed();
    for (i, p) in w.params_mut().iter_mut().enumerate() {
        *p = ((i * 7919 % 200) as f32 - 100.0) * 0.003;
    }
    w
}

/// A Car Racing pixel pipeline with [`made_up_encoder`] and a made-up frame.
pub fn made_up_pipeline() -> Box<PixelPipeline> {
    let mut pipe = PixelPipeline::boxed(made_up_encoder());
    for (i, b) in pipe.frame.iter_mut().enumerate() {
        *b = (i * 31 % 251) as u8;
    }
    pipe
}

/// A made-up state of `I` values, number `i`.
fn state<const I: usize>(i: usize) -> [f32; I] {
    core::array::from_fn(|j| ((i * 13 + j * 7) % 17) as f32 * 0.05 - 0.4)
}

/// Fills a learner's buffer with `k` made-up pairs, taking no step.
fn fill<
    const S: usize,
    const H1: usize,
    const H2: usize,
    const A: usize,
    const K: usize,
    const X: usize,
>(
    l: &mut crate::Learner<S, H1, H2, A, K, X>,
    k: usize,
) {
    for i in 0..k {
        l.remember(&state(i), &[0.1; A]);
    }
}

/// A learner of the given type on a thread with a large stack, boxed.
fn on_big_stack<T: Send + 'static>(f: impl FnOnce() -> T + Send + 'static) -> T {
    std::thread::Builder::new()
        .stack_size(crate::learner::LEARNER_STACK)
        .spawn(f)
        .expect("spawn a benchmark thread")
        .join()
        .expect("benchmark thread")
}

/// `cfg` with one head and no weight average: the step alone.
fn one_head(mut cfg: LearnerConfig) -> LearnerConfig {
    cfg.heads = 1;
    cfg.average_ticks = 0;
    cfg
}

/// How a run times its measures.
#[derive(Debug, Clone, Default)]
pub struct Plan {
    /// Fewer repeats (noisier figures; for tests and slow CPUs).
    pub quick: bool,
    /// Time only this measure: the others are set up but not run, and their
    /// figures are NaN.
    pub only: Option<String>,
    /// Call each timed measure exactly this many times, once, without a
    /// warm-up call (for counting instructions under an emulator: the
    /// difference of two counts over the difference of calls is one call's).
    pub calls: Option<u32>,
    /// The control rates the tick fits are judged against (a preset
    /// without one gets no fit).
    pub rates: ControlRates,
    /// Told each measure's name as it starts timing (a progress bar).
    pub on_measure: OnMeasure,
}

/// A hook [`run`] calls with each measure's name as it starts timing, from
/// the thread timing it (`dcoach bench` moves a progress bar with it).
#[derive(Clone, Default)]
pub struct OnMeasure(pub Option<MeasureHook>);

/// The function an [`OnMeasure`] calls with a measure's name.
pub type MeasureHook = std::sync::Arc<dyn Fn(&str) + Send + Sync>;

impl core::fmt::Debug for OnMeasure {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(if self.0.is_some() {
            "OnMeasure(set)"
        } else {
            "OnMeasure(none)"
        })
    }
}

impl OnMeasure {
    /// A hook printing `bench: N/13 NAME` lines on stderr (`dcoach-robot
    /// bench`, which has no progress bar).
    pub fn stderr_lines() -> Self {
        let count = std::sync::atomic::AtomicUsize::new(0);
        OnMeasure(Some(std::sync::Arc::new(move |name: &str| {
            let n = count.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            eprintln!("bench: {n}/{} {name}", NAMES.len());
        })))
    }
}

/// Control ticks per second of each preset's world, for the tick fits:
/// the simulators' ([`ControlRates::of_worlds`]), or on the robot its
/// `robot.toml`'s `tick_rate_hz` for Duckie.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ControlRates {
    /// Cart-Pole, Hz.
    pub cartpole_hz: Option<f64>,
    /// Car Racing (both settings), Hz.
    pub car_racing_hz: Option<f64>,
    /// Duckie, Hz.
    pub duckie_hz: Option<f64>,
}

impl ControlRates {
    /// The simulated worlds' rates (`dcoach_sims::World::tick_rate_hz`).
    #[cfg(feature = "desk")]
    pub fn of_worlds() -> Self {
        use dcoach_sims::World;
        ControlRates {
            cartpole_hz: Some(World::CartPole.tick_rate_hz()),
            car_racing_hz: Some(World::CarRacing.tick_rate_hz()),
            duckie_hz: Some(World::Duckie.tick_rate_hz()),
        }
    }
}

impl Plan {
    /// Calls per repeat and repeats of measure `name` (`iters` calls a
    /// repeat unless the plan says otherwise), or `None` when it is skipped.
    fn rounds(&self, name: &str, iters: u32) -> Option<(u32, usize)> {
        if self.only.as_deref().is_some_and(|o| o != name) {
            return None;
        }
        if let Some(f) = &self.on_measure.0 {
            f(name);
        }
        Some(match (self.calls, self.quick) {
            (Some(n), _) => (n, 1),
            (None, true) => ((iters / 10).max(1), 3),
            (None, false) => (iters, 9),
        })
    }

    /// µs per call of `f`, the measure `name` (`iters` calls a repeat).
    fn time(&self, name: &str, mut f: impl FnMut(), iters: u32) -> f64 {
        let Some((iters, reps)) = self.rounds(name, iters) else {
            return f64::NAN;
        };
        if self.calls.is_some() {
            let t = Instant::now();
            for _ in 0..iters {
                f();
            }
            return t.elapsed().as_secs_f64() * 1e6 / iters.max(1) as f64;
        }
        median_us(f, iters, reps)
    }

    /// [`Plan::time`] of `f` alone with `between` after every call, untimed
    /// (e.g. waiting for a worker thread as the rest of a tick period would).
    fn time_paced(
        &self,
        name: &str,
        mut f: impl FnMut(),
        mut between: impl FnMut(),
        iters: u32,
    ) -> f64 {
        let Some((iters, reps)) = self.rounds(name, iters) else {
            return f64::NAN;
        };
        if self.calls.is_none() {
            f();
            between();
        }
        let mut v: Vec<f64> = (0..reps)
            .map(|_| {
                let mut total = Duration::ZERO;
                for _ in 0..iters {
                    let t = Instant::now();
                    f();
                    total += t.elapsed();
                    between();
                }
                total.as_secs_f64() * 1e6 / iters.max(1) as f64
            })
            .collect();
        v.sort_by(|a, b| a.total_cmp(b));
        v[v.len() / 2]
    }
}

/// Every measure's name, in the report's order.
pub const NAMES: [&str; 13] = [
    "cartpole_act",
    "cartpole_train_step",
    "encoder_forward",
    "car_racing_features_paper",
    "car_racing_head_train_step",
    "car_racing_paper_tick",
    "car_racing_features_refined",
    "refined_head_train_step",
    "car_racing_refined_tick",
    "duckie_act",
    "duckie_tick",
    "duckie_tick_offload",
    "duckie_batch_job",
];

/// Runs the measures as `plan` says.
pub fn run(plan: &Plan) -> Report {
    let kernel = gemm::kernel();
    let fma_peak_gflops = if plan.only.is_some() || plan.calls.is_some() {
        f64::NAN
    } else {
        fma_peak_gflops()
    };
    let mut m = Vec::new();

    // Cart-Pole: 4-64-64-1, N 50, SGD.
    let mut l = Box::new(cartpole::Learner::new(cartpole::config(), 0));
    fill(&mut l, cartpole::K);
    let s = [0.01f32, -0.02, 0.03, 0.04];
    let mut a = [0.0f32; 1];
    let act = plan.time(
        "cartpole_act",
        || {
            l.act(black_box(&s), &mut a);
            black_box(a);
        },
        200_000,
    );
    m.push(Measure {
        name: "cartpole_act",
        what: "Cart-Pole policy, one state to one action (4-64-64-1 forward + clip)",
        us: act,
        flop: None,
    });
    let step = plan.time(
        "cartpole_train_step",
        || {
            black_box(l.learn(10, black_box(&s), &a, &[0.0]));
        },
        2_000,
    );
    let n = cartpole::config().batch_size as usize;
    m.push(Measure {
        name: "cartpole_train_step",
        what: "Cart-Pole mini-batch step, N 50, SGD",
        us: step,
        flop: Some(2.0 * train_step_fma(n, [4, 64, 64, 1])),
    });

    // Encoder and Car Racing features.
    let mut enc = Box::new(Encoder::new(made_up_encoder()));
    let gray: [f32; INPUT] = core::array::from_fn(|i| (i * 31 % 251) as f32 / 255.0);
    let mut z = [0.0f32; LATENT];
    let encode = plan.time(
        "encoder_forward",
        || {
            enc.encode(black_box(&gray), &mut z);
            black_box(&z);
        },
        3_000,
    );
    m.push(Measure {
        name: "encoder_forward",
        what: "encoder, 64x64 gray to the 256-value latent (three 3x3 stride-2 convolutions)",
        us: encode,
        flop: None,
    });
    let p = plan.clone();
    let (paper, refined) = on_big_stack(move || car_racing(&p));
    m.extend(paper);
    m.extend(refined);
    let p = plan.clone();
    m.extend(on_big_stack(move || duckie(&p)));

    let find = |name: &str| m.iter().find(|x| x.name == name).map_or(f64::NAN, |x| x.us);
    let r = plan.rates;
    let fit = |hz: Option<f64>, preset, work, work_us| {
        hz.map(|hz| TickFit {
            preset,
            period_us: 1e6 / hz,
            work,
            work_us,
        })
    };
    let ticks: Vec<TickFit> = [
        fit(
            r.cartpole_hz,
            "cartpole",
            "cartpole_act + cartpole_train_step x2 (a correction's steps)",
            find("cartpole_act") + 2.0 * find("cartpole_train_step"),
        ),
        fit(
            r.car_racing_hz,
            "car_racing_paper",
            "car_racing_paper_tick",
            find("car_racing_paper_tick"),
        ),
        fit(
            r.car_racing_hz,
            "car_racing_refined",
            "car_racing_refined_tick",
            find("car_racing_refined_tick"),
        ),
        fit(r.duckie_hz, "duckie", "duckie_tick", find("duckie_tick")),
        fit(
            r.duckie_hz,
            "duckie --learner offload",
            "duckie_tick_offload (control thread)",
            find("duckie_tick_offload"),
        ),
        fit(
            r.duckie_hz,
            "duckie --learner offload",
            "duckie_batch_job x (1 + 1/b) (worker, a correction every tick)",
            find("duckie_batch_job") * (1.0 + 1.0 / duckie::config().buffer_update_interval as f64),
        ),
    ]
    .into_iter()
    .flatten()
    .collect();
    Report {
        kernel,
        fma_peak_gflops,
        measures: m,
        ticks,
    }
}

/// Car Racing's features per tick and head steps, paper and refined.
fn car_racing(plan: &Plan) -> (Vec<Measure>, Vec<Measure>) {
    let mut pipe = made_up_pipeline();
    // The paper's settings: one 256-300-300-3 head, SGD.
    let mut l = Box::new(cr::Learner::new(one_head(cr::config()), 0));
    fill(&mut l, 1000);
    let mut z = [0.0f32; cr::S];
    let mut a = [0.0f32; 3];
    let features = plan.time(
        "car_racing_features_paper",
        || {
            pipe.features(&mut z, false);
            l.act(black_box(&z), &mut a);
            black_box(a);
        },
        1_000,
    );
    let step = plan.time(
        "car_racing_head_train_step",
        || {
            black_box(l.learn(10, black_box(&z), &a, &[0.0; 3]));
        },
        50,
    );
    let h = [1.0, 0.0, -1.0];
    let tick = plan.time(
        "car_racing_paper_tick",
        || {
            pipe.features(&mut z, false);
            l.act(black_box(&z), &mut a);
            black_box(l.learn(11, &z, &a, &h));
        },
        50,
    );
    let n = cr::config().batch_size as usize;
    let paper = vec![
        Measure {
            name: "car_racing_features_paper",
            what: "Car Racing, paper settings: preprocess 96x96 RGB + encode + 256-300-300-3 head",
            us: features,
            flop: None,
        },
        Measure {
            name: "car_racing_head_train_step",
            what: "Car Racing paper head 256-300-300-3, mini-batch N 100, SGD",
            us: step,
            flop: Some(2.0 * train_step_fma(n, [256, 300, 300, 3])),
        },
        Measure {
            name: "car_racing_paper_tick",
            what: "Car Racing paper settings, corrected tick learning inline: features + act + immediate step + mini-batch",
            us: tick,
            flop: None,
        },
    ];
    drop(l);
    // The refined settings' head: 512 inputs (latent and its motion), Adam.
    let mut l = Box::new(cr::MotionLearner::new(one_head(cr::refined()), 0));
    fill(&mut l, 2000);
    let mut z = [0.0f32; cr::MOTION_S];
    let features = plan.time(
        "car_racing_features_refined",
        || {
            pipe.features(&mut z, true);
            l.act(black_box(&z), &mut a);
            black_box(a);
        },
        1_000,
    );
    let step = plan.time(
        "refined_head_train_step",
        || {
            black_box(l.learn(10, black_box(&z), &a, &[0.0; 3]));
        },
        50,
    );
    drop(l);
    // The refined settings as shipped: two heads, the weight average, and
    // the correction's mirror twin.
    let mut l = Box::new(cr::MotionLearner::new(cr::refined(), 0));
    fill(&mut l, cr::K);
    let mut zt = [0.0f32; cr::MOTION_S];
    let sign = crate::rgb96_observer::mirror_sign();
    let tick = plan.time(
        "car_racing_refined_tick",
        || {
            pipe.features(&mut z, true);
            l.act(black_box(&z), &mut a);
            pipe.mirrored_features(&mut zt);
            black_box(l.learn_with_twin(11, &z, &a, &h, Some((&zt, &sign))));
        },
        30,
    );
    let n = cr::refined().batch_size as usize;
    let refined = vec![
        Measure {
            name: "car_racing_features_refined",
            what: "Car Racing, refined settings: preprocess + encode + mirrored encode + motion + 512-300-300-3 head",
            us: features,
            flop: None,
        },
        Measure {
            name: "refined_head_train_step",
            what: "Car Racing refined head 512-300-300-3, mini-batch N 100, Adam",
            us: step,
            flop: Some(2.0 * train_step_fma(n, [cr::MOTION_S, 300, 300, 3])),
        },
        Measure {
            name: "car_racing_refined_tick",
            what: "Car Racing refined settings (2 heads, average, mirror twin), corrected tick learning inline",
            us: tick,
            flop: None,
        },
    ];
    (paper, refined)
}

/// The Duckie preset's control-thread work on a corrected tick, learning
/// inline: preprocess a 64x64 gray frame, encode, act, and Algorithm 1's
/// immediate step plus the mini-batch step a correction brings.
fn duckie(plan: &Plan) -> [Measure; 4] {
    let mut enc = Box::new(Encoder::new(made_up_encoder()));
    let mut l = Box::new(duckie::Learner::new(duckie::config(), 0));
    fill(&mut l, duckie::K);
    let frame: Vec<u8> = (0..64 * 64).map(|i| (i * 31 % 251) as u8).collect();
    let mut input = [0.0f32; INPUT];
    let mut z = [0.0f32; LATENT];
    let mut a = [0.0f32; 2];
    let act = plan.time(
        "duckie_act",
        || {
            duckie::preprocess_gray(&frame, 64, 64, &mut input).expect("64x64");
            enc.encode(&input, &mut z);
            l.act(black_box(&z), &mut a);
            black_box(a);
        },
        3_000,
    );
    let us = plan.time(
        "duckie_tick",
        || {
            duckie::preprocess_gray(&frame, 64, 64, &mut input).expect("64x64");
            enc.encode(&input, &mut z);
            l.act(black_box(&z), &mut a);
            black_box(l.learn(11, &z, &a, &[1.0, -1.0]));
        },
        50,
    );
    // Learning off the control thread: the tick takes the immediate step,
    // draws the mini-batch (one job a tick: never a multiple of b) and
    // adds the change of the job drawn D ticks before; the worker is given
    // the rest of the period (untimed).
    let mut cfg = duckie::config();
    cfg.batch_delay = crate::learner::DEFAULT_BATCH_DELAY;
    let mut lo = Box::new(duckie::Learner::new(cfg, 0));
    fill(&mut lo, duckie::K);
    let off = std::cell::RefCell::new(Offload::new(&cfg, true).expect("the Duckie preset defers"));
    let b = cfg.buffer_update_interval as u64;
    let mut t = 0u64;
    let tick_off = plan.time_paced(
        "duckie_tick_offload",
        || {
            t += if (t + 1).is_multiple_of(b) { 2 } else { 1 };
            duckie::preprocess_gray(&frame, 64, 64, &mut input).expect("64x64");
            enc.encode(&input, &mut z);
            lo.act(black_box(&z), &mut a);
            black_box(
                off.borrow_mut()
                    .learn(&mut lo, t, &z, &a, &[1.0, -1.0], None),
            );
        },
        || off.borrow_mut().drain(),
        50,
    );
    drop(off);
    // The worker's part: one job of one mini-batch step, N 100.
    let mut job =
        BatchJob::<{ duckie::S }, { duckie::H1 }, { duckie::H2 }, { duckie::A }, 0>::boxed();
    let mut opt = JobScratch::boxed();
    lo.learn_deferred(21, &z, &a, &[1.0, -1.0], None, &mut job);
    // Computing turns the drawn weights into their change: put only the
    // weights back before each call (SGD: no moments to restore).
    let mut drawn = Box::new(lo.policy);
    drawn
        .params_mut()
        .copy_from_slice(job.first.change.params());
    let job_us = plan.time(
        "duckie_batch_job",
        || {
            job.first
                .change
                .params_mut()
                .copy_from_slice(drawn.params());
            job.computed = false;
            job.compute(&cfg, &mut opt);
            black_box(&job.first.change);
        },
        50,
    );
    let offloaded = Measure {
        name: "duckie_tick_offload",
        what: "Duckie corrected tick, learner offloaded (D = 1): preprocess + encode + act + immediate step + mini-batch drawn + a due change added",
        us: tick_off,
        flop: None,
    };
    let worker = Measure {
        name: "duckie_batch_job",
        what: "Duckie worker thread: one deferred mini-batch step, N 100 (the job a correction hands over)",
        us: job_us,
        flop: Some(2.0 * train_step_fma(cfg.batch_size as usize, [duckie::S, 300, 300, 2])),
    };
    let plain = Measure {
        name: "duckie_act",
        what: "Duckie plain tick: preprocess a 64x64 gray frame + encode + act",
        us: act,
        flop: None,
    };
    let corrected = Measure {
        name: "duckie_tick",
        what: "Duckie corrected tick, learning inline: preprocess + encode + act + immediate step + mini-batch N 100",
        us,
        flop: None,
    };
    [plain, corrected, offloaded, worker]
}

impl Report {
    /// The report as a JSON object (stable keys).
    pub fn to_json(&self) -> serde_json::Value {
        let peak = self.fma_peak_gflops;
        let measures: Vec<serde_json::Value> = self
            .measures
            .iter()
            .map(|x| {
                serde_json::json!({
                    "name": x.name,
                    "what": x.what,
                    "us": x.us,
                    "gflops": x.gflops(),
                    "share_of_peak": x.gflops().map(|g| g / peak),
                })
            })
            .collect();
        let ticks: Vec<serde_json::Value> = self
            .ticks
            .iter()
            .map(|t| {
                serde_json::json!({
                    "preset": t.preset,
                    "period_us": t.period_us,
                    "work": t.work,
                    "work_us": t.work_us,
                    "fits": t.work_us <= t.period_us,
                    "margin": 1.0 - t.work_us / t.period_us,
                })
            })
            .collect();
        serde_json::json!({
            "arch": std::env::consts::ARCH,
            "kernel": self.kernel.name(),
            "fma_peak_gflops": peak,
            "measures": measures,
            "ticks": ticks,
        })
    }

    /// The report as aligned text lines.
    pub fn text(&self) -> String {
        let peak = if self.fma_peak_gflops.is_finite() {
            format!(
                "fp32 FMA peak of one core {:.1} GFLOP/s",
                self.fma_peak_gflops
            )
        } else {
            "FMA peak not measured (--only or --calls)".to_string()
        };
        let mut s = format!(
            "kernel {} on {}; {peak}\n",
            self.kernel.name(),
            std::env::consts::ARCH
        );
        // Measures not run (`--only`) are left out.
        for x in self.measures.iter().filter(|x| x.us.is_finite()) {
            s += &format!("{:<28} {:>10.2} us", x.name, x.us);
            match x.gflops() {
                Some(g) if self.fma_peak_gflops.is_finite() => {
                    s += &format!(
                        "  {:>6.1} GFLOP/s ({:.0} % of peak)",
                        g,
                        100.0 * g / self.fma_peak_gflops
                    )
                }
                Some(g) => s += &format!("  {g:>6.1} GFLOP/s"),
                None => {}
            }
            s += &format!("   {}\n", x.what);
        }
        let fits: Vec<&TickFit> = self
            .ticks
            .iter()
            .filter(|t| t.work_us.is_finite())
            .collect();
        if !fits.is_empty() {
            s += "tick fit (each thread's work on a corrected tick against the control period):\n";
        }
        if self.ticks.is_empty() {
            s += "tick fit: no control rate known (on the robot: `dcoach-robot bench --config robot.toml`)\n";
        }
        for t in fits {
            s += &format!(
                "{:<26} {:>9.0} us of {:>6.0} us: {} ({:.0} % margin)  [{}]\n",
                t.preset,
                t.work_us,
                t.period_us,
                if t.work_us <= t.period_us {
                    "fits"
                } else {
                    "MISSES"
                },
                100.0 * (1.0 - t.work_us / t.period_us),
                t.work
            );
        }
        s
    }
}

/// Runs the measures, prints the text report, and writes the JSON one to
/// `json` when given (`dcoach bench`, `dcoach-robot bench`).
pub fn report(json: Option<&std::path::Path>, plan: &Plan) -> Result<(), String> {
    report_with(json, plan, || {})
}

/// [`report`], calling `done` after the measures and before printing (to
/// clear a progress bar).
pub fn report_with(
    json: Option<&std::path::Path>,
    plan: &Plan,
    done: impl FnOnce(),
) -> Result<(), String> {
    if let Some(o) = plan.only.as_deref().filter(|o| !NAMES.contains(o)) {
        return Err(format!(
            "bench --only {o:?}: no such measure; the measures are {}",
            NAMES.join(", ")
        ));
    }
    let r = run(plan);
    done();
    print!("{}", r.text());
    if let Some(path) = json {
        let text = serde_json::to_string_pretty(&r.to_json()).expect("a JSON value");
        std::fs::write(path, text + "\n")
            .map_err(|e| format!("--json {}: cannot write: {e}", path.display()))?;
        println!("wrote {}", path.display());
    }
    Ok(())
}

/// `dcoach-robot bench [--json FILE] [--quick]`: the arguments after
/// `bench`; the tick fits are judged against `rates`.
pub fn main_with(args: &[String], rates: ControlRates) -> Result<(), String> {
    let mut json = None;
    let mut plan = Plan {
        rates,
        on_measure: OnMeasure::stderr_lines(),
        ..Plan::default()
    };
    let mut i = 0;
    while i < args.len() {
        match args[i].as_str() {
            "--json" => {
                i += 1;
                let f = args
                    .get(i)
                    .ok_or("--json needs a file name, e.g. --json bench.json")?;
                json = Some(std::path::PathBuf::from(f));
            }
            "--quick" => plan.quick = true,
            "--only" => {
                i += 1;
                let n = args.get(i).ok_or("--only needs a measure's name, e.g. --only duckie_tick")?;
                plan.only = Some(n.clone());
            }
            "--calls" => {
                i += 1;
                let n = args.get(i).and_then(|v| v.parse::<u32>().ok()).filter(|n| *n > 0);
                plan.calls = Some(n.ok_or("--calls needs a whole number of calls above 0, e.g. --calls 10")?);
            }
            "-h" | "--help" => {
                println!("usage: dcoach-robot bench [--json FILE] [--quick] [--only NAME] [--calls N]\n\nTimes each preset's inference and learning steps on this CPU and says\nwhether each preset's corrected tick fits its control period.\n--only NAME times one measure; --calls N calls each timed measure exactly N times\n(for counting instructions under an emulator).");
                return Ok(());
            }
            other => {
                return Err(format!(
                    "bench: unknown argument {other:?}; usage: bench [--json FILE] [--quick] [--only NAME] [--calls N]"
                ))
            }
        }
        i += 1;
    }
    report(json.as_deref(), &plan)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flop_count_of_a_step_counts_forward_weights_and_hidden_inputs() {
        // 2-3-4-1, N 10: layers 6 + 12 + 4 = 22, hidden inputs 12 + 4 = 16.
        assert_eq!(train_step_fma(10, [2, 3, 4, 1]), 10.0 * (44.0 + 16.0));
    }

    #[test]
    fn a_quick_run_names_every_measure_and_times_each() {
        let seen = std::sync::Arc::new(std::sync::Mutex::new(Vec::<String>::new()));
        let log = seen.clone();
        let r = run(&Plan {
            quick: true,
            on_measure: OnMeasure(Some(std::sync::Arc::new(move |n: &str| {
                log.lock().unwrap().push(n.to_string())
            }))),
            rates: ControlRates {
                cartpole_hz: Some(22.5),
                car_racing_hz: Some(20.5),
                duckie_hz: Some(30.0),
            },
            ..Plan::default()
        });
        let names: Vec<&str> = r.measures.iter().map(|m| m.name).collect();
        assert_eq!(names, NAMES);
        assert_eq!(
            *seen.lock().unwrap(),
            NAMES,
            "the hook hears each measure as it starts"
        );
        assert!(r.measures.iter().all(|m| m.us.is_finite() && m.us > 0.0));
        assert!(r.fma_peak_gflops > 0.1);
        let j = r.to_json();
        assert_eq!(j["measures"].as_array().unwrap().len(), NAMES.len());
        assert_eq!(j["ticks"].as_array().unwrap().len(), 6);
        assert!(r.text().contains("duckie --learner offload"));
        assert!(j["measures"][1]["gflops"].as_f64().unwrap() > 0.0);
    }

    #[test]
    fn only_one_measure_runs_when_asked_and_an_unknown_name_is_refused() {
        let plan = Plan {
            only: Some("cartpole_act".into()),
            calls: Some(3),
            ..Plan::default()
        };
        let r = run(&plan);
        let timed: Vec<&str> = r
            .measures
            .iter()
            .filter(|m| m.us.is_finite())
            .map(|m| m.name)
            .collect();
        assert_eq!(timed, ["cartpole_act"]);
        assert!(r.ticks.is_empty(), "no rates given, no tick fits");
        let bad = Plan {
            only: Some("cartpole_ack".into()),
            ..Plan::default()
        };
        let e = report(None, &bad).unwrap_err();
        assert!(
            e.contains("cartpole_ack") && e.contains("cartpole_act"),
            "{e}"
        );
    }
}
