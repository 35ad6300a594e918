//! The operator's stop, out of band: whoever takes the stop (the page's
//! connection loop) calls [`StopHandle::request`] the moment it arrives (no
//! request queue in between); the relay polls [`StopHandle::requested`] on
//! every core step and the first poll that sees it sends the core its Stop
//! and records the latency from the arrival. Long requests (experiments)
//! poll [`StopHandle::cancelled`] between tasks.

use core::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Mutex, PoisonError};
use std::time::Instant;

/// A stop: asked by the page, seen by the executor; and a cancel for long requests.
#[derive(Debug)]
pub struct StopHandle {
    stop: AtomicBool,
    cancel: AtomicU64,
    arrived: Mutex<Option<Instant>>,
    latency_us: Mutex<Option<f64>>,
}

impl Default for StopHandle {
    fn default() -> Self {
        Self::new()
    }
}

impl StopHandle {
    /// No stop asked.
    pub fn new() -> Self {
        Self {
            stop: AtomicBool::new(false),
            cancel: AtomicU64::new(0),
            arrived: Mutex::new(None),
            latency_us: Mutex::new(None),
        }
    }

    /// Before a motion: no stop pending, no latency measured.
    pub fn arm(&self) {
        *self.arrived.lock().unwrap_or_else(PoisonError::into_inner) = None;
        *self.latency_us.lock().unwrap_or_else(PoisonError::into_inner) = None;
        self.stop.store(false, Ordering::SeqCst);
    }

    /// A stop message arrived at `arrived`: the motion stops and every long request in flight is cancelled.
    pub fn request(&self, arrived: Instant) {
        {
            let mut a = self.arrived.lock().unwrap_or_else(PoisonError::into_inner);
            if a.is_none() {
                *a = Some(arrived);
            }
        }
        self.stop.store(true, Ordering::SeqCst);
        self.cancel.fetch_add(1, Ordering::SeqCst);
    }

    /// The relay's poll: true once a stop was asked; the first true records the latency.
    pub fn requested(&self) -> bool {
        if !self.stop.load(Ordering::SeqCst) {
            return false;
        }
        let mut l = self.latency_us.lock().unwrap_or_else(PoisonError::into_inner);
        if l.is_none() {
            let arrived = *self.arrived.lock().unwrap_or_else(PoisonError::into_inner);
            *l = Some(arrived.map_or(0.0, |a| a.elapsed().as_secs_f64() * 1e6));
        }
        true
    }

    /// Microseconds from the stop's arrival to the relay's Stop to the core, once it saw it.
    pub fn latency_us(&self) -> Option<f64> {
        *self.latency_us.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// The cancel generation now: a long request keeps it and asks [`cancelled`](Self::cancelled).
    pub fn generation(&self) -> u64 {
        self.cancel.load(Ordering::SeqCst)
    }

    /// Whether a stop (or cancel) came after `generation`.
    pub fn cancelled(&self, generation: u64) -> bool {
        self.cancel.load(Ordering::SeqCst) != generation
    }

    /// Cancels the long requests in flight (not the motion).
    pub fn cancel(&self) {
        self.cancel.fetch_add(1, Ordering::SeqCst);
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use super::*;

    #[test]
    fn a_stop_is_seen_once_asked_and_its_latency_is_kept() {
        let s = StopHandle::new();
        let g = s.generation();
        assert!(!s.requested());
        assert!(!s.cancelled(g));
        assert_eq!(s.latency_us(), None);
        s.request(Instant::now());
        assert!(s.requested());
        assert!(s.cancelled(g));
        let l = s.latency_us().unwrap();
        assert!(l >= 0.0);
        assert!(s.requested());
        assert_eq!(s.latency_us(), Some(l), "the first poll's latency is kept");
        s.arm();
        assert!(!s.requested());
        assert_eq!(s.latency_us(), None);
    }
}
