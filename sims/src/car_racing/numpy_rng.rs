//! numpy's `SeedSequence` → `PCG64` → `Generator.uniform`, bit for bit.
//!
//! Gymnasium seeds `reset(seed=s)` with `Generator(PCG64(SeedSequence(s)))`;
//! reproducing its tracks needs the same stream. Written from the published
//! definitions: the SeedSequence entropy-pool hash (O'Neill's "seed_seq_fe"
//! design as adopted by numpy), PCG64 = 128-bit LCG with the XSL-RR output, and
//! the 53-bit double `(next_u64 >> 11) * 2^-53`.

const INIT_A: u32 = 0x43b0_d7e5;
const MULT_A: u32 = 0x931e_8875;
const INIT_B: u32 = 0x8b51_f9dd;
const MULT_B: u32 = 0x58f3_8ded;
const MIX_MULT_L: u32 = 0xca01_f9dd;
const MIX_MULT_R: u32 = 0x4973_f715;
const XSHIFT: u32 = 16;
const POOL_SIZE: usize = 4;

fn hashmix(value: u32, hash_const: &mut u32) -> u32 {
    let mut v = value ^ *hash_const;
    *hash_const = hash_const.wrapping_mul(MULT_A);
    v = v.wrapping_mul(*hash_const);
    v ^ (v >> XSHIFT)
}

fn mix(x: u32, y: u32) -> u32 {
    let r = MIX_MULT_L
        .wrapping_mul(x)
        .wrapping_sub(MIX_MULT_R.wrapping_mul(y));
    r ^ (r >> XSHIFT)
}

/// numpy's `SeedSequence(seed)` for a non-negative integer seed (no spawn key).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SeedSequence {
    pool: [u32; POOL_SIZE],
}

impl SeedSequence {
    /// The sequence numpy builds from the integer `seed`.
    pub fn new(seed: u64) -> Self {
        // The integer as little-endian 32-bit words (0 → [0]).
        let lo = seed as u32;
        let hi = (seed >> 32) as u32;
        let (entropy, n): ([u32; 2], usize) = if hi == 0 { ([lo, 0], 1) } else { ([lo, hi], 2) };
        let entropy = &entropy[..n];
        let mut pool = [0u32; POOL_SIZE];
        let mut hc = INIT_A;
        for (i, p) in pool.iter_mut().enumerate() {
            *p = hashmix(entropy.get(i).copied().unwrap_or(0), &mut hc);
        }
        for i_src in 0..POOL_SIZE {
            for i_dst in 0..POOL_SIZE {
                if i_src != i_dst {
                    let h = hashmix(pool[i_src], &mut hc);
                    pool[i_dst] = mix(pool[i_dst], h);
                }
            }
        }
        // Entropy words beyond the pool size (none for a u64 seed with a pool of 4).
        for &e in entropy.iter().skip(POOL_SIZE) {
            for p in pool.iter_mut() {
                let h = hashmix(e, &mut hc);
                *p = mix(*p, h);
            }
        }
        SeedSequence { pool }
    }

    /// `generate_state(N, uint32)`: writes `out.len()` 32-bit words.
    pub fn generate_state_u32(&self, out: &mut [u32]) {
        let mut hc = INIT_B;
        for (i, o) in out.iter_mut().enumerate() {
            let mut v = self.pool[i % POOL_SIZE];
            v ^= hc;
            hc = hc.wrapping_mul(MULT_B);
            v = v.wrapping_mul(hc);
            v ^= v >> XSHIFT;
            *o = v;
        }
    }

    /// `generate_state(4, uint64)`: pairs of 32-bit words, low word first.
    pub fn generate_state_u64x4(&self) -> [u64; 4] {
        let mut w = [0u32; 8];
        self.generate_state_u32(&mut w);
        let mut out = [0u64; 4];
        for (i, o) in out.iter_mut().enumerate() {
            *o = w[2 * i] as u64 | ((w[2 * i + 1] as u64) << 32);
        }
        out
    }
}

const PCG_MULT: u128 = 0x2360_ed05_1fc6_5da4_4385_df64_9fcc_f645;

/// numpy's `PCG64` bit generator (PCG XSL-RR 128/64).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Pcg64 {
    state: u128,
    inc: u128,
}

impl Pcg64 {
    /// `PCG64(SeedSequence(seed))`.
    pub fn from_seed(seed: u64) -> Self {
        let s = SeedSequence::new(seed).generate_state_u64x4();
        let initstate = ((s[0] as u128) << 64) | s[1] as u128;
        let initseq = ((s[2] as u128) << 64) | s[3] as u128;
        Self::from_state_seq(initstate, initseq)
    }

    /// `pcg64_srandom_r(initstate, initseq)`.
    pub fn from_state_seq(initstate: u128, initseq: u128) -> Self {
        let mut r = Pcg64 {
            state: 0,
            inc: (initseq << 1) | 1,
        };
        r.step();
        r.state = r.state.wrapping_add(initstate);
        r.step();
        r
    }

    #[inline]
    fn step(&mut self) {
        self.state = self.state.wrapping_mul(PCG_MULT).wrapping_add(self.inc);
    }

    /// The next 64 random bits.
    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        self.step();
        let s = self.state;
        let x = ((s >> 64) as u64) ^ (s as u64);
        x.rotate_right((s >> 122) as u32)
    }

    /// A double in [0, 1) with 53 random bits (numpy's `random()`).
    #[inline]
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / 9_007_199_254_740_992.0)
    }

    /// numpy's `Generator.uniform(low, high)`: `low + (high - low) * u`.
    #[inline]
    pub fn uniform(&mut self, low: f64, high: f64) -> f64 {
        low + (high - low) * self.next_f64()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_numpy_values() {
        // numpy 2.x: np.random.default_rng(0).random(2) and default_rng(12345).random().
        let mut g = Pcg64::from_seed(0);
        assert_eq!(g.next_f64(), 0.6369616873214543);
        assert_eq!(g.next_f64(), 0.2697867137638703);
        let mut g = Pcg64::from_seed(12345);
        assert_eq!(g.next_f64(), 0.22733602246716966);
    }
}
