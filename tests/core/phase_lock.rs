//! The loop's phase lock (`rt::phase`), closed over a simulated periodic source: the cycle
//! locks `offset` after each state's arrival from any initial phase, tracks a source whose
//! clock runs at another rate, and never moves a deadline by more than T/500.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rpp_control::rt::phase::PhaseLock;

const T: i64 = 1_000_000; // 1 kHz
const OFFSET: i64 = 100_000;

/// Runs `cycles` loop cycles against states arriving at `phase + k·period_src + jitter`;
/// returns the wait (cycle − arrival of the newest state) per cycle and the applied shifts.
fn run(phase: i64, period_src: i64, jitter_ns: i64, cycles: usize, lock: bool, seed: u64) -> (Vec<i64>, Vec<i64>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut pl = PhaseLock::new(T, OFFSET);
    let mut next = 10 * T;
    let mut waits = Vec::with_capacity(cycles);
    let mut shifts = Vec::with_capacity(cycles);
    // arrival times, generated lazily and kept sorted (jitter < period/2)
    let mut k: i64 = 0;
    let mut arrivals: Vec<i64> = Vec::new();
    for _ in 0..cycles {
        let c = next;
        while arrivals.last().is_none_or(|&a| a <= c + 2 * period_src) {
            let j = if jitter_ns > 0 {
                rng.random_range(0..jitter_ns)
            } else {
                0
            };
            arrivals.push(phase + k * period_src + j);
            k += 1;
        }
        let newest = arrivals
            .iter()
            .copied()
            .filter(|&a| a <= c)
            .max()
            .expect("a state before the cycle");
        let w = c - newest;
        waits.push(w);
        let shift = if lock { pl.correction(w) } else { 0 };
        shifts.push(shift);
        next += T + shift;
    }
    (waits, shifts)
}

#[test]
fn locks_offset_after_the_state_from_every_initial_phase() {
    for i in 0..40 {
        let phase = i * T / 40 + 1234;
        let (waits, shifts) = run(phase, T, 0, 1000, true, i as u64);
        // after the pull-in (≤ T/2 at 2 µs per cycle = 250 cycles) the wait sits on the offset
        for (n, w) in waits.iter().enumerate().skip(400) {
            assert!(
                (w - OFFSET).abs() <= 20_000,
                "phase {phase}: cycle {n} waited {w} ns, wanted {OFFSET}"
            );
        }
        let tail: Vec<i64> = waits[900..].to_vec();
        let mean = tail.iter().sum::<i64>() as f64 / tail.len() as f64;
        assert!(
            (mean - OFFSET as f64).abs() < 8_000.0,
            "phase {phase}: mean wait {mean} ns"
        );
        assert!(shifts.iter().all(|s| s.abs() <= T / 500), "a shift above T/500");
    }
}

#[test]
fn free_running_waits_are_spread_and_the_lock_shortens_them() {
    // control: without the lock the wait is whatever the initial phase gives (here ~0.9 T)
    let (free, _) = run(100_000, T, 0, 1000, false, 7);
    assert!(free[999] > 800_000, "free-running wait {}", free[999]);
    let (locked, _) = run(100_000, T, 0, 1000, true, 7);
    assert!((locked[999] - OFFSET).abs() <= 10_000, "locked wait {}", locked[999]);
}

#[test]
fn tracks_jitter_and_a_source_clock_at_another_rate() {
    // jitter 0..60 µs on arrival, source clock 0.1 % fast and 0.1 % slow
    for (n, period_src) in [T, T - 1_000, T + 1_000].into_iter().enumerate() {
        let (waits, shifts) = run(370_000, period_src, 60_000, 3000, true, 11 + n as u64);
        let tail = &waits[1000..];
        let late = tail.iter().filter(|&&w| w > OFFSET + 150_000).count();
        assert!(
            late * 100 <= tail.len(),
            "source period {period_src}: {late} of {} cycles waited more than offset + 150 µs",
            tail.len()
        );
        let mean = tail.iter().sum::<i64>() as f64 / tail.len() as f64;
        assert!(
            mean < (OFFSET + 80_000) as f64,
            "source period {period_src}: mean wait {mean} ns"
        );
        assert!(shifts.iter().all(|s| s.abs() <= T / 500));
    }
}

#[test]
fn correction_direction_and_wrap() {
    let mut pl = PhaseLock::new(T, OFFSET);
    // came too late after the state: move earlier
    assert!(pl.correction(OFFSET + 40_000) < 0);
    assert_eq!(pl.last_error_ns(), 40_000);
    // came too soon after it: move later
    assert!(pl.correction(OFFSET - 40_000) > 0);
    // the state arrived just after the previous cycle (waited almost a period): that cycle
    // was slightly early, so move later, not earlier
    assert!(pl.correction(T - 5_000) > 0);
    assert_eq!(pl.last_error_ns(), -OFFSET - 5_000);
    // on the offset: nothing to do
    assert_eq!(pl.correction(OFFSET), 0);
    // a huge wait (a stall) moves by the bound only
    assert_eq!(pl.correction(OFFSET + 400_000).abs(), T / 500);
    // offsets are kept inside [0, T/2]
    assert_eq!(PhaseLock::new(T, -5).offset_ns(), 0);
    assert_eq!(PhaseLock::new(T, 2 * T).offset_ns(), T / 2);
}
