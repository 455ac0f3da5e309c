//! A lock-free triple buffer: one writer publishes whole values, one reader
//! always sees the newest complete one. Both sides only swap slot indices
//! (one atomic each); nothing allocates after [`triple`].

use std::cell::UnsafeCell;
use std::sync::atomic::{AtomicU8, Ordering};
use std::sync::Arc;

const INDEX: u8 = 0b11;
const FRESH: u8 = 0b100;

struct Shared<T> {
    slots: [UnsafeCell<T>; 3],
    /// Index of the middle slot, plus [`FRESH`] when the writer put a value
    /// there that the reader has not taken.
    middle: AtomicU8,
}

// SAFETY: each slot is accessed by at most one side at a time: the writer
// owns `back`, the reader owns `front`, and the middle slot changes hands only
// through the atomic swap (AcqRel), which orders the writes before the reads.
unsafe impl<T: Send> Sync for Shared<T> {}

/// The writing side (the control thread).
pub struct Writer<T> {
    shared: Arc<Shared<T>>,
    back: u8,
}

/// The reading side (the window thread).
pub struct Reader<T> {
    shared: Arc<Shared<T>>,
    front: u8,
}

/// A triple buffer whose three slots start as copies of `init` (allocate
/// any buffers inside `init` here, once).
pub fn triple<T: Clone + Send>(init: T) -> (Writer<T>, Reader<T>) {
    let shared = Arc::new(Shared {
        slots: [
            UnsafeCell::new(init.clone()),
            UnsafeCell::new(init.clone()),
            UnsafeCell::new(init),
        ],
        middle: AtomicU8::new(1),
    });
    (
        Writer {
            shared: shared.clone(),
            back: 0,
        },
        Reader { shared, front: 2 },
    )
}

impl<T> Writer<T> {
    /// The slot being written (the previous value of some earlier publish).
    pub fn slot(&mut self) -> &mut T {
        // SAFETY: `back` is owned by this writer alone (see `Shared`).
        unsafe { &mut *self.shared.slots[self.back as usize].get() }
    }
    /// Hands the written slot to the reader and takes the middle one back.
    pub fn publish(&mut self) {
        let prev = self.shared.middle.swap(self.back | FRESH, Ordering::AcqRel);
        self.back = prev & INDEX;
    }
}

impl<T> Reader<T> {
    /// Takes the newest published value if there is one; true if it is new.
    pub fn update(&mut self) -> bool {
        if self.shared.middle.load(Ordering::Relaxed) & FRESH == 0 {
            return false;
        }
        let prev = self.shared.middle.swap(self.front, Ordering::AcqRel);
        self.front = prev & INDEX;
        true
    }
    /// The value taken by the last successful [`Reader::update`].
    pub fn get(&self) -> &T {
        // SAFETY: `front` is owned by this reader alone (see `Shared`).
        unsafe { &*self.shared.slots[self.front as usize].get() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reader_sees_the_newest_value_and_nothing_twice() {
        let (mut w, mut r) = triple(0u64);
        assert!(!r.update());
        *w.slot() = 1;
        w.publish();
        *w.slot() = 2;
        w.publish();
        assert!(r.update());
        assert_eq!(*r.get(), 2);
        assert!(!r.update());
        assert_eq!(*r.get(), 2);
        *w.slot() = 3;
        w.publish();
        assert!(r.update());
        assert_eq!(*r.get(), 3);
    }

    #[test]
    fn values_cross_threads_whole() {
        // Each value is an array of one repeated number: a torn read would mix two.
        let (mut w, mut r) = triple([0u64; 64]);
        let t = std::thread::spawn(move || {
            for i in 1..=20_000u64 {
                w.slot().fill(i);
                w.publish();
            }
        });
        let mut last = 0;
        while last < 20_000 {
            if r.update() {
                let v = r.get();
                assert!(v.iter().all(|x| *x == v[0]), "torn value");
                assert!(v[0] > last, "went backwards: {} after {last}", v[0]);
                last = v[0];
            }
        }
        t.join().unwrap();
    }
}
