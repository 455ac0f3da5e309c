//! The correction buffer `B`: a ring of the last `K` labelled pairs.

use heapless::HistoryBuf;
use rand::{Rng, RngExt};

/// One labelled pair `(s, y)`: the state (or latent) and its corrected label.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Correction<const S: usize, const A: usize> {
    /// State or latent vector the action was computed from.
    pub state: [f32; S],
    /// Label `y = clip(a + e*h)`.
    pub label: [f32; A],
}

/// Ring of capacity `K`: appending to a full buffer drops the oldest pair.
/// Mini-batches are drawn uniformly *with replacement*.
pub struct CorrectionBuffer<const S: usize, const A: usize, const K: usize> {
    ring: HistoryBuf<Correction<S, A>, K>,
    /// Pairs ever appended (not capped at `K`).
    pub appended: u64,
}

impl<const S: usize, const A: usize, const K: usize> Default for CorrectionBuffer<S, A, K> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const S: usize, const A: usize, const K: usize> CorrectionBuffer<S, A, K> {
    /// An empty buffer.
    pub const fn new() -> Self {
        CorrectionBuffer {
            ring: HistoryBuf::new(),
            appended: 0,
        }
    }

    /// Capacity `K`.
    pub const fn capacity(&self) -> usize {
        K
    }

    /// Pairs held now (at most `K`).
    pub fn len(&self) -> usize {
        self.ring.len()
    }

    /// True when no pair is held.
    pub fn is_empty(&self) -> bool {
        self.ring.is_empty()
    }

    /// Appends a pair, dropping the oldest when full.
    pub fn push(&mut self, c: Correction<S, A>) {
        self.ring.write(c);
        self.appended += 1;
    }

    /// Removes every pair.
    pub fn clear(&mut self) {
        self.ring.clear();
        self.appended = 0;
    }

    /// Draws one pair uniformly (with replacement); `None` when empty.
    pub fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> Option<&Correction<S, A>> {
        let n = self.ring.len();
        if n == 0 {
            return None;
        }
        let i = rng.random_range(0..n as u32) as usize;
        self.ring.as_slice().get(i)
    }

    /// Rebuilds the buffer from its pairs oldest first and its `appended`
    /// count so that the ring's slots (and hence sampling) are exactly those
    /// of the buffer they were read from. `pairs` holds at most `K` items.
    pub(crate) fn restore(
        &mut self,
        pairs: impl ExactSizeIterator<Item = Correction<S, A>>,
        appended: u64,
    ) {
        self.ring.clear();
        let n = pairs.len();
        if n == K && K > 0 {
            // A full ring writes slot `appended % K` next; pad so ours does too.
            let pad = (appended % K as u64) as usize;
            let filler = Correction {
                state: [0.0; S],
                label: [0.0; A],
            };
            for _ in 0..pad {
                self.ring.write(filler);
            }
        }
        for p in pairs {
            self.ring.write(p);
        }
        self.appended = appended;
    }

    /// The pairs from oldest to newest.
    pub fn iter_oldest_first(&self) -> impl Iterator<Item = &Correction<S, A>> {
        self.ring.oldest_ordered()
    }
}
