//! Matrix products and `tanh` with a fixed evaluation order: the same bits
//! from every kernel on every target.
//!
//! Every product here is `C[m][p] = C0[m][p] + Σ_k A(m,k)·B[k][p]`, each
//! output accumulated over `k = 0, 1, …, K-1` **in order**, one fused
//! multiply-add per term, starting from `C0` (zero, a bias row, or `C`
//! itself). Vectors run across outputs `p` and register tiles across rows
//! `m`, never across the reduction, so the vector width, the tile shape and
//! the kernel do not change a single bit: the AVX2+FMA kernel (x86-64,
//! chosen at run time), the NEON kernel (aarch64) and the portable one
//! (every other target, and the reference in the tests) give identical
//! results. A product over a batch split into chunks gives the same bits as
//! one over the whole batch, because a chunk's outputs are stored and
//! reloaded exactly.
//!
//! Written by hand because the crates that do fast products
//! (`matrixmultiply`, `gemm`, BLAS) block the reduction into partial sums
//! whose combination depends on the kernel and the CPU, and allocate their
//! packing buffers; here no memory is allocated and the order is part of the
//! algorithm.
//!
//! [`tanh`] is a rational approximation (the odd/even minimax polynomials of
//! Eigen's `ptanh`), evaluated with the same operations in the same order in
//! every kernel; its error against the exact `tanh` is at most
//! [`TANH_MAX_ERROR`] (tested).

use core::sync::atomic::{AtomicU8, Ordering};

pub use crate::math::fma;

/// A set of kernels: the same results, different speed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kernel {
    /// Scalar Rust, every target (the reference).
    Portable,
    /// 256-bit AVX2 with FMA, 6×16 register tiles (x86-64 CPUs that have both).
    Avx2Fma,
    /// 128-bit NEON with FMA, 6×16 register tiles (every aarch64 CPU).
    Neon,
}

impl Kernel {
    /// Short name for reports (`portable`, `avx2+fma`, `neon`).
    pub fn name(self) -> &'static str {
        match self {
            Kernel::Portable => "portable",
            Kernel::Avx2Fma => "avx2+fma",
            Kernel::Neon => "neon",
        }
    }

    /// Whether this CPU can run the kernel.
    pub fn available(self) -> bool {
        match self {
            Kernel::Portable => true,
            Kernel::Avx2Fma => has_avx2_fma(),
            Kernel::Neon => cfg!(all(target_arch = "aarch64", target_feature = "neon")),
        }
    }

    /// The fastest kernel this CPU can run.
    pub fn best() -> Kernel {
        if Kernel::Avx2Fma.available() {
            Kernel::Avx2Fma
        } else if Kernel::Neon.available() {
            Kernel::Neon
        } else {
            Kernel::Portable
        }
    }
}

#[cfg(all(target_arch = "x86_64", feature = "std"))]
fn has_avx2_fma() -> bool {
    std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma")
}

#[cfg(not(all(target_arch = "x86_64", feature = "std")))]
fn has_avx2_fma() -> bool {
    cfg!(all(
        target_arch = "x86_64",
        target_feature = "avx2",
        target_feature = "fma"
    ))
}

/// 0: not chosen yet; else `Kernel as u8 + 1`.
static CHOSEN: AtomicU8 = AtomicU8::new(0);

/// The kernel every product uses: [`Kernel::best`] unless [`use_kernel`] chose.
pub fn kernel() -> Kernel {
    match CHOSEN.load(Ordering::Relaxed) {
        1 => Kernel::Portable,
        2 => Kernel::Avx2Fma,
        3 => Kernel::Neon,
        _ => {
            let k = Kernel::best();
            CHOSEN.store(k as u8 + 1, Ordering::Relaxed);
            k
        }
    }
}

/// Makes every later product use `k` (results do not change, only speed);
/// a kernel this CPU cannot run falls back to [`Kernel::Portable`].
pub fn use_kernel(k: Kernel) {
    let k = if k.available() { k } else { Kernel::Portable };
    CHOSEN.store(k as u8 + 1, Ordering::Relaxed);
}

/// Where a product's outputs start from.
#[derive(Debug, Clone, Copy)]
pub enum Init<'a> {
    /// From zero.
    Zero,
    /// From this row (length ≥ P) in every output row, e.g. a layer's biases.
    Row(&'a [f32]),
    /// From the values already in `C` (accumulate).
    Keep,
}

/// The left operand: `A(m, k) = data[m * row_stride + k * col_stride]`, so a
/// matrix and its transpose are read in place.
#[derive(Debug, Clone, Copy)]
pub struct Left<'a> {
    /// The elements.
    pub data: &'a [f32],
    /// Step between rows `m`.
    pub row_stride: usize,
    /// Step between columns `k`.
    pub col_stride: usize,
}

impl<'a> Left<'a> {
    /// A row-major `M × K` matrix with rows `ld` apart.
    pub fn rows(data: &'a [f32], ld: usize) -> Self {
        Left {
            data,
            row_stride: ld,
            col_stride: 1,
        }
    }

