//! A `#![no_std] #![no_main]` binary that links `twinarm-shared` and
//! `twinarm-rt-core`. If either pulled in `std`, std's `panic_impl` would clash
//! with the `#[panic_handler]` below and the build would fail. It is built, not
//! run: `_start` only makes sure the linker keeps code from both crates.
#![no_std]
#![no_main]

use core::hint::black_box;
use core::panic::PanicInfo;

use twinarm_rt_core::{Chain, IkConfig, IkSolver, IkState, PoseTarget};
use twinarm_shared::{JAKA_ZU3, JointVector};

#[panic_handler]
fn panic(_info: &PanicInfo<'_>) -> ! {
    loop {
        core::hint::spin_loop();
    }
}

/// The host's precompiled `core` is built with `panic = "unwind"`, so its
/// unwind tables name this symbol; nothing unwinds here (`panic = "abort"`).
/// Bare-metal targets ship a `core` without it.
#[cfg(not(target_os = "none"))]
#[unsafe(no_mangle)]
pub extern "C" fn rust_eh_personality() {}

/// Entry point; the C runtime's start files are left out of the link.
#[unsafe(no_mangle)]
pub extern "C" fn _start() -> ! {
    let model = black_box(&JAKA_ZU3);
    // twinarm-shared
    black_box(model.validate().is_ok());
    black_box(model.within_limits(&JointVector::ZERO));
    // twinarm-rt-core
    if let Ok(chain) = Chain::new(model) {
        black_box(chain.forward(black_box(&JointVector::ZERO)).tcp.t.x);
        let solver = IkSolver::new(chain, IkConfig::default());
        let target = black_box(PoseTarget::tool_down([0.1, 0.45, 0.05], 0.3));
        black_box(solver.solve_pose(&target, &JointVector::ZERO).is_ok());
        let mut state = IkState::new(JointVector::ZERO);
        black_box(solver.step_pose(&mut state, &target).is_ok());
        black_box(solver.step_position(&mut state, &[0.1, 0.45, 0.05], Some(0.3)).is_ok());
    }
    loop {
        core::hint::spin_loop();
    }
}
