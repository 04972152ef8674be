//! The counter sees the calling thread's allocations and reallocations, and no other thread's.

use std::hint::black_box;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use spg_alloc_count::{Counting, allocations_during};

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn allocations_and_reallocations_of_this_thread_are_counted() {
    let (v, n) = allocations_during(|| {
        let mut v: Vec<u64> = black_box(Vec::with_capacity(1));
        v.extend([1, 2]); // grows: a reallocation
        black_box(v)
    });
    assert_eq!((v.len(), n), (2, 2));
    let (_, n) = allocations_during(|| black_box(3 + 4));
    assert_eq!(n, 0);
}

#[test]
fn another_threads_allocations_are_not_counted() {
    static STARTED: AtomicBool = AtomicBool::new(false);
    static STOP: AtomicBool = AtomicBool::new(false);
    static MADE: AtomicUsize = AtomicUsize::new(0);
    let other = std::thread::spawn(|| {
        while !STOP.load(Ordering::SeqCst) {
            black_box(vec![0u8; 64]);
            MADE.fetch_add(1, Ordering::SeqCst);
            STARTED.store(true, Ordering::SeqCst);
        }
    });
    let ((), n) = allocations_during(|| {
        let from = loop {
            if STARTED.load(Ordering::SeqCst) {
                break MADE.load(Ordering::SeqCst);
            }
            std::hint::spin_loop();
        };
        // Wait until the other thread has allocated 1000 more times.
        while MADE.load(Ordering::SeqCst) < from + 1000 {
            std::hint::spin_loop();
        }
    });
    STOP.store(true, Ordering::SeqCst);
    other.join().unwrap();
    assert_eq!(n, 0, "the other thread's allocations were counted");
}