    /// The transpose of a row-major `K × M` matrix with rows `ld` apart.
    pub fn transposed(data: &'a [f32], ld: usize) -> Self {
        Left {
            data,
            row_stride: 1,
            col_stride: ld,
        }
    }
}

/// `C = C0 + A·B` for `A` `m × k` ([`Left`]), `B` row-major `k × p` with rows
/// `ldb` apart, `C` row-major `m × p` with rows `ldc` apart, with the
/// [`kernel`] in use. Panics if a slice is too short for the shape.
#[allow(clippy::too_many_arguments)]
pub fn gemm(
    m: usize,
    k: usize,
    p: usize,
    a: Left<'_>,
    b: &[f32],
    ldb: usize,
    c: &mut [f32],
    ldc: usize,
    init: Init<'_>,
) {
    gemm_with(kernel(), m, k, p, a, b, ldb, c, ldc, init);
}

/// [`gemm`] with kernel `kern` (one this CPU cannot run: the portable one).
#[allow(clippy::too_many_arguments)]
pub fn gemm_with(
    kern: Kernel,
    m: usize,
    k: usize,
    p: usize,
    a: Left<'_>,
    b: &[f32],
    ldb: usize,
    c: &mut [f32],
    ldc: usize,
    init: Init<'_>,
) {
    if m == 0 || p == 0 {
        return;
    }
    assert!(
        p <= ldc && (m - 1) * ldc + p <= c.len(),
        "gemm: C too short"
    );
    if k > 0 {
        assert!(
            p <= ldb && (k - 1) * ldb + p <= b.len(),
            "gemm: B too short"
        );
        let last = (m - 1) * a.row_stride + (k - 1) * a.col_stride;
        assert!(last < a.data.len(), "gemm: A too short");
    }
    let init = match init {
        Init::Zero => Start::Zero,
        Init::Row(r) => {
            assert!(r.len() >= p, "gemm: initial row too short");
            Start::Row(r.as_ptr())
        }
        Init::Keep => Start::Keep,
    };
    let g = Gemm {
        m,
        k,
        p,
        a: a.data.as_ptr(),
        a_rs: a.row_stride,
        a_cs: a.col_stride,
        b: b.as_ptr(),
        ldb,
        c: c.as_mut_ptr(),
        ldc,
        init,
    };
    // SAFETY: every index the kernels touch is below the bounds checked
    // above (rows < m, columns < p, k < K), and a SIMD kernel runs only where
    // the CPU has its instructions.
    unsafe {
        match kern {
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx2Fma if has_avx2_fma() => avx2::gemm(&g),
            #[cfg(all(target_arch = "aarch64", target_feature = "neon"))]
            Kernel::Neon => neon::gemm(&g),
            _ => portable::gemm(&g),
        }
    }
}

/// Where the outputs start, as a pointer.
#[derive(Clone, Copy)]
enum Start {
    Zero,
    Row(*const f32),
    Keep,
}

/// A checked product, as pointers (see [`gemm`]).
#[derive(Clone, Copy)]
struct Gemm {
    m: usize,
    k: usize,
    p: usize,
    a: *const f32,
    a_rs: usize,
    a_cs: usize,
    b: *const f32,
    ldb: usize,
    c: *mut f32,
    ldc: usize,
    init: Start,
}

impl Gemm {
    /// `A(m, k)`.
    #[inline(always)]
    unsafe fn a_at(&self, m: usize, k: usize) -> f32 {
        *self.a.add(m * self.a_rs + k * self.a_cs)
    }

    /// The initial value of output `(m, p)`.
    #[inline(always)]
    unsafe fn start(&self, m: usize, p: usize) -> f32 {
        match self.init {
            Start::Zero => 0.0,
            Start::Row(r) => *r.add(p),
            Start::Keep => *self.c.add(m * self.ldc + p),
        }
    }
}

/// Rows of a register tile in the SIMD kernels.
#[cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]
const MR: usize = 6;

/// Runs `$tile::<R, …>` for a run-time row count `r` in 1..=MR.
#[cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]
macro_rules! by_rows {
    ($r:expr, $f:ident, [$($const:tt),*]; $($arg:expr),*) => {
        match $r {
            1 => $f::<1, $($const),*>($($arg),*),
            2 => $f::<2, $($const),*>($($arg),*),
            3 => $f::<3, $($const),*>($($arg),*),
            4 => $f::<4, $($const),*>($($arg),*),
            5 => $f::<5, $($const),*>($($arg),*),
            _ => $f::<6, $($const),*>($($arg),*),
        }
    };
}

mod portable {
    use super::{fma, Gemm};

    /// Outputs per scalar tile (rows × columns).
    const TR: usize = 4;
    const TC: usize = 4;

