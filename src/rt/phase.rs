//! Phase lock of a fixed-rate loop to a periodic input (the plant's joint states).
//!
//! The controller's loop runs on its own absolute deadlines; the plant publishes on its own.
//! Free-running, the phase between the two is arbitrary, so a state waits anywhere between
//! 0 and one period T for the cycle that uses it (state→command latency uniform on [0, T)).
//! The phase lock moves the loop's deadlines by a small, bounded amount per cycle so that the
//! cycle comes `offset` after the state's arrival, as a sampled-data controller synchronised
//! to its hardware would (EtherCAT distributed clocks do the same in hardware).
//!
//! With `w` the measured wait of the newest state (cycle start − state receive time, ns)
//! and `e = wrap(w − offset)` wrapped into (−T/2, T/2], the next deadline is shifted by
//!
//! ```text
//! Δ = −clamp(e / 8, −T/500, +T/500)
//! ```
//!
//! so a cycle that comes too long after the state moves earlier and one that comes before it
//! (the state arrived just after the previous cycle: w ≈ T, e ≈ −offset) moves later. The
//! wrap is what makes "just missed" read as "slightly early" rather than "very late". A
//! lost or delayed state moves the deadline by at most T/500 (2 µs at 1 kHz), so the period
//! never deviates by more than 0.2 % and the loop stays a fixed-rate loop; from the worst
//! phase it locks within ≈ 250 cycles. A source whose clock runs at a slightly different
//! rate (another machine) is tracked up to 0.2 % rate difference. Pure: times are passed in.

/// Phase-lock state for one loop. Allocation-free.
#[derive(Clone, Copy, Debug)]
pub struct PhaseLock {
    period_ns: i64,
    offset_ns: i64,
    max_step_ns: i64,
    /// Last phase error e (ns), for diagnostics.
    last_error_ns: i64,
}

impl PhaseLock {
    /// `period_ns` > 0; `offset_ns` in [0, period/2) — the wanted delay from a state's
    /// arrival to the cycle that uses it (room for the receive path's jitter).
    pub fn new(period_ns: i64, offset_ns: i64) -> Self {
        let period_ns = period_ns.max(1);
        Self {
            period_ns,
            offset_ns: offset_ns.clamp(0, period_ns / 2),
            max_step_ns: (period_ns / 500).max(1),
            last_error_ns: 0,
        }
    }

    /// The shift (ns) to add to the next deadline, given the wait `wait_ns` of a state taken
    /// fresh this cycle (cycle start − its receive time).
    #[inline]
    pub fn correction(&mut self, wait_ns: i64) -> i64 {
        let t = self.period_ns;
        let mut e = (wait_ns - self.offset_ns).rem_euclid(t);
        if e > t / 2 {
            e -= t;
        }
        self.last_error_ns = e;
        -(e / 8).clamp(-self.max_step_ns, self.max_step_ns)
    }

    /// The last phase error e (ns): > 0 the cycle came later than `offset` after the state.
    pub fn last_error_ns(&self) -> i64 {
        self.last_error_ns
    }

    /// The configured offset (ns).
    pub fn offset_ns(&self) -> i64 {
        self.offset_ns
    }
}
