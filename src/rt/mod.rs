//! The fixed-rate loop's plumbing: monotonic clock and absolute deadlines, optional
//! real-time scheduling, lock-free statistics and non-blocking hand-off slots.

pub mod clock;
pub mod handoff;
pub mod realtime;
pub mod stats;
