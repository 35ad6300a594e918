//! One environment step allocates nothing (a counting global allocator).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

mod env_common;

use core::alloc::{GlobalAlloc, Layout};
use core::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::alloc::System;

use env_common::{env, random_action};
use twinarm_host::env::{Curriculum, StartMode};

struct Counting;

static COUNTING: AtomicBool = AtomicBool::new(false);
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards to the system allocator, only counting calls.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTING.load(Ordering::Relaxed) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: the caller's layout contract is passed on unchanged.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from `System.alloc` with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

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
