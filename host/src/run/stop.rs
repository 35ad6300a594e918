//! The operator's stop, out of band: whoever takes the stop (the page's
//! connection loop) calls [`StopHandle::request`] the moment it arrives (no
//! request queue in between); the relay polls [`StopHandle::requested`] on
//! every core step and the first poll that sees it sends the core its Stop
//! and records the latency from the arrival. Long requests (experiments)
//! poll [`StopHandle::cancelled`] between tasks.

use core::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Instant;

/// "Not yet" in the arrival and latency words.
const NONE: u64 = u64::MAX;

/// A stop: asked by the page, seen by the executor; and a cancel for long requests.
///
/// Every field is an atomic: the relay (real-time) polls it on every step and
/// the page's connection thread (normal scheduling) writes it, so neither
/// ever waits for the other (no lock to hold, none to invert).
#[derive(Debug)]
pub struct StopHandle {
    stop: AtomicBool,
    cancel: AtomicU64,
    /// The zero of the arrival time.
    epoch: Instant,
    /// When the first stop arrived, nanoseconds since `epoch` ([`NONE`]: none).
    arrived_ns: AtomicU64,
    /// Microseconds from the arrival to the relay's first poll that saw it, an
    /// `f64`'s bits ([`NONE`]: not seen yet).
    latency_bits: AtomicU64,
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
            epoch: Instant::now(),
            arrived_ns: AtomicU64::new(NONE),
            latency_bits: AtomicU64::new(NONE),
        }
    }

    /// Before a motion: no stop pending, no latency measured.
    pub fn arm(&self) {
        self.arrived_ns.store(NONE, Ordering::SeqCst);
        self.latency_bits.store(NONE, Ordering::SeqCst);
        self.stop.store(false, Ordering::SeqCst);
    }

    /// A stop message arrived at `arrived`: the motion stops and every long request in flight is cancelled.
    pub fn request(&self, arrived: Instant) {
        let ns = u64::try_from(arrived.saturating_duration_since(self.epoch).as_nanos()).unwrap_or(NONE - 1);
        // the first arrival is kept
        let _ = self
            .arrived_ns
            .compare_exchange(NONE, ns, Ordering::SeqCst, Ordering::SeqCst);
        self.stop.store(true, Ordering::SeqCst);
        self.cancel.fetch_add(1, Ordering::SeqCst);
    }

    /// The relay's poll: true once a stop was asked; the first true records
    /// the latency. Wait-free, no allocation.
    pub fn requested(&self) -> bool {
        if !self.stop.load(Ordering::SeqCst) {
            return false;
        }
        if self.latency_bits.load(Ordering::SeqCst) == NONE {
            let arrived = self.arrived_ns.load(Ordering::SeqCst);
            let latency_us = if arrived == NONE {
                0.0
            } else {
                let now = self.epoch.elapsed().as_nanos() as f64;
                ((now - arrived as f64) / 1e3).max(0.0)
            };
            let _ = self
                .latency_bits
                .compare_exchange(NONE, latency_us.to_bits(), Ordering::SeqCst, Ordering::SeqCst);
        }
        true
    }

    /// Microseconds from the stop's arrival to the relay's Stop to the core, once it saw it.
    pub fn latency_us(&self) -> Option<f64> {
        let bits = self.latency_bits.load(Ordering::SeqCst);
        (bits != NONE).then(|| f64::from_bits(bits))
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