    /// The whole product, scalar tiles of up to 4 × 4.
    #[inline(always)]
    pub(super) unsafe fn gemm(g: &Gemm) {
        let mut p0 = 0;
        while p0 < g.p {
            let cols = TC.min(g.p - p0);
            let mut m0 = 0;
            while m0 < g.m {
                let rows = TR.min(g.m - m0);
                tile(g, m0, rows, p0, cols);
                m0 += rows;
            }
            p0 += cols;
        }
    }

    /// Outputs `m0..m0+rows` × `p0..p0+cols` (rows, cols ≤ 4), also used for
    /// the SIMD kernels' last few columns.
    #[inline(always)]
    pub(super) unsafe fn tile(g: &Gemm, m0: usize, rows: usize, p0: usize, cols: usize) {
        let mut acc = [[0.0f32; TC]; TR];
        for (r, row) in acc.iter_mut().enumerate().take(rows) {
            for (j, v) in row.iter_mut().enumerate().take(cols) {
                *v = g.start(m0 + r, p0 + j);
            }
        }
        for k in 0..g.k {
            let brow = g.b.add(k * g.ldb + p0);
            for (r, row) in acc.iter_mut().enumerate().take(rows) {
                let a = g.a_at(m0 + r, k);
                for (j, v) in row.iter_mut().enumerate().take(cols) {
                    *v = fma(a, *brow.add(j), *v);
                }
            }
        }
        for (r, row) in acc.iter().enumerate().take(rows) {
            let crow = g.c.add((m0 + r) * g.ldc + p0);
            for (j, v) in row.iter().enumerate().take(cols) {
                *crow.add(j) = *v;
            }
        }
    }

