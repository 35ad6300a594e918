//! Real-time scheduling for the host's part of the servo loop. The relay
//! (each core step waits for its answer) asks for SCHED_FIFO below the
//! core's priority, with the process's memory locked; the emulators,
//! standing in for a controller and a gripper with real-time firmware, are
//! started from a thread that holds SCHED_FIFO for the moment, so their
//! threads inherit it. Threads the relay starts that are not real-time (the
//! gripper worker, which waits on Modbus I/O) go back to normal scheduling.
//! Where something is not permitted, the note says so and everything runs
//! with normal scheduling, or unlocked memory.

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

/// Puts the calling thread back on normal scheduling (a thread started by a
/// real-time one inherits its SCHED_FIFO); an error when refused.
pub fn make_this_thread_normal() -> Result<(), std::io::Error> {
    set_this_thread(libc::SCHED_OTHER, 0)
}

/// Locks the process's memory: every page stays resident once touched, so
/// no step of a real-time thread waits on a page brought back from swap or
/// a dropped page of code. `MCL_ONFAULT`: pages are locked as they are first
/// touched, not all at once (the host maps far more than its real-time part
/// uses: models, images, thread stacks); the note says what was granted.
pub fn lock_memory() -> String {
    // SAFETY: mlockall has no memory-safety preconditions.
    let r = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE | libc::MCL_ONFAULT) };
    if r == 0 {
        "memory locked (mlockall, pages locked as they are touched)".to_string()
    } else {
        format!(
            "memory not locked: mlockall failed ({}); page faults may add latency (needs CAP_IPC_LOCK or a memlock limit)",
            std::io::Error::last_os_error()
        )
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
