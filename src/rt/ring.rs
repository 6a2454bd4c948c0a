//! A bounded single-producer / single-consumer queue of `Copy` values whose `push` never
//! blocks, never allocates and never wakes anyone: the real-time loop's hand-off to its
//! publisher thread.
//!
//! `std::sync::mpsc::SyncSender::try_send` to a receiver blocked in `recv` wakes it with a
//! futex syscall in the sender's thread: measured on this 2-core VM at SCHED_FIFO 50, 1 kHz,
//! 8–10 µs p50 and 16 µs p99 per send (an atomic store: 0.07 / 0.14 µs), i.e. ~300× the
//! control step itself. Here the consumer finds the values on its own schedule instead
//! (see `node::controller::publisher`).
//!
//! Entries are `Mutex<Option<T>>` cells indexed by two monotone counters, `head` (next write,
//! producer only) and `tail` (next read, consumer only), with `head − tail ≤ capacity`. The
//! producer only touches cell `head mod N` while `head − tail < N`, the consumer only cell
//! `tail mod N` while `tail < head`: they are different cells, so every lock is uncontended
//! (two atomics, no syscall) and the producer's `try_lock` cannot fail in correct use. No
//! `unsafe`: used from more than one producer or consumer it may drop or repeat values, but
//! it stays memory-safe.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;

/// The queue; share it behind an `Arc`.
#[derive(Debug)]
pub struct Ring<T: Copy> {
    cells: Box<[Mutex<Option<T>>]>,
    head: AtomicU64,
    tail: AtomicU64,
}

impl<T: Copy> Ring<T> {
    /// A queue holding at most `capacity` (≥ 1) values; allocates here only.
    pub fn new(capacity: usize) -> Self {
        Self {
            cells: (0..capacity.max(1)).map(|_| Mutex::new(None)).collect(),
            head: AtomicU64::new(0),
            tail: AtomicU64::new(0),
        }
    }

    /// How many values it holds at most.
    pub fn capacity(&self) -> usize {
        self.cells.len()
    }

    /// How many values wait now.
    pub fn len(&self) -> usize {
        let t = self.tail.load(Ordering::Acquire);
        let h = self.head.load(Ordering::Acquire);
        h.saturating_sub(t) as usize
    }

    /// Whether nothing waits now.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    fn cell(&self, i: u64) -> &Mutex<Option<T>> {
        &self.cells[(i % self.cells.len() as u64) as usize]
    }

    /// Append `v` (producer side): `false`, and `v` is dropped, when the queue is full.
    #[inline]
    pub fn push(&self, v: T) -> bool {
        let h = self.head.load(Ordering::Relaxed);
        let t = self.tail.load(Ordering::Acquire);
        if h - t >= self.cells.len() as u64 {
            return false;
        }
        match self.cell(h).try_lock() {
            Ok(mut g) => *g = Some(v),
            Err(std::sync::TryLockError::Poisoned(p)) => *p.into_inner() = Some(v),
            Err(std::sync::TryLockError::WouldBlock) => return false,
        }
        self.head.store(h + 1, Ordering::Release);
        true
    }

    /// Take the oldest value (consumer side), if any.
    #[inline]
    pub fn pop(&self) -> Option<T> {
        let t = self.tail.load(Ordering::Relaxed);
        let h = self.head.load(Ordering::Acquire);
        if t >= h {
            return None;
        }
        let v = match self.cell(t).lock() {
            Ok(mut g) => g.take(),
            Err(p) => p.into_inner().take(),
        };
        self.tail.store(t + 1, Ordering::Release);
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

    #[test]
    fn fifo_order_and_capacity() {
        let r = Ring::new(3);
        assert!(r.is_empty() && r.capacity() == 3);
        assert!(r.push(1) && r.push(2) && r.push(3));
        assert!(!r.push(4), "a full ring refuses");
        assert_eq!(r.len(), 3);
        assert_eq!(r.pop(), Some(1));
        assert!(r.push(5), "room again after one pop");
        assert_eq!([r.pop(), r.pop(), r.pop(), r.pop()], [Some(2), Some(3), Some(5), None]);
        // wrap around many times
        for i in 0..1000u32 {
            assert!(r.push(i));
            assert_eq!(r.pop(), Some(i));
        }
        assert!(r.is_empty());
    }

    #[test]
    fn two_threads_lose_and_reorder_nothing() {
        // every value the producer's push accepted arrives, once, in order; a refused push
        // is retried, so the consumer must see 0..N exactly
        const N: u64 = 200_000;
        let r = Arc::new(Ring::new(8));
        let p = {
            let r = r.clone();
            std::thread::spawn(move || {
                let mut refused = 0u64;
                for i in 0..N {
                    while !r.push(i) {
                        refused += 1;
                        std::hint::spin_loop();
                    }
                }
                refused
            })
        };
        let mut next = 0u64;
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(60);
        while next < N {
            assert!(std::time::Instant::now() < deadline, "stalled at {next}");
            match r.pop() {
                Some(v) => {
                    assert_eq!(v, next, "out of order or repeated");
                    next += 1;
                }
                None => std::thread::yield_now(),
            }
        }
        p.join().unwrap();
        assert_eq!(r.pop(), None);
    }
}
