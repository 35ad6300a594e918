//! The status stream read in the background: the latest message and when it
//! came, for a caller that streams `servo_j` and must not block on the
//! status port ([`StatusMonitor`], a thread), or read by the caller at each
//! step ([`StatusPoller`], no thread). A stream that fails or goes silent is
//! reported, never hidden.

use core::net::SocketAddr;
use core::sync::atomic::{AtomicBool, Ordering};
use core::time::Duration;
use std::net::TcpStream;
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use std::thread::{self, JoinHandle};
use std::time::Instant;

use super::error::JakaError;
use super::splitter::{ObjectReader, ReadError};
use super::status::{RobotStatus, StatusReader};

#[derive(Debug, Default)]
struct Latest {
    status: Option<(RobotStatus, Instant)>,
    /// Why the stream ended, once it has.
    ended: Option<String>,
    messages: u64,
}

fn lock(m: &Mutex<Latest>) -> MutexGuard<'_, Latest> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

/// A background reader of the status stream; dropping it stops it.
#[derive(Debug)]
pub struct StatusMonitor {
    latest: Arc<Mutex<Latest>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl StatusMonitor {
    /// Connects to the status port at `addr` and reads it in a thread; a read
    /// waits at most `timeout` (a silent stream then ends with a timeout).
    pub fn start(addr: SocketAddr, timeout: Duration) -> Result<Self, JakaError> {
        let mut reader = StatusReader::connect(addr, timeout)?;
        let latest = Arc::new(Mutex::new(Latest::default()));
        let stop = Arc::new(AtomicBool::new(false));
        let (l, s) = (Arc::clone(&latest), Arc::clone(&stop));
        let thread = thread::Builder::new()
            .name("jaka-status".into())
            .spawn(move || {
                while !s.load(Ordering::SeqCst) {
                    match reader.next_status() {
                        Ok(st) => {
                            let mut g = lock(&l);
                            g.status = Some((st, Instant::now()));
                            g.messages += 1;
                        }
                        Err(e) => {
                            lock(&l).ended = Some(e.to_string());
                            break;
                        }
                    }
                }
            })
            .map_err(|source| JakaError::Io { addr, source })?;
        Ok(Self {
            latest,
            stop,
            thread: Some(thread),
        })
    }

    /// The latest status and when it arrived (`None` before the first).
    pub fn latest(&self) -> Option<(RobotStatus, Instant)> {
        lock(&self.latest).status.clone()
    }

    /// Messages received so far.
    pub fn messages(&self) -> u64 {
        lock(&self.latest).messages
    }

    /// Why the stream ended (`None` while it runs).
    pub fn ended(&self) -> Option<String> {
        lock(&self.latest).ended.clone()
    }
}

impl Drop for StatusMonitor {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        // the reader wakes within its timeout and sees the flag
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Most status messages one [`StatusPoller::poll`] takes (the controller
/// sends one per 8 ms servo cycle and one per `servo_j`).
pub const MAX_PER_POLL: usize = 64;

/// The status stream read by its caller, without a thread: each
/// [`poll`](Self::poll) takes every message already received (the socket is
/// non-blocking) and keeps the latest. For a loop that answers each servo step
/// itself: the status the controller sent before its reply to a `servo_j` is
/// read in the same step, whatever the machine's load does to other threads.
#[derive(Debug)]
pub struct StatusPoller {
    addr: SocketAddr,
    stream: TcpStream,
    reader: ObjectReader,
    /// The last message's bytes (the buffer kept from one message to the next).
    bytes: Vec<u8>,
    latest: Option<(RobotStatus, Instant)>,
    ended: Option<String>,
    messages: u64,
}

impl StatusPoller {
    /// Connects to the status port at `addr` (within `connect_timeout`).
    pub fn connect(addr: SocketAddr, connect_timeout: Duration) -> Result<Self, JakaError> {
        let stream =
            TcpStream::connect_timeout(&addr, connect_timeout).map_err(|source| JakaError::Connect { addr, source })?;
        stream
            .set_nonblocking(true)
            .map_err(|source| JakaError::Io { addr, source })?;
        Ok(Self {
            addr,
            stream,
            reader: ObjectReader::default(),
            bytes: Vec::with_capacity(4096),
            latest: None,
            ended: None,
            messages: 0,
        })
    }

    /// Takes the messages received so far (at most [`MAX_PER_POLL`], so a
    /// flooding peer cannot hold the caller); the first error ends the stream
    /// (see [`ended`](Self::ended)). Allocates nothing once its buffers
    /// have grown to the largest message, while the controller reports no error.
    pub fn poll(&mut self) {
        for _ in 0..MAX_PER_POLL {
            if self.ended.is_some() {
                break;
            }
            match self.reader.next_available_into(&mut self.stream, &mut self.bytes) {
                Ok(()) => match RobotStatus::from_json(&self.bytes) {
                    Ok(s) => {
                        self.latest = Some((s, Instant::now()));
                        self.messages += 1;
                    }
                    Err(e) => self.ended = Some(e.to_string()),
                },
                Err(ReadError::TimedOut) => break,
                Err(e) => {
                    self.ended = Some(JakaError::from_read(self.addr, "status message", Duration::ZERO, e).to_string());
                }
            }
        }
    }

    /// The latest status and when it was read (`None` before the first).
    pub fn latest(&self) -> Option<&(RobotStatus, Instant)> {
        self.latest.as_ref()
    }

    /// Messages read so far.
    pub fn messages(&self) -> u64 {
        self.messages
    }

    /// Why the stream ended (`None` while it runs).
    pub fn ended(&self) -> Option<&str> {
        self.ended.as_deref()
    }
}
