//! The emulated robot's measured joints, published for a reader outside the
//! controller (the emulated cell's world, [`crate::cell_world`]) without a
//! lock: a sequence lock over six `AtomicU64` (each an `f64`'s bits). The
//! writer (whoever advances the emulated robot, one at a time) never waits;
//! a reader retries while a write is under way and gets the joints of one
//! publication, never a mix of two.

use core::sync::atomic::{AtomicU64, Ordering, fence};

use twinarm_shared::{JOINT_COUNT, JointVector};

/// The latest measured joints of an emulated robot.
#[derive(Debug)]
pub struct JointsTap {
    /// Even: stable; odd: a write is under way.
    seq: AtomicU64,
    rad: [AtomicU64; JOINT_COUNT],
}

impl JointsTap {
    /// A tap that reads `q` until the first publication.
    pub fn new(q: JointVector) -> Self {
        let tap = Self {
            seq: AtomicU64::new(0),
            rad: core::array::from_fn(|_| AtomicU64::new(0)),
        };
        tap.publish(&q);
        tap
    }

    /// Publishes `q` (no lock, no allocation, bounded work). Writers must not
    /// overlap: the emulators publish under their robot's own lock.
    pub fn publish(&self, q: &JointVector) {
        let s = self.seq.load(Ordering::Relaxed);
        self.seq.store(s.wrapping_add(1), Ordering::Relaxed);
        fence(Ordering::Release);
        for (slot, v) in self.rad.iter().zip(q.rad.iter()) {
            slot.store(f64::from(*v).to_bits(), Ordering::Relaxed);
        }
        self.seq.store(s.wrapping_add(2), Ordering::Release);
    }

    /// The joints of the latest publication.
    pub fn read(&self) -> JointVector {
        let mut spins = 0_u32;
        loop {
            let before = self.seq.load(Ordering::Acquire);
            if before.is_multiple_of(2) {
                let mut rad = [0.0_f32; JOINT_COUNT];
                for (out, slot) in rad.iter_mut().zip(self.rad.iter()) {
                    *out = f64::from_bits(slot.load(Ordering::Relaxed)) as f32;
                }
                fence(Ordering::Acquire);
                if self.seq.load(Ordering::Relaxed) == before {
                    return JointVector::from_rad(rad);
                }
            }
            spins = spins.wrapping_add(1);
            if spins.is_multiple_of(64) {
                std::thread::yield_now();
            } else {
                core::hint::spin_loop();
            }
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use std::sync::Arc;

    use super::*;

    #[test]
    fn a_reader_gets_one_publication_whole() {
        let tap = Arc::new(JointsTap::new(JointVector::ZERO));
        assert_eq!(tap.read(), JointVector::ZERO);
        let writer = {
            let tap = Arc::clone(&tap);
            std::thread::spawn(move || {
                for k in 1..=20_000_u32 {
                    tap.publish(&JointVector::from_rad([k as f32; JOINT_COUNT]));
                }
            })
        };
        let mut last = 0.0_f32;
        for _ in 0..20_000 {
            let q = tap.read();
            // every joint from the same publication, and publications in order
            assert!(q.rad.iter().all(|v| *v == q.rad[0]), "{q:?}");
            assert!(q.rad[0] >= last);
            last = q.rad[0];
        }
        writer.join().unwrap();
        assert_eq!(tap.read().rad, [20_000.0; JOINT_COUNT]);
    }
}