    /// `tanh` of every element, in place (see [`super::tanh`]).
    #[inline(always)]
    pub(super) fn tanh_in_place(x: &mut [f32]) {
        for v in x.iter_mut() {
            *v = super::tanh(*v);
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::{Gemm, Start, MR};
    use core::arch::x86_64::*;

    /// The whole product: 6 × 16 tiles, then 6 × 8, then masked 6 × (1..7);
    /// a product of one or two rows (a single forward pass) uses 32-wide tiles.
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn gemm(g: &Gemm) {
        let mut p0 = 0;
        if g.m <= 2 {
            while p0 + 32 <= g.p {
                rows_of::<4>(g, p0);
                p0 += 32;
            }
        }
        while p0 + 16 <= g.p {
            rows_of::<2>(g, p0);
            p0 += 16;
        }
        if p0 + 8 <= g.p {
            rows_of::<1>(g, p0);
            p0 += 8;
        }
        if p0 < g.p {
            let cols = g.p - p0;
            let lanes: [i32; 8] = core::array::from_fn(|l| if l < cols { -1 } else { 0 });
            let mask = _mm256_loadu_si256(lanes.as_ptr() as *const __m256i);
            let mut m0 = 0;
            while m0 < g.m {
                let r = MR.min(g.m - m0);
                by_rows!(r, masked_tile, []; g, m0, p0, mask);
                m0 += r;
            }
        }
    }

    /// Every row block of the `8 * NV` columns from `p0`.
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn rows_of<const NV: usize>(g: &Gemm, p0: usize) {
        let mut m0 = 0;
        while m0 < g.m {
            let r = MR.min(g.m - m0);
            by_rows!(r, tile, [NV]; g, m0, p0);
            m0 += r;
        }
    }

    /// Outputs `m0..m0+R` × `p0..p0+8*NV`, accumulated in registers.
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn tile<const R: usize, const NV: usize>(g: &Gemm, m0: usize, p0: usize) {
        let mut acc = [[_mm256_setzero_ps(); NV]; R];
        for (r, row) in acc.iter_mut().enumerate() {
            for (v, a) in row.iter_mut().enumerate() {
                let p = p0 + 8 * v;
                *a = match g.init {
                    Start::Zero => _mm256_setzero_ps(),
                    Start::Row(b) => _mm256_loadu_ps(b.add(p)),
                    Start::Keep => _mm256_loadu_ps(g.c.add((m0 + r) * g.ldc + p)),
                };
            }
        }
        let mut ap = [g.a; R];
        for (r, a) in ap.iter_mut().enumerate() {
            *a = g.a.add((m0 + r) * g.a_rs);
        }
        let mut brow = g.b.add(p0);
        let mut b = [_mm256_setzero_ps(); NV];
        for _ in 0..g.k {
            for (v, bv) in b.iter_mut().enumerate() {
                *bv = _mm256_loadu_ps(brow.add(8 * v));
            }
            for (r, row) in acc.iter_mut().enumerate() {
                let a = _mm256_broadcast_ss(&*ap[r]);
                for (v, c) in row.iter_mut().enumerate() {
                    *c = _mm256_fmadd_ps(a, b[v], *c);
                }
                ap[r] = ap[r].add(g.a_cs);
            }
            brow = brow.add(g.ldb);
        }
        for (r, row) in acc.iter().enumerate() {
            let crow = g.c.add((m0 + r) * g.ldc + p0);
            for (v, c) in row.iter().enumerate() {
                _mm256_storeu_ps(crow.add(8 * v), *c);
            }
        }
    }

    /// Outputs `m0..m0+R` × the fewer than 8 columns from `p0` in `mask`.
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn masked_tile<const R: usize>(g: &Gemm, m0: usize, p0: usize, mask: __m256i) {
        let mut acc = [_mm256_setzero_ps(); R];
        for (r, a) in acc.iter_mut().enumerate() {
            *a = match g.init {
                Start::Zero => _mm256_setzero_ps(),
                Start::Row(b) => _mm256_maskload_ps(b.add(p0), mask),
                Start::Keep => _mm256_maskload_ps(g.c.add((m0 + r) * g.ldc + p0), mask),
            };
        }
        let mut brow = g.b.add(p0);
        for k in 0..g.k {
            let b = _mm256_maskload_ps(brow, mask);
            for (r, c) in acc.iter_mut().enumerate() {
                let a = _mm256_broadcast_ss(&*g.a.add((m0 + r) * g.a_rs + k * g.a_cs));
                *c = _mm256_fmadd_ps(a, b, *c);
            }
            brow = brow.add(g.ldb);
        }
        for (r, c) in acc.iter().enumerate() {
            _mm256_maskstore_ps(g.c.add((m0 + r) * g.ldc + p0), mask, *c);
        }
    }

    /// `dst[j][i] = src[i][j]`, 8 × 8 blocks through registers, the edges
    /// one by one (see [`super::transpose`]).
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn transpose(
        rows: usize,
        cols: usize,
        src: &[f32],
        lds: usize,
        dst: &mut [f32],
        ldd: usize,
    ) {
        let (s, d) = (src.as_ptr(), dst.as_mut_ptr());
        let (r8, c8) = (rows / 8 * 8, cols / 8 * 8);
        for i0 in (0..r8).step_by(8) {
            for j0 in (0..c8).step_by(8) {
                let r: [__m256; 8] =
                    core::array::from_fn(|k| _mm256_loadu_ps(s.add((i0 + k) * lds + j0)));
                // Pairs, then quads, then the 128-bit halves.
                let t0 = _mm256_unpacklo_ps(r[0], r[1]);
                let t1 = _mm256_unpackhi_ps(r[0], r[1]);
                let t2 = _mm256_unpacklo_ps(r[2], r[3]);
                let t3 = _mm256_unpackhi_ps(r[2], r[3]);
                let t4 = _mm256_unpacklo_ps(r[4], r[5]);
                let t5 = _mm256_unpackhi_ps(r[4], r[5]);
                let t6 = _mm256_unpacklo_ps(r[6], r[7]);
                let t7 = _mm256_unpackhi_ps(r[6], r[7]);
                let u0 = _mm256_shuffle_ps::<0x44>(t0, t2);
                let u1 = _mm256_shuffle_ps::<0xEE>(t0, t2);
                let u2 = _mm256_shuffle_ps::<0x44>(t1, t3);
                let u3 = _mm256_shuffle_ps::<0xEE>(t1, t3);
                let u4 = _mm256_shuffle_ps::<0x44>(t4, t6);
                let u5 = _mm256_shuffle_ps::<0xEE>(t4, t6);
                let u6 = _mm256_shuffle_ps::<0x44>(t5, t7);
                let u7 = _mm256_shuffle_ps::<0xEE>(t5, t7);
                let o = [
                    _mm256_permute2f128_ps::<0x20>(u0, u4),
                    _mm256_permute2f128_ps::<0x20>(u1, u5),
                    _mm256_permute2f128_ps::<0x20>(u2, u6),
                    _mm256_permute2f128_ps::<0x20>(u3, u7),
                    _mm256_permute2f128_ps::<0x31>(u0, u4),
                    _mm256_permute2f128_ps::<0x31>(u1, u5),
                    _mm256_permute2f128_ps::<0x31>(u2, u6),
                    _mm256_permute2f128_ps::<0x31>(u3, u7),
                ];
                for (k, v) in o.iter().enumerate() {
                    _mm256_storeu_ps(d.add((j0 + k) * ldd + i0), *v);
                }
            }
        }
        for i in 0..rows {
            let from = if i < r8 { c8 } else { 0 };
            for j in from..cols {
                *d.add(j * ldd + i) = *s.add(i * lds + j);
            }
        }
    }

    /// `tanh` of every element, in place, 8 at a time (the same operations
    /// as [`super::tanh`]).
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn tanh_in_place(x: &mut [f32]) {
        let n = x.len();
        let ptr = x.as_mut_ptr();
        let mut i = 0;
        // Two vectors at a time: the polynomials are long dependent chains.
        while i + 16 <= n {
            let a = tanh8(_mm256_loadu_ps(ptr.add(i)));
            let b = tanh8(_mm256_loadu_ps(ptr.add(i + 8)));
            _mm256_storeu_ps(ptr.add(i), a);
            _mm256_storeu_ps(ptr.add(i + 8), b);
            i += 16;
        }
        if i + 8 <= n {
            _mm256_storeu_ps(ptr.add(i), tanh8(_mm256_loadu_ps(ptr.add(i))));
            i += 8;
        }
        if i < n {
            // The last few through the same vector operations.
            let mut pad = [0.0f32; 8];
            pad[..n - i].copy_from_slice(&x[i..]);
            _mm256_storeu_ps(pad.as_mut_ptr(), tanh8(_mm256_loadu_ps(pad.as_ptr())));
            x[i..].copy_from_slice(&pad[..n - i]);
        }
    }

    /// [`super::tanh`] of 8 values.
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn tanh8(a: __m256) -> __m256 {
        let c = &super::TANH;
        let s = |v: f32| _mm256_set1_ps(v);
        // x = max(-c, min(c, a)) with the scalar rule `if c < a { c } else { a }`.
        let x = _mm256_max_ps(s(-c.clamp), _mm256_min_ps(s(c.clamp), a));
        let x2 = _mm256_mul_ps(x, x);
        let mut p = _mm256_fmadd_ps(x2, s(c.alpha[6]), s(c.alpha[5]));
        p = _mm256_fmadd_ps(x2, p, s(c.alpha[4]));
        p = _mm256_fmadd_ps(x2, p, s(c.alpha[3]));
        p = _mm256_fmadd_ps(x2, p, s(c.alpha[2]));
        p = _mm256_fmadd_ps(x2, p, s(c.alpha[1]));
        p = _mm256_fmadd_ps(x2, p, s(c.alpha[0]));
        p = _mm256_mul_ps(x, p);
        let mut q = _mm256_fmadd_ps(x2, s(c.beta[3]), s(c.beta[2]));
        q = _mm256_fmadd_ps(x2, q, s(c.beta[1]));
        q = _mm256_fmadd_ps(x2, q, s(c.beta[0]));
        let t = _mm256_div_ps(p, q);
        _mm256_max_ps(s(-1.0), _mm256_min_ps(s(1.0), t))
    }
}

#[cfg(all(target_arch = "aarch64", target_feature = "neon"))]
mod neon {
    use super::{Gemm, Start, MR};
    use core::arch::aarch64::*;

    /// The whole product: 6 × 16 tiles, then 6 × 4, then scalar columns.
    pub(super) unsafe fn gemm(g: &Gemm) {
        let mut p0 = 0;
        while p0 + 16 <= g.p {
            rows_of::<4>(g, p0);
            p0 += 16;
        }
        while p0 + 4 <= g.p {
            rows_of::<1>(g, p0);
            p0 += 4;
        }
        if p0 < g.p {
            let mut m0 = 0;
            while m0 < g.m {
                let r = 4.min(g.m - m0);
                super::portable::tile(g, m0, r, p0, g.p - p0);
                m0 += r;
            }
        }
    }

    /// Every row block of the `4 * NV` columns from `p0`.
    #[inline(always)]
    unsafe fn rows_of<const NV: usize>(g: &Gemm, p0: usize) {
        let mut m0 = 0;
        while m0 < g.m {
            let r = MR.min(g.m - m0);
            by_rows!(r, tile, [NV]; g, m0, p0);
            m0 += r;
        }
    }

    /// Outputs `m0..m0+R` × `p0..p0+4*NV`, accumulated in registers.
    #[inline(always)]
    unsafe fn tile<const R: usize, const NV: usize>(g: &Gemm, m0: usize, p0: usize) {
        let mut acc = [[vdupq_n_f32(0.0); NV]; R];
        for (r, row) in acc.iter_mut().enumerate() {
            for (v, a) in row.iter_mut().enumerate() {
                let p = p0 + 4 * v;
                *a = match g.init {
                    Start::Zero => vdupq_n_f32(0.0),
                    Start::Row(b) => vld1q_f32(b.add(p)),
                    Start::Keep => vld1q_f32(g.c.add((m0 + r) * g.ldc + p)),
                };
            }
        }
        let mut ap: [*const f32; R] = core::array::from_fn(|r| g.a.add((m0 + r) * g.a_rs));
        let mut brow = g.b.add(p0);
        for _ in 0..g.k {
            let b: [float32x4_t; NV] = core::array::from_fn(|v| vld1q_f32(brow.add(4 * v)));
            for (r, row) in acc.iter_mut().enumerate() {
                let a = vld1q_dup_f32(ap[r]);
                for (v, c) in row.iter_mut().enumerate() {
                    *c = vfmaq_f32(*c, a, b[v]);
                }
                ap[r] = ap[r].add(g.a_cs);
            }
            brow = brow.add(g.ldb);
        }
        for (r, row) in acc.iter().enumerate() {
            let crow = g.c.add((m0 + r) * g.ldc + p0);
            for (v, c) in row.iter().enumerate() {
                vst1q_f32(crow.add(4 * v), *c);
            }
        }
    }

    /// `tanh` of every element, in place, 4 at a time (the same operations
    /// as [`super::tanh`]).
    pub(super) unsafe fn tanh_in_place(x: &mut [f32]) {
        let c = &super::TANH;
        let n4 = x.len() / 4 * 4;
        let ptr = x.as_mut_ptr();
        let s = |v: f32| vdupq_n_f32(v);
        let mut i = 0;
        while i < n4 {
            let a = vld1q_f32(ptr.add(i));
            // `if c < a { c } else { a }`, then `if x < -c { -c } else { x }`
            // (NaN stays NaN, as in the scalar rule).
            let x = vbslq_f32(vcltq_f32(s(c.clamp), a), s(c.clamp), a);
            let x = vbslq_f32(vcltq_f32(x, s(-c.clamp)), s(-c.clamp), x);
            let x2 = vmulq_f32(x, x);
            let mut p = vfmaq_f32(s(c.alpha[5]), x2, s(c.alpha[6]));
            p = vfmaq_f32(s(c.alpha[4]), x2, p);
            p = vfmaq_f32(s(c.alpha[3]), x2, p);
            p = vfmaq_f32(s(c.alpha[2]), x2, p);
            p = vfmaq_f32(s(c.alpha[1]), x2, p);
            p = vfmaq_f32(s(c.alpha[0]), x2, p);
            p = vmulq_f32(x, p);
            let mut q = vfmaq_f32(s(c.beta[2]), x2, s(c.beta[3]));
            q = vfmaq_f32(s(c.beta[1]), x2, q);
            q = vfmaq_f32(s(c.beta[0]), x2, q);
            let t = vdivq_f32(p, q);
            let t = vbslq_f32(vcltq_f32(s(1.0), t), s(1.0), t);
            let t = vbslq_f32(vcltq_f32(t, s(-1.0)), s(-1.0), t);
            vst1q_f32(ptr.add(i), t);
            i += 4;
        }
        for v in x[n4..].iter_mut() {
            *v = super::tanh(*v);
        }
    }
}

/// Coefficients of the rational `tanh`.
struct TanhCoefficients {
    /// Inputs are clamped to `[-clamp, clamp]` (where the result rounds to ±1).
    clamp: f32,
    /// Odd numerator: `x · Σ alpha[i] x^(2i)`.
    alpha: [f32; 7],
    /// Even denominator: `Σ beta[i] x^(2i)`.
    beta: [f32; 4],
}

/// Eigen's `generic_fast_tanh_float` coefficients.
const TANH: TanhCoefficients = TanhCoefficients {
    clamp: 7.905_311,
    alpha: [
        4.893_524_6e-3,
        6.372_619_3e-4,
        1.485_722_4e-5,
        5.122_297e-8,
        -8.604_672e-11,
        2.000_188e-13,
        -2.760_768_5e-16,
    ],
    beta: [4.893_525e-3, 2.268_434_6e-3, 1.185_347_1e-4, 1.198_258_4e-6],
};

/// Largest absolute error of [`tanh`] against the exact hyperbolic tangent
/// (measured 3.39e-7, near 6 ulp of 1, on every 64th `f32` of [-10, 10]; the
/// test checks that grid).
pub const TANH_MAX_ERROR: f32 = 4.0e-7;

/// `tanh(x)` as a rational function, within [`TANH_MAX_ERROR`] of the exact
/// value and in [-1, 1]; NaN stays NaN. Every kernel computes these same
/// operations in this order, so [`tanh_in_place`] gives these bits.
#[inline]
pub fn tanh(a: f32) -> f32 {
    let c = &TANH;
    let x = if c.clamp < a { c.clamp } else { a };
    let x = if x < -c.clamp { -c.clamp } else { x };
    let x2 = x * x;
    let mut p = fma(x2, c.alpha[6], c.alpha[5]);
    p = fma(x2, p, c.alpha[4]);
    p = fma(x2, p, c.alpha[3]);
    p = fma(x2, p, c.alpha[2]);
    p = fma(x2, p, c.alpha[1]);
    p = fma(x2, p, c.alpha[0]);
    p *= x;
    let mut q = fma(x2, c.beta[3], c.beta[2]);
    q = fma(x2, q, c.beta[1]);
    q = fma(x2, q, c.beta[0]);
    let t = p / q;
    let t = if 1.0 < t { 1.0 } else { t };
    if t < -1.0 {
        -1.0
    } else {
        t
    }
}

/// `dst[j·ldd + i] = src[i·lds + j]` for `i < rows`, `j < cols`: the
/// transpose of a row-major `rows × cols` matrix, with the [`kernel`] in use
/// (a copy, so every kernel gives the same result). Panics if a slice is too
/// short.
pub fn transpose(rows: usize, cols: usize, src: &[f32], lds: usize, dst: &mut [f32], ldd: usize) {
    transpose_with(kernel(), rows, cols, src, lds, dst, ldd);
}

/// [`transpose`] with kernel `kern` (one this CPU cannot run: the portable one).
pub fn transpose_with(
    kern: Kernel,
    rows: usize,
    cols: usize,
    src: &[f32],
    lds: usize,
    dst: &mut [f32],
    ldd: usize,
) {
    if rows == 0 || cols == 0 {
        return;
    }
    assert!(
        cols <= lds && (rows - 1) * lds + cols <= src.len(),
        "transpose: source too short"
    );
    assert!(
        rows <= ldd && (cols - 1) * ldd + rows <= dst.len(),
        "transpose: destination too short"
    );
    match kern {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: the bounds are checked above and the CPU has AVX2.
        Kernel::Avx2Fma if has_avx2_fma() => unsafe {
            avx2::transpose(rows, cols, src, lds, dst, ldd)
        },
        _ => {
            for (i, row) in src.chunks(lds).take(rows).enumerate() {
                for (j, v) in row[..cols].iter().enumerate() {
                    dst[j * ldd + i] = *v;
                }
            }
        }
    }
}

/// [`tanh`] of every element of `x`, in place, with the [`kernel`] in use.
pub fn tanh_in_place(x: &mut [f32]) {
    tanh_in_place_with(kernel(), x);
}

/// [`tanh_in_place`] with kernel `kern` (one this CPU cannot run: the
/// portable one).
pub fn tanh_in_place_with(kern: Kernel, x: &mut [f32]) {
    match kern {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: the CPU has AVX2 and FMA.
        Kernel::Avx2Fma if has_avx2_fma() => unsafe { avx2::tanh_in_place(x) },
        #[cfg(all(target_arch = "aarch64", target_feature = "neon"))]
        // SAFETY: NEON is part of the target.
        Kernel::Neon => unsafe { neon::tanh_in_place(x) },
        _ => portable::tanh_in_place(x),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_pcg::Pcg64Mcg;

    fn kernels() -> impl Iterator<Item = Kernel> {
        [Kernel::Portable, Kernel::Avx2Fma, Kernel::Neon]
            .into_iter()
            .filter(|k| k.available())
    }

    /// The product by the definition: each output's terms added in order.
    #[allow(clippy::too_many_arguments)]
    fn reference(
        m: usize,
        k: usize,
        p: usize,
        a: &Left<'_>,
        b: &[f32],
        ldb: usize,
        c: &mut [f32],
        ldc: usize,
        init: &Init<'_>,
    ) {
        for i in 0..m {
            for j in 0..p {
                let mut s = match init {
                    Init::Zero => 0.0,
                    Init::Row(r) => r[j],
                    Init::Keep => c[i * ldc + j],
                };
                for kk in 0..k {
                    let av = a.data[i * a.row_stride + kk * a.col_stride];
                    s = fma(av, b[kk * ldb + j], s);
                }
                c[i * ldc + j] = s;
            }
        }
    }

    #[test]
    fn every_kernel_gives_the_definitions_bits_on_random_shapes() {
        let mut rng = Pcg64Mcg::seed_from_u64(11);
        let mut checked = 0;
        for case in 0..300 {
            let m = rng.random_range(1..40usize);
            let k = rng.random_range(0..70usize);
            let p = rng.random_range(1..70usize);
            let transposed = case % 2 == 1;
            let (lda, a_len) = if transposed {
                (m + 3, k * (m + 3))
            } else {
                (k + 1, m * (k + 1))
            };
            let av: Vec<f32> = (0..a_len.max(1))
                .map(|_| rng.random_range(-2.0..2.0))
                .collect();
            let ldb = p + (case % 3);
            let bv: Vec<f32> = (0..(k * ldb).max(1))
                .map(|_| rng.random_range(-2.0..2.0))
                .collect();
            let ldc = p + (case % 5);
            let c0: Vec<f32> = (0..m * ldc).map(|_| rng.random_range(-1.0..1.0)).collect();
            let row: Vec<f32> = (0..p).map(|_| rng.random_range(-1.0..1.0)).collect();
            let a = if transposed {
                Left::transposed(&av, lda)
            } else {
                Left::rows(&av, lda)
            };
            let init = match case % 3 {
                0 => Init::Zero,
                1 => Init::Row(&row),
                _ => Init::Keep,
            };
            let mut want = c0.clone();
            reference(m, k, p, &a, &bv, ldb, &mut want, ldc, &init);
            for kern in kernels() {
                let mut got = c0.clone();
                gemm_with(kern, m, k, p, a, &bv, ldb, &mut got, ldc, init);
                let same = got
                    .iter()
                    .zip(&want)
                    .all(|(x, y)| x.to_bits() == y.to_bits());
                assert!(
                    same,
                    "{} differs at m {m} k {k} p {p} case {case}",
                    kern.name()
                );
                checked += 1;
            }
        }
        assert!(checked >= 300);
    }

    #[test]
    fn a_product_over_chunks_of_the_reduction_equals_one_over_all() {
        // dW = X^T dZ over 10 samples at once, and as 4 + 6 with Keep.
        let mut rng = Pcg64Mcg::seed_from_u64(3);
        let (n, i, j) = (10, 13, 21);
        let x: Vec<f32> = (0..n * i).map(|_| rng.random_range(-1.0..1.0)).collect();
        let dz: Vec<f32> = (0..n * j).map(|_| rng.random_range(-1.0..1.0)).collect();
        for kern in kernels() {
            let mut whole = vec![0.0; i * j];
            gemm_with(
                kern,
                i,
                n,
                j,
                Left::transposed(&x, i),
                &dz,
                j,
                &mut whole,
                j,
                Init::Zero,
            );
            let mut parts = vec![0.0; i * j];
            gemm_with(
                kern,
                i,
                4,
                j,
                Left::transposed(&x, i),
                &dz,
                j,
                &mut parts,
                j,
                Init::Zero,
            );
            let (x2, dz2) = (&x[4 * i..], &dz[4 * j..]);
            gemm_with(
                kern,
                i,
                6,
                j,
                Left::transposed(x2, i),
                dz2,
                j,
                &mut parts,
                j,
                Init::Keep,
            );
            assert_eq!(whole, parts, "{}", kern.name());
            assert!(whole.iter().any(|v| *v != 0.0));
        }
    }

    #[test]
    fn every_kernel_transposes_like_the_definition() {
        let mut rng = Pcg64Mcg::seed_from_u64(17);
        for _ in 0..60 {
            let (rows, cols) = (rng.random_range(1..40usize), rng.random_range(1..40usize));
            let (lds, ldd) = (
                cols + rng.random_range(0..3usize),
                rows + rng.random_range(0..3usize),
            );
            let src: Vec<f32> = (0..rows * lds)
                .map(|_| rng.random_range(-1.0..1.0))
                .collect();
            let mut want = vec![f32::NAN; cols * ldd];
            for i in 0..rows {
                for j in 0..cols {
                    want[j * ldd + i] = src[i * lds + j];
                }
            }
            for kern in kernels() {
                let mut got = vec![f32::NAN; cols * ldd];
                transpose_with(kern, rows, cols, &src, lds, &mut got, ldd);
                let same = got
                    .iter()
                    .zip(&want)
                    .all(|(a, b)| a.to_bits() == b.to_bits());
                assert!(same, "{} at {rows} x {cols}", kern.name());
            }
        }
    }

    #[test]
    #[should_panic(expected = "B too short")]
    fn a_short_operand_is_refused() {
        let a = [1.0; 6];
        let b = [1.0; 5];
        let mut c = [0.0; 6];
        gemm(2, 3, 2, Left::rows(&a, 3), &b, 2, &mut c, 2, Init::Zero);
    }

    #[test]
    fn tanh_is_within_its_bound_of_the_exact_value_and_never_past_one() {
        let mut worst = 0.0f64;
        let mut n = 0u64;
        // Every 64th float of [0, 10] and the decades below.
        let top = 10.0f32.to_bits();
        let mut bits = 0u32;
        while bits <= top {
            let x = f32::from_bits(bits);
            for x in [x, -x] {
                let t = tanh(x);
                assert!((-1.0..=1.0).contains(&t), "tanh({x}) = {t}");
                let err = (t as f64 - libm::tanh(x as f64)).abs();
                worst = worst.max(err);
                n += 1;
            }
            bits += 64;
        }
        for x in [f32::MAX, 1e10, 20.0, f32::INFINITY] {
            assert!(tanh(x) > 1.0 - TANH_MAX_ERROR && tanh(x) <= 1.0);
            assert_eq!(tanh(-x), -tanh(x));
        }
        assert!(tanh(f32::NAN).is_nan());
        assert!(n > 10_000_000);
        std::println!("tanh: worst absolute error {worst:e} over {n} inputs");
        assert!(worst <= TANH_MAX_ERROR as f64, "worst error {worst:e}");
        // The bound is tight enough to mean something.
        assert!(
            worst > TANH_MAX_ERROR as f64 / 10.0,
            "worst error {worst:e}"
        );
    }

    #[test]
    fn every_kernel_gives_the_scalar_tanh_bits() {
        let mut rng = Pcg64Mcg::seed_from_u64(5);
        let mut x: Vec<f32> = (0..4099).map(|_| rng.random_range(-12.0..12.0)).collect();
        x.extend([
            0.0,
            -0.0,
            1e-5,
            -3e-4,
            0.0004,
            7.905_311,
            -7.905_311,
            8.0,
            f32::NAN,
        ]);
        x.extend([f32::INFINITY, f32::NEG_INFINITY, 1e-40, -1e-40]);
        let want: Vec<f32> = x.iter().map(|v| tanh(*v)).collect();
        for kern in kernels() {
            let mut got = x.clone();
            tanh_in_place_with(kern, &mut got);
            for (i, (g, w)) in got.iter().zip(&want).enumerate() {
                assert!(
                    g.to_bits() == w.to_bits(),
                    "{}: tanh({}) = {g} not {w}",
                    kern.name(),
                    x[i]
                );
            }
        }
    }
}
