//! The process's real-time set-up and its clock: memory locked, SCHED_FIFO
//! where permitted (and a plain message where not), absolute deadlines on
//! CLOCK_MONOTONIC, termination and statistics signals.

use core::sync::atomic::{AtomicBool, Ordering};

/// Set by SIGINT / SIGTERM.
pub(crate) static TERMINATE: AtomicBool = AtomicBool::new(false);
/// Set by SIGUSR1: print the loop statistics.
pub(crate) static REPORT: AtomicBool = AtomicBool::new(false);

extern "C" fn on_terminate(_: libc::c_int) {
    TERMINATE.store(true, Ordering::SeqCst);
}

extern "C" fn on_report(_: libc::c_int) {
    REPORT.store(true, Ordering::SeqCst);
}

/// Installs the signal handlers (they only store to an atomic).
pub(crate) fn install_signal_handlers() {
    let term = on_terminate as extern "C" fn(libc::c_int) as libc::sighandler_t;
    let report = on_report as extern "C" fn(libc::c_int) as libc::sighandler_t;
    // SAFETY: the handlers are async-signal-safe (one atomic store each).
    unsafe {
        libc::signal(libc::SIGINT, term);
        libc::signal(libc::SIGTERM, term);
        libc::signal(libc::SIGUSR1, report);
    }
}

/// Holds the CPUs' wake-up latency at 0 us for as long as the process
/// lives: the kernel's PM QoS request (`/dev/cpu_dma_latency`, the value
/// written as a binary `i32`, in force while the file stays open), so an
/// idle core is not put in a deep C-state that the loop's wake-up must leave
/// first. cyclictest does the same. The file is opened once, before the loop,
/// and never closed (its descriptor is left to the process's end).
fn hold_wake_up_latency() -> String {
    use std::io::Write;
    match std::fs::OpenOptions::new().write(true).open("/dev/cpu_dma_latency") {
        Ok(mut f) => match f.write_all(&0_i32.to_ne_bytes()) {
            Ok(()) => {
                // the request lasts while the file is open: for the process's life
                core::mem::forget(f);
                "CPU wake-up latency held at 0 us (/dev/cpu_dma_latency)".to_owned()
            }
            Err(e) => format!("CPU wake-up latency not held: writing /dev/cpu_dma_latency failed ({e})"),
        },
        Err(e) => format!(
            "CPU wake-up latency not held: /dev/cpu_dma_latency cannot be opened ({e}); idle cores may wake late"
        ),
    }
}

/// Locks memory, holds the CPUs' wake-up latency at 0 and asks for
/// SCHED_FIFO at `priority`; returns one line per step saying what was
/// granted.
pub(crate) fn make_realtime(priority: i32) -> Vec<String> {
    let mut notes = Vec::new();
    notes.push(hold_wake_up_latency());
    // SAFETY: mlockall has no memory-safety preconditions.
    let r = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
    if r == 0 {
        notes.push("memory locked (mlockall)".to_owned());
    } else {
        notes.push(format!(
            "memory not locked: mlockall failed ({}); page faults may add latency",
            std::io::Error::last_os_error()
        ));
    }
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: `param` is a valid sched_param for the call's duration.
    let r = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
    if r == 0 {
        notes.push(format!("scheduling SCHED_FIFO priority {priority}"));
    } else {
        notes.push(format!(
            "not real-time: SCHED_FIFO refused ({}); running with normal scheduling (needs CAP_SYS_NICE or rtprio)",
            std::io::Error::last_os_error()
        ));
    }
    notes
}

/// CLOCK_MONOTONIC now, nanoseconds.
pub(crate) fn now_ns() -> u64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: `ts` is a valid timespec to write.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    (ts.tv_sec as u64)
        .saturating_mul(1_000_000_000)
        .saturating_add(ts.tv_nsec as u64)
}

/// Sleeps until CLOCK_MONOTONIC reaches `deadline_ns` (absolute; EINTR resumes).
pub(crate) fn sleep_until(deadline_ns: u64) {
    let ts = libc::timespec {
        tv_sec: (deadline_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (deadline_ns % 1_000_000_000) as libc::c_long,
    };
    loop {
        // SAFETY: `ts` is valid; the remainder pointer may be null with TIMER_ABSTIME.
        let r =
            unsafe { libc::clock_nanosleep(libc::CLOCK_MONOTONIC, libc::TIMER_ABSTIME, &ts, core::ptr::null_mut()) };
        if r != libc::EINTR || TERMINATE.load(Ordering::Relaxed) {
            return;
        }
    }
}
