//! The stack a thread that plans needs: plans are big values (32 segments
//! of 64 waypoints, 49 KB), and a debug build copies them through the
//! planner's stack frames, more than a thread's default 2 MB holds. The
//! page's server and execution threads and the tests that plan run with it.

/// Stack of a thread that plans, bytes.
pub const STACK_BYTES: usize = 64 << 20;

/// Runs `f` on a thread with [`STACK_BYTES`] of stack and waits for its
/// value; a panic in `f` goes on on the caller's thread. An error only when
/// the thread cannot be started.
pub fn on_plan_stack<T: Send + 'static>(f: impl FnOnce() -> T + Send + 'static) -> std::io::Result<T> {
    let thread = std::thread::Builder::new().stack_size(STACK_BYTES).spawn(f)?;
    Ok(thread.join().unwrap_or_else(|panic| std::panic::resume_unwind(panic)))
}
