//! Loop statistics shared lock-free between the real-time thread (writer: relaxed
//! atomic adds, no allocation) and the diagnostics publisher (reader).

use std::sync::atomic::{AtomicU64, Ordering::Relaxed};

use serde::Serialize;

/// A fixed-width histogram of durations (ns), allocated once.
#[derive(Debug)]
pub struct Histogram {
    bins: Vec<AtomicU64>,
    width_ns: u64,
    count: AtomicU64,
    sum_ns: AtomicU64,
    max_ns: AtomicU64,
}

/// Percentiles and moments of a histogram (µs).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct HistogramSummary {
    pub count: u64,
    pub mean_us: f64,
    pub p50_us: f64,
    pub p99_us: f64,
    pub p999_us: f64,
    pub max_us: f64,
}

impl Histogram {
    /// `bins` bins of `width_ns` each; values beyond go to the last bin (max is exact).
    pub fn new(bins: usize, width_ns: u64) -> Self {
        Self {
            bins: (0..bins.max(1)).map(|_| AtomicU64::new(0)).collect(),
            width_ns: width_ns.max(1),
            count: AtomicU64::new(0),
            sum_ns: AtomicU64::new(0),
            max_ns: AtomicU64::new(0),
        }
    }

    /// Record one value (real-time safe).
    #[inline]
    pub fn record(&self, v_ns: u64) {
        let i = ((v_ns / self.width_ns) as usize).min(self.bins.len() - 1);
        self.bins[i].fetch_add(1, Relaxed);
        self.count.fetch_add(1, Relaxed);
        self.sum_ns.fetch_add(v_ns, Relaxed);
        self.max_ns.fetch_max(v_ns, Relaxed);
    }

    /// Percentile estimate (upper edge of the bin holding the q-quantile), µs.
    fn percentile(&self, counts: &[u64], total: u64, q: f64) -> f64 {
        if total == 0 {
            return 0.0;
        }
        let target = ((q * total as f64).ceil() as u64).max(1);
        let mut acc = 0;
        for (i, c) in counts.iter().enumerate() {
            acc += c;
            if acc >= target {
                let edge = (i as u64 + 1) * self.width_ns;
                return (edge.min(self.max_ns.load(Relaxed).max(1))) as f64 / 1e3;
            }
        }
        self.max_ns.load(Relaxed) as f64 / 1e3
    }

    pub fn summary(&self) -> HistogramSummary {
        let counts: Vec<u64> = self.bins.iter().map(|b| b.load(Relaxed)).collect();
        let total: u64 = counts.iter().sum();
        HistogramSummary {
            count: total,
            mean_us: if total > 0 {
                self.sum_ns.load(Relaxed) as f64 / total as f64 / 1e3
            } else {
                0.0
            },
            p50_us: self.percentile(&counts, total, 0.50),
            p99_us: self.percentile(&counts, total, 0.99),
            p999_us: self.percentile(&counts, total, 0.999),
            max_us: self.max_ns.load(Relaxed) as f64 / 1e3,
        }
    }
}

/// Everything the controller loop counts.
#[derive(Debug)]
pub struct LoopStats {
    pub cycles: AtomicU64,
    /// Cycles whose deadline had already passed by more than one period (missed beats).
    pub missed_cycles: AtomicU64,
    /// Cycles without a fresh joint state (no command sent).
    pub stale_cycles: AtomicU64,
    /// Cycles with at least one actuator at its limit.
    pub saturated_cycles: AtomicU64,
    /// Outgoing messages dropped: a command or state-topic step refused by the full
    /// publisher queue, or a publish the DDS writer refused.
    pub outgoing_dropped: AtomicU64,
    /// Cycles that answered the same state as the command before them (no new state by
    /// the deadline and `state_grace`): the command holds on to the last state. Not in
    /// `latency`.
    pub held_cycles: AtomicU64,
    /// |wake-up − deadline|.
    pub jitter: Histogram,
    /// Compute time of one cycle (read inputs … hand off the command).
    pub compute: Histogram,
    /// State received → the first command computed from it handed to DDS (a held cycle's
    /// repeat is counted in `held_cycles` instead).
    pub latency: Histogram,
}

impl Default for LoopStats {
    fn default() -> Self {
        Self {
            cycles: AtomicU64::new(0),
            missed_cycles: AtomicU64::new(0),
            stale_cycles: AtomicU64::new(0),
            saturated_cycles: AtomicU64::new(0),
            outgoing_dropped: AtomicU64::new(0),
            held_cycles: AtomicU64::new(0),
            jitter: Histogram::new(2000, 1_000),
            compute: Histogram::new(2000, 1_000),
            latency: Histogram::new(2000, 5_000),
        }
    }
}

/// A copy of the statistics for diagnostics and the exit summary.
#[derive(Clone, Debug, Default, Serialize)]
pub struct LoopStatsSnapshot {
    pub cycles: u64,
    pub missed_cycles: u64,
    pub stale_cycles: u64,
    pub saturated_cycles: u64,
    pub outgoing_dropped: u64,
    pub held_cycles: u64,
    pub jitter: HistogramSummary,
    pub compute: HistogramSummary,
    pub latency: HistogramSummary,
}

impl LoopStats {
    pub fn snapshot(&self) -> LoopStatsSnapshot {
        LoopStatsSnapshot {
            cycles: self.cycles.load(Relaxed),
            missed_cycles: self.missed_cycles.load(Relaxed),
            stale_cycles: self.stale_cycles.load(Relaxed),
            saturated_cycles: self.saturated_cycles.load(Relaxed),
            outgoing_dropped: self.outgoing_dropped.load(Relaxed),
            held_cycles: self.held_cycles.load(Relaxed),
            jitter: self.jitter.summary(),
            compute: self.compute.summary(),
            latency: self.latency.summary(),
        }
    }
}

impl LoopStatsSnapshot {
    /// One line for the log at exit.
    pub fn summary_line(&self, rate_hz: f64) -> String {
        format!(
            "loop summary: {} cycles at {rate_hz} Hz, missed {} ({:.3} %), stale {}, saturated {}, dropped {}; jitter p50 {:.1} µs p99 {:.1} µs max {:.1} µs; compute p50 {:.1} µs p99 {:.1} µs; latency p50 {:.1} µs p99 {:.1} µs max {:.1} µs; held {} ({:.3} %)",
            self.cycles,
            self.missed_cycles,
            if self.cycles > 0 { 100.0 * self.missed_cycles as f64 / self.cycles as f64 } else { 0.0 },
            self.stale_cycles,
            self.saturated_cycles,
            self.outgoing_dropped,
            self.jitter.p50_us,
            self.jitter.p99_us,
            self.jitter.max_us,
            self.compute.p50_us,
            self.compute.p99_us,
            self.latency.p50_us,
            self.latency.p99_us,
            self.latency.max_us,
            self.held_cycles,
            if self.cycles > 0 { 100.0 * self.held_cycles as f64 / self.cycles as f64 } else { 0.0 },
        )
    }
}
