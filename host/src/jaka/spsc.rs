//! A bounded wait-free single-producer single-consumer ring: the one way
//! values cross between the controller emulator's cycle thread and the
//! threads that serve its sockets. Neither side ever blocks or takes a lock;
//! `push` and `pop` are a few atomic loads and stores, and nothing allocates
//! after [`channel`].

use core::cell::UnsafeCell;
use core::mem::MaybeUninit;
use core::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

struct Ring<T, const N: usize> {
    slots: [UnsafeCell<MaybeUninit<T>>; N],
    /// Values pushed so far (written by the producer only).
    head: AtomicUsize,
    /// Values popped so far (written by the consumer only).
    tail: AtomicUsize,
}

// SAFETY: a slot is written only by the producer while it is outside
// `tail..head` and read only by the consumer while inside it; the release
// store of `head` (resp. `tail`) publishes the write (resp. the read) before
// the other side may touch the slot, so no slot is ever accessed by both.
unsafe impl<T: Send, const N: usize> Sync for Ring<T, N> {}

impl<T, const N: usize> Drop for Ring<T, N> {
    fn drop(&mut self) {
        let head = *self.head.get_mut();
        let mut tail = *self.tail.get_mut();
        while tail != head {
            // SAFETY: the slots in tail..head hold values pushed and not popped.
            unsafe { self.slots[tail % N].get_mut().assume_init_drop() };
            tail = tail.wrapping_add(1);
        }
    }
}

/// The writing end.
pub struct Producer<T, const N: usize> {
    ring: Arc<Ring<T, N>>,
}

/// The reading end.
pub struct Consumer<T, const N: usize> {
    ring: Arc<Ring<T, N>>,
}

impl<T, const N: usize> core::fmt::Debug for Producer<T, N> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Producer").field("capacity", &N).finish()
    }
}

impl<T, const N: usize> core::fmt::Debug for Consumer<T, N> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Consumer").field("capacity", &N).finish()
    }
}

/// A ring of `N` values (`N` at least 1): its two ends.
pub fn channel<T: Send, const N: usize>() -> (Producer<T, N>, Consumer<T, N>) {
    const { assert!(N > 0, "an SPSC ring holds at least one value") };
    let ring = Arc::new(Ring {
        slots: core::array::from_fn(|_| UnsafeCell::new(MaybeUninit::uninit())),
        head: AtomicUsize::new(0),
        tail: AtomicUsize::new(0),
    });
    (
        Producer {
            ring: Arc::clone(&ring),
        },
        Consumer { ring },
    )
}

impl<T: Send, const N: usize> Producer<T, N> {
    /// Appends `value`; gives it back when the ring is full.
    pub fn push(&mut self, value: T) -> Result<(), T> {
        let r = &*self.ring;
        let head = r.head.load(Ordering::Relaxed);
        let tail = r.tail.load(Ordering::Acquire);
        if head.wrapping_sub(tail) >= N {
            return Err(value);
        }
        // SAFETY: the slot is outside tail..head (the ring is not full), so the
        // consumer does not read it; only this producer (`&mut self`) writes.
        unsafe { (*r.slots[head % N].get()).write(value) };
        r.head.store(head.wrapping_add(1), Ordering::Release);
        Ok(())
    }
}

impl<T: Send, const N: usize> Consumer<T, N> {
    /// True once the producer has been dropped (what is left may still be popped).
    pub fn producer_dropped(&self) -> bool {
        Arc::strong_count(&self.ring) == 1
    }

    /// The oldest value, if any.
    pub fn pop(&mut self) -> Option<T> {
        let r = &*self.ring;
        let tail = r.tail.load(Ordering::Relaxed);
        let head = r.head.load(Ordering::Acquire);
        if tail == head {
            return None;
        }
        // SAFETY: the slot is inside tail..head: the producer wrote it (its
        // release store of `head` was acquired above) and will not touch it
        // until `tail` passes it; only this consumer (`&mut self`) reads.
        let value = unsafe { (*r.slots[tail % N].get()).assume_init_read() };
        r.tail.store(tail.wrapping_add(1), Ordering::Release);
        Some(value)
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;
    use std::collections::VecDeque;

    #[test]
    fn values_cross_threads_in_order_and_none_is_lost() {
        let (mut tx, mut rx) = channel::<u64, 4>();
        let n = 100_000u64;
        let producer = std::thread::spawn(move || {
            for i in 0..n {
                let mut v = i;
                while let Err(back) = tx.push(v) {
                    v = back;
                    std::thread::yield_now();
                }
            }
        });
        let mut next = 0;
        while next < n {
            match rx.pop() {
                Some(v) => {
                    assert_eq!(v, next);
                    next += 1;
                }
                None => std::thread::yield_now(),
            }
        }
        producer.join().unwrap();
        assert_eq!(rx.pop(), None);
        assert!(rx.producer_dropped());
    }

    #[test]
    fn values_left_in_the_ring_are_dropped_with_it() {
        let counted = Arc::new(());
        let (mut tx, rx) = channel::<Arc<()>, 3>();
        tx.push(Arc::clone(&counted)).unwrap();
        tx.push(Arc::clone(&counted)).unwrap();
        assert_eq!(Arc::strong_count(&counted), 3);
        drop((tx, rx));
        assert_eq!(Arc::strong_count(&counted), 1);
    }

    proptest::proptest! {
        #[test]
        fn the_ring_behaves_as_a_bounded_queue(ops in proptest::collection::vec(proptest::option::of(0u32..1000), 0..200)) {
            let (mut tx, mut rx) = channel::<u32, 5>();
            let mut reference = VecDeque::new();
            for op in ops {
                match op {
                    Some(v) => {
                        let accepted = tx.push(v).is_ok();
                        proptest::prop_assert_eq!(accepted, reference.len() < 5);
                        if accepted {
                            reference.push_back(v);
                        }
                    }
                    None => proptest::prop_assert_eq!(rx.pop(), reference.pop_front()),
                }
            }
        }
    }
}
