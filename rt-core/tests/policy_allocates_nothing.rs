//! The policy path allocates nothing: the int8 forward pass, greedy and
//! sampled actions, encoding and decoding a blob, under a counting global
//! allocator (the same as `step_allocates_nothing.rs`).
//!
//! Only the measuring thread is counted (a thread-local flag), so the test
//! harness' other threads cannot disturb a count; measured sections are
//! serialised, because the counter itself is shared.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]
// A test of std's allocator hooks: std is the point here.
#![allow(clippy::std_instead_of_core, clippy::alloc_instead_of_core)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::hint::black_box;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Mutex, PoisonError};

use twinarm_rt_core::policy::{BLOB_MAX_BYTES, Int8Policy, Pcg32, greedy_action, sample_action};

/// Allocations (alloc, alloc_zeroed, realloc) made while a thread's `COUNTING` is set.
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

/// One measured section at a time (std's Mutex does not allocate to lock).
static MEASURING: Mutex<()> = Mutex::new(());

thread_local! {
    // const-initialised and without a destructor: reading it never allocates
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}

struct CountingAllocator;

impl CountingAllocator {
    fn note(&self) {
        // try_with: the flag may be gone while a thread is being torn down
        if COUNTING.try_with(Cell::get).unwrap_or(false) {
            ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        }
    }
}

// SAFETY: every call is forwarded unchanged to `System`.
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        self.note();
        // SAFETY: the caller upholds `GlobalAlloc::alloc`'s contract.
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        self.note();
        // SAFETY: as for `alloc_zeroed`.
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        self.note();
        // SAFETY: as for `realloc`.
        unsafe { System.realloc(ptr, layout, new_size) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: as for `dealloc`.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;
/// Allocations of `f`, and the smallest over a few runs (a first call may
/// touch lazily initialised state of the harness).
fn allocations_during<R>(f: impl Fn() -> R) -> usize {
    let _one_at_a_time = MEASURING.lock().unwrap_or_else(PoisonError::into_inner);
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    COUNTING.with(|c| c.set(true));
    for _ in 0..3 {
        black_box(f());
    }
    COUNTING.with(|c| c.set(false));
    ALLOCATIONS.load(Ordering::SeqCst) - before
}

fn network() -> Box<Int8Policy> {
    let mut p = Box::new(Int8Policy::ZERO);
    let mut rng = Pcg32::new(5, 0);
    for row in p.l2.weights.iter_mut() {
        row.iter_mut().for_each(|w| *w = rng.next_u32() as i8);
    }
    p.l1.out_scale = [0.01; _];
    p.l2.out_scale = [0.01; _];
    p.l3.out_scale = [0.01; _];
    p
}

#[test]
fn counting_allocator_counts_a_box() {
    assert!(allocations_during(|| Box::new(1_u64)) >= 3);
}

#[test]
fn forward_and_actions_allocate_nothing() {
    let p = network();
    let obs = [0.25_f32; twinarm_shared::OBS_DIM];
    assert_eq!(allocations_during(|| p.forward(black_box(&obs))), 0);
    let logits = p.forward(&obs);
    assert_eq!(allocations_during(|| greedy_action(black_box(&logits))), 0);
    let rng = std::cell::RefCell::new(Pcg32::new(1, 2));
    assert_eq!(allocations_during(|| sample_action(&logits, &mut rng.borrow_mut())), 0);
}

#[test]
fn blob_encode_and_decode_allocate_nothing() {
    let p = network();
    let mut buf = vec![0_u8; BLOB_MAX_BYTES];
    let mut target = Box::new(Int8Policy::ZERO);
    let buf = std::cell::RefCell::new(buf.as_mut_slice());
    let target = std::cell::RefCell::new(&mut *target);
    assert_eq!(allocations_during(|| p.encode(&mut buf.borrow_mut()).unwrap()), 0);
    let n = p.encode(&mut buf.borrow_mut()).unwrap();
    assert_eq!(
        allocations_during(|| target.borrow_mut().decode_into(&buf.borrow()[..n]).unwrap()),
        0
    );
    assert_eq!(**target.borrow(), *p);
}
