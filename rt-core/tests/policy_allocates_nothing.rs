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

use std::hint::black_box;
use std::sync::PoisonError;
use std::sync::atomic::Ordering;

use twinarm_rt_core::policy::{BLOB_MAX_BYTES, Int8Policy, Pcg32, greedy_action, sample_action};

#[path = "common/counting_alloc.rs"]
mod counting_alloc;

use counting_alloc::{ALLOCATIONS, COUNTING, MEASURING};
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
    p.l2.set_weights(|_, _| rng.next_u32() as i8);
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
