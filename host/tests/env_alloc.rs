//! One environment step allocates nothing (a counting global allocator).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

mod alloc_common;
mod env_common;

use core::sync::atomic::Ordering;

use alloc_common::{ALLOCATIONS, COUNTING};
use env_common::{env, random_action};
use twinarm_host::env::{Curriculum, StartMode};

#[test]
fn steps_and_resets_allocate_nothing() {
    for c in Curriculum::ALL {
        let mut e = env(c, StartMode::Adaptive);
        e.reset(1).unwrap();
        let mut ep = 1;
        COUNTING.store(true, Ordering::Relaxed);
        for k in 0..2000 {
            let mut a = random_action(k);
            a[6] = u8::from(c == Curriculum::Place);
            let s = e.step(&a).unwrap();
            if s.done {
                ep += 1;
                e.reset(ep).unwrap();
            }
        }
        COUNTING.store(false, Ordering::Relaxed);
        assert_eq!(ALLOCATIONS.load(Ordering::Relaxed), 0, "{c:?}: {ep} episodes");
    }
}
