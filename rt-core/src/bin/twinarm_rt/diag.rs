//! Diagnostics from inside the step loop, which never wait on a pipe: a
//! line is formatted into a fixed buffer (no allocation) and written to
//! stderr (or stdout) only when `poll` says the descriptor takes it now; a
//! pipe that says so takes up to `PIPE_BUF` bytes in one write without
//! blocking, and a line is shorter. A line that cannot go now is dropped and
//! counted; repeated failures (a send to the host, a receive) are said once
//! and counted. [`summary`] says the counts after the loop, where waiting on
//! a pipe is harmless.

use core::fmt::Write as _;
use core::sync::atomic::{AtomicU64, Ordering};

/// Longest line, bytes (below `PIPE_BUF`, 4096 on Linux).
const LINE: usize = 512;

/// Lines dropped because the descriptor could not take them at once.
static DROPPED: AtomicU64 = AtomicU64::new(0);
/// Sends to the host that failed.
pub(crate) static SEND_FAILURES: AtomicU64 = AtomicU64::new(0);
/// Receives from the host that failed.
pub(crate) static RECEIVE_FAILURES: AtomicU64 = AtomicU64::new(0);

/// A fixed buffer as a `fmt::Write` that cuts what does not fit.
struct Line {
    buf: [u8; LINE],
    len: usize,
}

impl core::fmt::Write for Line {
    fn write_str(&mut self, s: &str) -> core::fmt::Result {
        let room = LINE - 1 - self.len;
        let n = s.len().min(room);
        self.buf[self.len..self.len + n].copy_from_slice(&s.as_bytes()[..n]);
        self.len += n;
        Ok(())
    }
}

/// Writes `bytes` to `fd` if it takes them now; false (and nothing written) if not.
fn write_now(fd: libc::c_int, bytes: &[u8]) -> bool {
    let mut p = libc::pollfd {
        fd,
        events: libc::POLLOUT,
        revents: 0,
    };
    // SAFETY: `p` is one valid pollfd for the call; a zero timeout never waits.
    let ready = unsafe { libc::poll(&mut p, 1, 0) };
    if ready != 1 || p.revents & libc::POLLOUT == 0 {
        return false;
    }
    // SAFETY: `bytes` is valid for `bytes.len()` bytes for the call.
    let n = unsafe { libc::write(fd, bytes.as_ptr().cast(), bytes.len()) };
    n == bytes.len() as isize
}

fn say_on(fd: libc::c_int, prefix: &str, args: core::fmt::Arguments<'_>) {
    let mut line = Line { buf: [0; LINE], len: 0 };
    let _ = line.write_str(prefix);
    let _ = line.write_fmt(args);
    line.buf[line.len] = b'\n';
    if !write_now(fd, &line.buf[..=line.len]) {
        DROPPED.fetch_add(1, Ordering::Relaxed);
    }
}

/// One `twinarm-rt: ...` line on stderr, now or never (counted).
pub(crate) fn say(args: core::fmt::Arguments<'_>) {
    say_on(libc::STDERR_FILENO, "twinarm-rt: ", args);
}

/// One line on stdout (the loop statistics on request), now or never (counted).
pub(crate) fn print(args: core::fmt::Arguments<'_>) {
    say_on(libc::STDOUT_FILENO, "", args);
}

/// A failure counted in `counter`: said the first time only.
pub(crate) fn failure(counter: &AtomicU64, args: core::fmt::Arguments<'_>) {
    if counter.fetch_add(1, Ordering::Relaxed) == 0 {
        say(args);
    }
}

/// What the loop did not say as it went (after the loop; may wait on the pipe).
pub(crate) fn summary() -> Option<String> {
    let (send, receive, dropped) = (
        SEND_FAILURES.load(Ordering::Relaxed),
        RECEIVE_FAILURES.load(Ordering::Relaxed),
        DROPPED.load(Ordering::Relaxed),
    );
    (send + receive + dropped > 0).then(|| {
        format!(
            "{send} sends to the host and {receive} receives from it failed (each kind said the first time); \
             {dropped} diagnostic lines dropped (the output pipe was full)"
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_line_longer_than_the_buffer_is_cut_not_overrun() {
        let mut line = Line { buf: [0; LINE], len: 0 };
        let long = "x".repeat(3 * LINE);
        let _ = line.write_str(&long);
        assert_eq!(line.len, LINE - 1);
    }

    #[test]
    fn a_full_pipe_drops_the_line_and_never_waits() {
        let mut fds = [0; 2];
        // SAFETY: `fds` has room for the two descriptors.
        assert_eq!(unsafe { libc::pipe(fds.as_mut_ptr()) }, 0);
        let chunk = [b'x'; 256];
        let mut wrote = 0_usize;
        // nobody reads: the pipe fills, and then no write is made (a blocking write would hang here)
        while write_now(fds[1], &chunk) {
            wrote += chunk.len();
            assert!(wrote < 1 << 24, "the pipe never filled");
        }
        assert!(wrote >= 4096, "{wrote}");
        assert!(!write_now(fds[1], b"late\n"));
        // SAFETY: both descriptors are open and ours.
        unsafe {
            libc::close(fds[0]);
            libc::close(fds[1]);
        }
    }
}
