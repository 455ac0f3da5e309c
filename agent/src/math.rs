//! Arithmetic with a fixed evaluation order.
//!
//! Every sum here is evaluated in an order written in the source, never one
//! that depends on the target's vector width, and no multiply-add is fused
//! (Rust never contracts `a * b + c` on its own). Transcendentals come from
//! `libm` on every target. Together this makes x86-64, aarch64 and armv7
//! builds compute bit-identical weights.

/// Lanes of the fixed-order dot product (a property of the algorithm, not of
/// the hardware: the same 8 partial sums on every target).
pub const LANES: usize = 8;

/// Dot product of `a` and `b` (equal lengths) in a fixed order: 8 interleaved
/// partial sums, then a fixed pairwise combination, then the tail in order.
#[inline]
pub fn dot(a: &[f32], b: &[f32]) -> f32 {
    debug_assert_eq!(a.len(), b.len());
    let n = a.len().min(b.len());
    let chunks = n / LANES;
    let mut acc = [0.0f32; LANES];
    for c in 0..chunks {
        let base = c * LANES;
        let xa = &a[base..base + LANES];
        let xb = &b[base..base + LANES];
        for l in 0..LANES {
            acc[l] += xa[l] * xb[l];
        }
    }
    let mut s = ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]));
    for i in chunks * LANES..n {
        s += a[i] * b[i];
    }
    s
}

/// `y[j] += alpha * x[j]` for every j (element-wise, no reduction).
#[inline]
pub fn axpy(alpha: f32, x: &[f32], y: &mut [f32]) {
    for (yj, xj) in y.iter_mut().zip(x.iter()) {
        *yj += alpha * *xj;
    }
}

/// Hyperbolic tangent from `libm` (identical on every target).
#[inline]
pub fn tanh(x: f32) -> f32 {
    libm::tanhf(x)
}

/// Clamps `x` into `[lo, hi]`; NaN becomes `lo`.
#[inline]
pub fn clamp(x: f32, lo: f32, hi: f32) -> f32 {
    if x >= hi {
        hi
    } else if x > lo {
        x
    } else {
        lo
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dot_matches_exact_sum_on_integers() {
        let a: [f32; 19] = core::array::from_fn(|i| i as f32);
        let b: [f32; 19] = core::array::from_fn(|i| (i % 3) as f32);
        let want: f32 = (0..19).map(|i| (i * (i % 3)) as f32).sum();
        assert_eq!(dot(&a, &b), want);
    }

    #[test]
    fn clamp_handles_nan() {
        assert_eq!(clamp(f32::NAN, -1.0, 1.0), -1.0);
        assert_eq!(clamp(2.0, -1.0, 1.0), 1.0);
        assert_eq!(clamp(0.25, 0.0, 1.0), 0.25);
    }
}
