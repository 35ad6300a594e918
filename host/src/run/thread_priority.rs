//! Real-time scheduling for the host's part of the servo loop. The relay
//! (each core step waits for its answer) asks for SCHED_FIFO below the
//! core's priority; the emulators, standing in for a controller and a
//! gripper with real-time firmware, are started from a thread that holds
//! SCHED_FIFO for the moment, so their threads inherit it. Where it is not
//! permitted, the note says so and everything runs with normal scheduling.

/// The relay thread's SCHED_FIFO priority (the core runs at 80).
pub const RELAY_PRIORITY: i32 = 70;
/// The emulators' threads' SCHED_FIFO priority.
pub const EMULATOR_PRIORITY: i32 = 60;

fn set_this_thread(policy: libc::c_int, priority: i32) -> Result<(), std::io::Error> {
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: pthread_self is always valid for the calling thread; `param` lives for the call.
    let r = unsafe { libc::pthread_setschedparam(libc::pthread_self(), policy, &param) };
    if r == 0 {
        Ok(())
    } else {
        Err(std::io::Error::from_raw_os_error(r))
    }
}

/// Puts the calling thread on SCHED_FIFO at `priority`; the note says what happened.
pub fn make_this_thread_realtime(what: &str, priority: i32) -> String {
    match set_this_thread(libc::SCHED_FIFO, priority) {
        Ok(()) => format!("{what}: SCHED_FIFO priority {priority}"),
        Err(e) => {
            format!("{what}: not real-time, SCHED_FIFO refused ({e}); normal scheduling (needs CAP_SYS_NICE or rtprio)")
        }
    }
}

/// Runs `start` (which spawns threads) with the calling thread on SCHED_FIFO
/// at `priority`, so the threads it spawns inherit it; then returns the
/// calling thread to normal scheduling. Returns `start`'s result and a note.
pub fn spawn_realtime<T>(what: &str, priority: i32, start: impl FnOnce() -> T) -> (T, String) {
    let note = make_this_thread_realtime(what, priority);
    let out = start();
    let _ = set_this_thread(libc::SCHED_OTHER, 0);
    (out, note)
}
