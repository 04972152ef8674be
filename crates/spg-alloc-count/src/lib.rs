//! Counts heap allocations, for the tests and benchmarks that check that a step allocates
//! nothing once its buffers exist.
//!
//! A test or bench binary installs [`Counting`] as its global allocator and wraps the code it
//! measures in [`allocations_during`]. Only the calling thread's allocations are counted: the
//! test harness's own thread allocates while a test runs (its output and its result channel),
//! and on a loaded machine those allocations used to land inside the measured steps.
//!
//! Dev-only and without dependencies; no library of the project depends on it.

// A global allocator is an `unsafe impl GlobalAlloc`; this one forwards to `System`.
#![allow(unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

/// The system allocator, counting the allocations and reallocations of threads inside
/// [`allocations_during`].
///
/// ```
/// #[global_allocator]
/// static GLOBAL: spg_alloc_count::Counting = spg_alloc_count::Counting;
///
/// fn main() {
///     let (v, n) = spg_alloc_count::allocations_during(|| vec![0.0_f64; 7]);
///     assert_eq!((v.len(), n), (7, 1));
/// }
/// ```
pub struct Counting;

thread_local! {
    // `const` and without `Drop`: reading them never allocates, so the allocator may.
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static COUNT: Cell<usize> = const { Cell::new(0) };
}

fn count() {
    if COUNTING.with(Cell::get) {
        COUNT.with(|c| c.set(c.get() + 1));
    }
}

// SAFETY: every call is forwarded unchanged to `System`; counting touches only thread-locals
// that never allocate.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: the caller's contract is `System`'s.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from `System` through this allocator.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        // SAFETY: as for `dealloc`.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Runs `f` and returns its result with the number of heap allocations (and reallocations)
/// this thread made meanwhile. Counts nothing unless [`Counting`] is the global allocator.
pub fn allocations_during<R>(f: impl FnOnce() -> R) -> (R, usize) {
    let was = COUNTING.with(|c| c.replace(true));
    let before = COUNT.with(Cell::get);
    let result = f();
    let after = COUNT.with(Cell::get);
    COUNTING.with(|c| c.set(was));
    (result, after - before)
}
