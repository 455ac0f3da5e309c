//! A counting global allocator that proves the control tick never allocates.
//!
//! Install it in a binary or test with
//! `#[global_allocator] static A: CountingAllocator = CountingAllocator;`.
//! The runtime marks the span of every tick on its own thread; allocations,
//! reallocations and frees made by that thread inside the span are counted
//! per thread, so parallel runs do not mix their counts.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicBool, Ordering};

static INSTALLED: AtomicBool = AtomicBool::new(false);

thread_local! {
    static IN_TICK: Cell<bool> = const { Cell::new(false) };
    static ALLOCS: Cell<u64> = const { Cell::new(0) };
    static FREES: Cell<u64> = const { Cell::new(0) };
}

#[inline]
fn bump(counter: &'static std::thread::LocalKey<Cell<u64>>) {
    let _ = counter.try_with(|c| c.set(c.get() + 1));
}

/// The system allocator plus per-tick counting.
pub struct CountingAllocator;

#[inline]
fn in_tick() -> bool {
    IN_TICK.try_with(|c| c.get()).unwrap_or(false)
}

// SAFETY: forwards every call unchanged to `System`.
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        INSTALLED.store(true, Ordering::Relaxed);
        if in_tick() {
            bump(&ALLOCS);
        }
        System.alloc(layout)
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        INSTALLED.store(true, Ordering::Relaxed);
        if in_tick() {
            bump(&ALLOCS);
        }
        System.alloc_zeroed(layout)
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        if in_tick() {
            bump(&FREES);
        }
        System.dealloc(ptr, layout)
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if in_tick() {
            bump(&ALLOCS);
        }
        System.realloc(ptr, layout, new_size)
    }
}

/// Marks the start of a tick on this thread.
#[inline]
pub fn enter_tick() {
    let _ = IN_TICK.try_with(|c| c.set(true));
}

/// Marks the end of a tick on this thread.
#[inline]
pub fn exit_tick() {
    let _ = IN_TICK.try_with(|c| c.set(false));
}

/// Allocations (and reallocations) counted inside ticks on this thread so far.
pub fn allocations() -> u64 {
    ALLOCS.try_with(|c| c.get()).unwrap_or(0)
}

/// Frees counted inside ticks on this thread so far.
pub fn frees() -> u64 {
    FREES.try_with(|c| c.get()).unwrap_or(0)
}

/// True when [`CountingAllocator`] is the global allocator of this process
/// (checked by making one allocation).
pub fn is_installed() -> bool {
    let b = std::hint::black_box(Box::new(0u64));
    drop(b);
    INSTALLED.load(Ordering::Relaxed)
}
