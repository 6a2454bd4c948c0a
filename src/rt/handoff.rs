//! Non-blocking hand-off between the ROS I/O side and the real-time loop, in the manner
//! of ros2_control's `RealtimeBuffer`: the non-real-time writer takes a short lock to
//! store a value; the real-time reader only ever `try_lock`s, and on contention keeps
//! what it had. Values are `Copy`, so nothing is allocated or freed on the loop side.

use std::sync::Mutex;

/// A slot holding the newest value and a sequence number that grows with each write.
#[derive(Debug, Default)]
pub struct Slot<T: Copy> {
    inner: Mutex<(u64, Option<T>)>,
}

impl<T: Copy> Slot<T> {
    pub fn new() -> Self {
        Self {
            inner: Mutex::new((0, None)),
        }
    }

    /// Store `v` (non-real-time side; blocks only for another short write).
    pub fn write(&self, v: T) -> u64 {
        let mut g = match self.inner.lock() {
            Ok(g) => g,
            Err(p) => p.into_inner(),
        };
        g.0 += 1;
        g.1 = Some(v);
        g.0
    }

    /// Store `v` if the slot is free right now (real-time side: never blocks).
    #[inline]
    pub fn try_write(&self, v: T) -> bool {
        match self.inner.try_lock() {
            Ok(mut g) => {
                g.0 += 1;
                g.1 = Some(v);
                true
            }
            Err(_) => false,
        }
    }

    /// Whether a value newer than `seen` is in the slot (real-time side: never blocks;
    /// `false` on contention).
    #[inline]
    pub fn has_newer(&self, seen: u64) -> bool {
        self.inner.try_lock().is_ok_and(|g| g.0 > seen && g.1.is_some())
    }

    /// The value if it is newer than `seen` (real-time side: never blocks; `None` on
    /// contention or when nothing new).
    #[inline]
    pub fn try_read_newer(&self, seen: u64) -> Option<(u64, T)> {
        let g = self.inner.try_lock().ok()?;
        match g.1 {
            Some(v) if g.0 > seen => Some((g.0, v)),
            _ => None,
        }
    }

    /// The newest value (blocking read, for non-real-time readers).
    pub fn read(&self) -> Option<(u64, T)> {
        let g = match self.inner.lock() {
            Ok(g) => g,
            Err(p) => p.into_inner(),
        };
        g.1.map(|v| (g.0, v))
    }
}
