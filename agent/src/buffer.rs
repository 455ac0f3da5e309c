//! The correction buffer `B`: a ring of the last `K` labelled pairs.

use rand::{Rng, RngExt};

/// One labelled pair `(s, y)`: the state (or latent) and its corrected label.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Correction<const S: usize, const A: usize> {
    /// State or latent vector the action was computed from.
    pub state: [f32; S],
    /// Label `y = clip(a + e*h)`.
    pub label: [f32; A],
}

/// Ring of `capacity()` pairs (at most `K`, set at run time with
/// [`set_capacity`](Self::set_capacity)): appending to a full buffer drops
/// the oldest pair. Mini-batches are drawn uniformly *with replacement*.
/// Every slot is part of the value: nothing allocates.
pub struct CorrectionBuffer<const S: usize, const A: usize, const K: usize> {
    slots: [Correction<S, A>; K],
    len: usize,
    next: usize,
    limit: usize,
    /// Pairs ever appended (not capped at the capacity).
    pub appended: u64,
}

impl<const S: usize, const A: usize, const K: usize> Default for CorrectionBuffer<S, A, K> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const S: usize, const A: usize, const K: usize> CorrectionBuffer<S, A, K> {
    /// An empty buffer of capacity `K` (at least 1).
    pub const fn new() -> Self {
        const { assert!(K > 0, "a correction buffer holds at least one pair") };
        let zero = Correction {
            state: [0.0; S],
            label: [0.0; A],
        };
        CorrectionBuffer {
            slots: [zero; K],
            len: 0,
            next: 0,
            limit: K,
            appended: 0,
        }
    }

    /// Capacity in use (the buffer size `K` of the paper), at most `K`.
    pub const fn capacity(&self) -> usize {
        self.limit
    }

    /// Largest capacity this type holds (`K`).
    pub const fn max_capacity(&self) -> usize {
        K
    }

    /// Sets the capacity in use to `n` (0 or more than `K` means `K`),
    /// keeping the newest pairs that fit, oldest first from slot 0.
    pub fn set_capacity(&mut self, n: usize) {
        let n = if n == 0 || n > K { K } else { n };
        if n == self.limit {
            return;
        }
        if self.len == self.limit && self.len > 0 {
            // Full: the oldest pair is at `next`; move it to slot 0.
            self.slots[..self.len].rotate_left(self.next);
        }
        if self.len > n {
            self.slots.copy_within(self.len - n..self.len, 0);
            self.len = n;
        }
        self.limit = n;
        self.next = self.len % n;
    }

    /// Pairs held now (at most the capacity).
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when no pair is held.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Appends a pair, dropping the oldest when full.
    pub fn push(&mut self, c: Correction<S, A>) {
        self.slots[self.next] = c;
        self.next = (self.next + 1) % self.limit;
        self.len = (self.len + 1).min(self.limit);
        self.appended += 1;
    }

    /// Removes every pair.
    pub fn clear(&mut self) {
        self.len = 0;
        self.next = 0;
        self.appended = 0;
    }

    /// Draws one pair uniformly (with replacement); `None` when empty.
    pub fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> Option<&Correction<S, A>> {
        let n = self.len;
        if n == 0 {
            return None;
        }
        let i = rng.random_range(0..n as u32) as usize;
        self.slots.get(i)
    }

    /// Rebuilds the buffer from its pairs oldest first and its `appended`
    /// count so that the ring's slots (and hence sampling) are exactly those
    /// of the buffer they were read from. Of more pairs than the capacity,
    /// the newest are kept.
    pub(crate) fn restore(
        &mut self,
        pairs: impl ExactSizeIterator<Item = Correction<S, A>>,
        appended: u64,
    ) {
        let total = pairs.len();
        let n = total.min(self.limit);
        let skip = total - n;
        // Pair i of a buffer that appended `appended` pairs sits in slot
        // (appended - n + i) mod capacity once full, slot i before.
        let first = if n == self.limit && n > 0 {
            (appended.wrapping_sub(n as u64) % self.limit as u64) as usize
        } else {
            0
        };
        for (i, p) in pairs.skip(skip).enumerate() {
            self.slots[(first + i) % self.limit] = p;
        }
        self.len = n;
        self.next = (first + n) % self.limit;
        self.appended = appended;
    }

    /// The pairs from oldest to newest.
    pub fn iter_oldest_first(&self) -> impl Iterator<Item = &Correction<S, A>> {
        let split = if self.len == self.limit { self.next } else { 0 };
        self.slots[split..self.len]
            .iter()
            .chain(self.slots[..split].iter())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_pcg::Pcg64Mcg;

    fn pair(v: f32) -> Correction<1, 1> {
        Correction {
            state: [v],
            label: [-v],
        }
    }

    fn oldest_first<const K: usize>(b: &CorrectionBuffer<1, 1, K>) -> [f32; 8] {
        let mut out = [-1.0f32; 8];
        for (o, p) in out.iter_mut().zip(b.iter_oldest_first()) {
            *o = p.state[0];
        }
        out
    }

    #[test]
    fn a_full_ring_drops_the_oldest_at_its_run_time_capacity() {
        let mut b = CorrectionBuffer::<1, 1, 8>::new();
        b.set_capacity(3);
        for v in 0..7 {
            b.push(pair(v as f32));
        }
        assert_eq!((b.len(), b.capacity(), b.appended), (3, 3, 7));
        assert_eq!(&oldest_first(&b)[..3], &[4.0, 5.0, 6.0]);
        assert_eq!(oldest_first(&b)[3], -1.0);
    }

    #[test]
    fn set_capacity_keeps_the_newest_pairs() {
        let mut b = CorrectionBuffer::<1, 1, 8>::new();
        for v in 0..11 {
            b.push(pair(v as f32));
        }
        assert_eq!(
            &oldest_first(&b),
            &[3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0]
        );
        b.set_capacity(3);
        assert_eq!(&oldest_first(&b)[..3], &[8.0, 9.0, 10.0]);
        b.push(pair(11.0));
        assert_eq!(&oldest_first(&b)[..3], &[9.0, 10.0, 11.0]);
        b.set_capacity(0);
        assert_eq!(b.capacity(), 8);
        assert_eq!(&oldest_first(&b)[..3], &[9.0, 10.0, 11.0]);
    }

    #[test]
    fn restore_puts_every_pair_back_in_its_slot() {
        for (cap, n) in [(5usize, 3usize), (5, 5), (5, 13), (8, 21)] {
            let mut a = CorrectionBuffer::<1, 1, 8>::new();
            a.set_capacity(cap);
            for v in 0..n {
                a.push(pair(v as f32));
            }
            let mut b = CorrectionBuffer::<1, 1, 8>::new();
            b.set_capacity(cap);
            let pairs: heapless::Vec<Correction<1, 1>, 8> =
                a.iter_oldest_first().copied().collect();
            b.restore(pairs.into_iter(), a.appended);
            let (mut ra, mut rb) = (Pcg64Mcg::seed_from_u64(3), Pcg64Mcg::seed_from_u64(3));
            for _ in 0..50 {
                assert_eq!(a.sample(&mut ra), b.sample(&mut rb), "cap {cap}, n {n}");
            }
            a.push(pair(100.0));
            b.push(pair(100.0));
            assert_eq!(oldest_first(&a), oldest_first(&b), "cap {cap}, n {n}");
        }
    }
}
