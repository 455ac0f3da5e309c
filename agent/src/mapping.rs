//! Feedback mapping: which correction vector `h` each teacher signal means.
//!
//! Data, not code: a table of up to [`MAX_SIGNALS`] entries, each a vector
//! over the action dimensions with values in {-1, 0, +1}. The held signals'
//! vectors are summed and each dimension clamped to [-1, 1].

use serde::{Deserialize, Serialize};

/// Most signals a mapping can name (the bits of `TeacherSignals::held`).
pub const MAX_SIGNALS: usize = 16;
/// Most action dimensions a mapping can address.
pub const MAX_DIMS: usize = 8;

/// A table from signal index to correction vector.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct FeedbackMapping {
    /// Number of action dimensions.
    pub dims: u8,
    /// Number of signals in the table.
    pub signals: u8,
    /// `table[s][d]`: the h_d that signal `s` asks for.
    pub table: [[i8; MAX_DIMS]; MAX_SIGNALS],
}

impl FeedbackMapping {
    /// The decoupled mapping of original COACH: signal `2d` → h_d = +1,
    /// signal `2d + 1` → h_d = -1.
    pub const fn decoupled(dims: usize) -> Self {
        let mut table = [[0i8; MAX_DIMS]; MAX_SIGNALS];
        let mut d = 0;
        while d < dims {
            table[2 * d][d] = 1;
            table[2 * d + 1][d] = -1;
            d += 1;
        }
        FeedbackMapping {
            dims: dims as u8,
            signals: (2 * dims) as u8,
            table,
        }
    }

    /// The paper's coupled Car Racing mapping over (steer, gas, brake):
    /// signal 0 forward (0, +1, -1), 1 back (0, -1, +1), 2 left (-1, -1, 0),
    /// 3 right (+1, -1, 0).
    pub const fn car_racing_coupled() -> Self {
        let mut table = [[0i8; MAX_DIMS]; MAX_SIGNALS];
        table[0] = [0, 1, -1, 0, 0, 0, 0, 0];
        table[1] = [0, -1, 1, 0, 0, 0, 0, 0];
        table[2] = [-1, -1, 0, 0, 0, 0, 0, 0];
        table[3] = [1, -1, 0, 0, 0, 0, 0, 0];
        FeedbackMapping {
            dims: 3,
            signals: 4,
            table,
        }
    }

    /// Writes the correction for the held signal set into `h[..dims]`;
    /// returns true if any dimension is non-zero.
    pub fn correction(&self, held: u32, h: &mut [f32]) -> bool {
        let dims = self.dims as usize;
        let mut acc = [0i32; MAX_DIMS];
        for s in 0..self.signals as usize {
            if held & (1 << s) != 0 {
                for (a, t) in acc.iter_mut().zip(self.table[s].iter()).take(dims) {
                    *a += *t as i32;
                }
            }
        }
        let mut any = false;
        for (hd, a) in h.iter_mut().zip(acc.iter()).take(dims) {
            let v = (*a).clamp(-1, 1);
            *hd = v as f32;
            any |= v != 0;
        }
        any
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decoupled_and_coupled_tables() {
        let m = FeedbackMapping::decoupled(2);
        let mut h = [0.0; 2];
        assert!(m.correction(0b0110, &mut h));
        assert_eq!(h, [-1.0, 1.0]);
        assert!(!m.correction(0b0011, &mut h), "opposite signals cancel");
        let c = FeedbackMapping::car_racing_coupled();
        let mut h = [0.0; 3];
        c.correction(0b0001, &mut h);
        assert_eq!(h, [0.0, 1.0, -1.0]);
        c.correction(0b1000, &mut h);
        assert_eq!(h, [1.0, -1.0, 0.0]);
        c.correction(0b1001, &mut h);
        assert_eq!(h, [1.0, 0.0, -1.0]);
    }
}
