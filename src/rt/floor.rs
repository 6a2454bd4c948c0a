//! The machine's real-time floor: the same absolute-deadline loop as the controller's
//! (`clock_nanosleep(TIMER_ABSTIME)` on CLOCK_MONOTONIC, minimal timer slack, optional
//! SCHED_FIFO), with nothing in it. What it measures is what the kernel and the machine
//! allow a thread of that priority at that rate (as `cyclictest` does), so the controller's
//! figures can be read against it: lateness = wake-up − deadline; a cycle whose deadline
//! passed by more than a period counts its missed beats, exactly as the controller counts.

use std::sync::atomic::{AtomicBool, Ordering::Relaxed};

use super::clock::{now_ns, set_min_timer_slack, sleep_until_ns};
use super::stats::{Histogram, HistogramSummary};

/// What one floor run measured.
#[derive(Clone, Debug)]
pub struct FloorStats {
    pub rate_hz: f64,
    pub cycles: u64,
    /// Beats lost to deadlines passed by more than a period.
    pub missed: u64,
    /// |wake-up − deadline| (µs).
    pub lateness: HistogramSummary,
}

impl FloorStats {
    /// Missed beats as a percentage of the cycles run (as the controller's loop summary).
    pub fn missed_pct(&self) -> f64 {
        if self.cycles == 0 {
            0.0
        } else {
            100.0 * self.missed as f64 / self.cycles as f64
        }
    }

    /// One line, parsed by `benches/bus_bench.py`.
    pub fn summary_line(&self) -> String {
        format!(
            "floor summary: {} cycles at {} Hz, missed {} ({:.3} %); lateness p50 {:.1} µs p99 {:.1} µs p99.9 {:.1} µs max {:.1} µs",
            self.cycles,
            self.rate_hz,
            self.missed,
            self.missed_pct(),
            self.lateness.p50_us,
            self.lateness.p99_us,
            self.lateness.p999_us,
            self.lateness.max_us
        )
    }
}

/// Run the bare loop at `rate_hz` for `duration_s` (or until `stop`) on this thread, with
/// the caller's scheduling. The histogram is allocated before the loop; the loop itself
/// allocates nothing.
pub fn run(rate_hz: f64, duration_s: f64, stop: &AtomicBool) -> FloorStats {
    set_min_timer_slack();
    let period_ns = (1e9 / rate_hz).round() as i64;
    let lateness = Histogram::new(2000, 1_000);
    let (mut cycles, mut missed) = (0u64, 0u64);
    let start = now_ns();
    let end = start + (duration_s * 1e9) as i64;
    let mut next = start + period_ns;
    while next < end && !stop.load(Relaxed) {
        sleep_until_ns(next);
        let late = now_ns() - next;
        lateness.record(late.unsigned_abs());
        cycles += 1;
        let (m, skip) = missed_beats(late, next, end, period_ns);
        missed += m;
        next += skip + period_ns;
    }
    FloorStats {
        rate_hz,
        cycles,
        missed,
        lateness: lateness.summary(),
    }
}

/// A wake-up `late` ns after the deadline `next`: the later deadlines that passed meanwhile
/// (`late / period`, skipped: the return's second value, in ns) and of those the ones before
/// `end`, which count as missed (the first value): a stall at the end of the run must not
/// count beats after it.
fn missed_beats(late: i64, next: i64, end: i64, period: i64) -> (u64, i64) {
    if late <= period {
        return (0, 0);
    }
    let passed = late / period;
    let in_run = ((end - next - 1) / period).max(0);
    (passed.min(in_run) as u64, passed * period)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn missed_beats_counts_only_deadlines_of_the_run() {
        let t = 1_000_000;
        // on time, or late by up to a period: nothing passed
        assert_eq!(missed_beats(0, 10 * t, 100 * t, t), (0, 0));
        assert_eq!(missed_beats(t, 10 * t, 100 * t, t), (0, 0));
        // 3.5 periods late mid-run: 3 deadlines passed, all in the run
        assert_eq!(missed_beats(7 * t / 2, 10 * t, 100 * t, t), (3, 3 * t));
        // 6.2 periods late at deadline 197 of a run ending at 200: 6 passed, 2 before the end
        assert_eq!(missed_beats(62 * t / 10, 197 * t, 200 * t, t), (2, 6 * t));
        // the last deadline before the end: none left to miss
        assert_eq!(missed_beats(5 * t, 199 * t, 200 * t, t), (0, 5 * t));
    }

    #[test]
    fn counts_every_deadline_of_the_run() {
        // 200 ms at 1 kHz: the deadlines start + k·T (k ≥ 1) before the end are 199 beats,
        // each either a cycle or a missed beat (a busy machine may turn some into misses)
        let s = run(1000.0, 0.2, &AtomicBool::new(false));
        assert_eq!(s.cycles + s.missed, 199, "{s:?}");
        assert!(s.lateness.count == s.cycles);
        assert!(s.summary_line().starts_with("floor summary: "));
    }

    #[test]
    fn stop_flag_ends_it_at_once() {
        let s = run(1000.0, 10.0, &AtomicBool::new(true));
        assert_eq!(s.cycles, 0);
        assert_eq!(s.missed_pct(), 0.0);
    }
}
