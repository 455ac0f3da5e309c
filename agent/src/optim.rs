//! Optimisers over flat parameter slices: plain SGD (the authors' choice) and Adam.

use serde::{Deserialize, Serialize};

/// Which optimiser the learner uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum OptimizerKind {
    /// Plain stochastic gradient descent: `p -= lr * g`.
    Sgd,
    /// Adam (Kingma & Ba) with bias correction.
    Adam,
}

/// Optimiser settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OptimizerConfig {
    /// Which optimiser.
    pub kind: OptimizerKind,
    /// Learning rate.
    pub lr: f32,
    /// Adam's first-moment decay.
    pub beta1: f32,
    /// Adam's second-moment decay.
    pub beta2: f32,
    /// Adam's denominator offset.
    pub eps: f32,
}

impl OptimizerConfig {
    /// Plain SGD with learning rate `lr`.
    pub const fn sgd(lr: f32) -> Self {
        OptimizerConfig {
            kind: OptimizerKind::Sgd,
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
        }
    }
    /// Adam with learning rate `lr` and the usual decays.
    pub const fn adam(lr: f32) -> Self {
        OptimizerConfig {
            kind: OptimizerKind::Adam,
            ..Self::sgd(lr)
        }
    }
}

/// Optimiser state that is not per-parameter (the moments live beside the
/// parameters, owned by the learner).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OptimizerState {
    /// Steps taken so far.
    pub steps: u64,
    /// `beta1^steps`, kept as a running product (exact and portable).
    pub beta1_pow: f32,
    /// `beta2^steps`, kept as a running product.
    pub beta2_pow: f32,
}

impl OptimizerState {
    /// Counts one step of `cfg`'s optimiser (what [`apply`] does to the
    /// state before it moves the parameters).
    pub fn advance(&mut self, cfg: &OptimizerConfig) {
        self.steps += 1;
        if cfg.kind == OptimizerKind::Adam {
            self.beta1_pow *= cfg.beta1;
            self.beta2_pow *= cfg.beta2;
        }
    }
}

impl Default for OptimizerState {
    fn default() -> Self {
        OptimizerState {
            steps: 0,
            beta1_pow: 1.0,
            beta2_pow: 1.0,
        }
    }
}

/// Applies one update to `params` from the gradient `grad`; `m` and `v` are
/// Adam's moments (ignored by SGD). All slices have the same length.
pub fn apply(
    cfg: &OptimizerConfig,
    st: &mut OptimizerState,
    params: &mut [f32],
    grad: &[f32],
    m: &mut [f32],
    v: &mut [f32],
) {
    st.advance(cfg);
    match cfg.kind {
        OptimizerKind::Sgd => {
            let lr = cfg.lr;
            for (p, g) in params.iter_mut().zip(grad) {
                *p -= lr * *g;
            }
        }
        OptimizerKind::Adam => {
            let c1 = 1.0 / (1.0 - st.beta1_pow);
            let c2 = 1.0 / (1.0 - st.beta2_pow);
            let k = AdamStep {
                b1: cfg.beta1,
                b2: cfg.beta2,
                lr: cfg.lr,
                eps: cfg.eps,
                c1,
                c2,
            };
            #[cfg(target_arch = "x86_64")]
            if crate::gemm::kernel() == crate::gemm::Kernel::Avx2Fma {
                // SAFETY: the kernel in use is AVX2+FMA only on such a CPU.
                unsafe { adam_avx2(&k, params, grad, m, v) };
                return;
            }
            adam(&k, params, grad, m, v);
        }
    }
}

/// One Adam step's constants (`c1`, `c2`: the bias corrections).
struct AdamStep {
    b1: f32,
    b2: f32,
    lr: f32,
    eps: f32,
    c1: f32,
    c2: f32,
}

/// Adam over the slices: element-wise IEEE operations only (no fused
/// multiply-add, a correctly rounded square root), so any vector width the
/// compiler picks gives the same bits.
#[inline(always)]
fn adam(k: &AdamStep, params: &mut [f32], grad: &[f32], m: &mut [f32], v: &mut [f32]) {
    for (((p, g), mi), vi) in params
        .iter_mut()
        .zip(grad)
        .zip(m.iter_mut())
        .zip(v.iter_mut())
    {
        *mi = k.b1 * *mi + (1.0 - k.b1) * *g;
        *vi = k.b2 * *vi + (1.0 - k.b2) * (*g * *g);
        let mh = *mi * k.c1;
        let vh = *vi * k.c2;
        *p -= k.lr * mh / (crate::math::sqrt(vh) + k.eps);
    }
}

/// [`adam`] compiled for 256-bit vectors (Rust never fuses `a * b + c`, so
/// the bits are those of [`adam`]).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn adam_avx2(k: &AdamStep, params: &mut [f32], grad: &[f32], m: &mut [f32], v: &mut [f32]) {
    adam(k, params, grad, m, v);
}
