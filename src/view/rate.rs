//! A bound on a stream's rate by a schedule of deadlines — pure, time passed in.
//!
//! The view looks at its readers every take period (with jitter), not at each sample, so
//! "at most once per period since the last one" would lose up to a whole pass per message.
//! [`RateGate`] keeps deadlines that advance by whole periods: a pass may send when it is
//! at most half a period before the next deadline, so over any run of n sends the elapsed
//! time is at least (n − 1) periods minus half a period, and the mean rate stays at most
//! 1/period. When nothing was sent for more than a period (the stream paused) the schedule
//! starts afresh from the send.

use std::time::{Duration, Instant};

/// The deadline schedule of one stream (`/tf`, or one relayed topic).
#[derive(Clone, Debug)]
pub struct RateGate {
    period: Duration,
    next_at: Option<Instant>,
}

impl RateGate {
    /// At most one send per `period` on average; `Duration::ZERO` lets everything through.
    pub fn new(period: Duration) -> Self {
        RateGate { period, next_at: None }
    }

    /// The gate of a rate in Hz: `0` (or not finite and positive) = no bound.
    pub fn per_second(hz: f64) -> Self {
        if hz > 0.0 && hz.is_finite() {
            Self::new(Duration::from_secs_f64(1.0 / hz))
        } else {
            Self::new(Duration::ZERO)
        }
    }

    /// The bound's period (zero: none).
    pub fn period(&self) -> Duration {
        self.period
    }

    /// May a send happen at `now`?
    pub fn ready(&self, now: Instant) -> bool {
        self.period.is_zero() || self.next_at.is_none_or(|t| now + self.period / 2 >= t)
    }

    /// Record a send at `now` (after [`Self::ready`] said yes).
    pub fn sent(&mut self, now: Instant) {
        if self.period.is_zero() {
            return;
        }
        let next = self.next_at.map_or(now + self.period, |t| t + self.period);
        // behind by more than a period (nothing to send for a while): start afresh
        self.next_at = Some(if next + self.period < now {
            now + self.period
        } else {
            next
        });
    }
}
