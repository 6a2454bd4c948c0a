//! The fixed-rate loop's plumbing: monotonic clock and absolute deadlines, optional
//! real-time scheduling, phase lock to the plant's states, lock-free statistics and
//! non-blocking hand-off slots.

pub mod clock;
pub mod floor;
pub mod handoff;
pub mod phase;
pub mod realtime;
pub mod ring;
pub mod stats;
