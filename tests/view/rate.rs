//! `view::rate::RateGate`: the bound `rpp_view --max-rate` and `/tf` use, driven with
//! simulated pass times (no clock): the mean rate never exceeds the bound, whatever the pass
//! period and its jitter, and reaches it when passes come often enough.

use std::time::{Duration, Instant};

use rpp_control::view::rate::RateGate;

/// Sends in `seconds` of passes every `pass` (± `jitter`, a deterministic saw) with a
/// sample always waiting.
fn sends(gate: &mut RateGate, pass: Duration, jitter: Duration, seconds: f64) -> (usize, Vec<Duration>) {
    let t0 = Instant::now();
    let (mut n, mut at, mut k) = (0usize, Vec::new(), 0u32);
    let mut t = Duration::ZERO;
    while t.as_secs_f64() < seconds {
        let now = t0 + t;
        if gate.ready(now) {
            gate.sent(now);
            n += 1;
            at.push(t);
        }
        k += 1;
        let saw = jitter.mul_f64(((k * 7919) % 13) as f64 / 12.0);
        t += pass + saw;
    }
    (n, at)
}

#[test]
fn the_mean_rate_stays_at_most_the_bound_and_reaches_it() {
    let seconds = 10.0;
    for hz in [60.0, 25.0, 200.0] {
        for (pass_ms, jitter_ms) in [
            (1.0, 0.0),
            (5.0, 2.0),
            (1000.0 / hz / 2.0, 1.0),
            (20.0, 3.0),
            (8.33, 4.0),
        ] {
            let mut g = RateGate::per_second(hz);
            let pass = Duration::from_secs_f64(pass_ms / 1e3);
            let jitter = Duration::from_secs_f64(jitter_ms / 1e3);
            let (n, at) = sends(&mut g, pass, jitter, seconds);
            let mean_pass = (pass_ms + jitter_ms / 2.0) / 1e3;
            let possible = (seconds / mean_pass).min(hz * seconds);
            assert!(
                n as f64 <= hz * seconds + 1.0,
                "{hz} Hz, pass {pass_ms} ms: {n} sends in {seconds} s"
            );
            assert!(
                n as f64 >= 0.9 * possible,
                "{hz} Hz, pass {pass_ms} ms: only {n} of ~{possible:.0}"
            );
            // over every window of 1 s the bound holds too (deadlines advance by whole periods)
            for w in at.windows(2 + hz as usize) {
                let span = (w[w.len() - 1] - w[0]).as_secs_f64();
                assert!(
                    span >= (w.len() - 1) as f64 / hz - 0.5 / hz - 1e-9,
                    "{hz} Hz: {} sends in {span} s",
                    w.len()
                );
            }
        }
    }
}

#[test]
fn a_paused_stream_restarts_without_a_burst_and_zero_means_no_bound() {
    let t0 = Instant::now();
    let mut g = RateGate::per_second(50.0);
    assert!(g.ready(t0));
    g.sent(t0);
    assert!(!g.ready(t0 + Duration::from_millis(5)));
    // nothing to send for 2 s: the next send is allowed at once, and the one after it a
    // period later (no catching up on the missed deadlines)
    let later = t0 + Duration::from_secs(2);
    assert!(g.ready(later));
    g.sent(later);
    assert!(!g.ready(later + Duration::from_millis(5)));
    assert!(g.ready(later + Duration::from_millis(20)));
    let mut all = RateGate::per_second(0.0);
    assert_eq!(all.period(), Duration::ZERO);
    for i in 0..1000 {
        let now = t0 + Duration::from_micros(i);
        assert!(all.ready(now));
        all.sent(now);
    }
    assert_eq!(RateGate::per_second(f64::NAN).period(), Duration::ZERO);
    assert_eq!(RateGate::per_second(60.0).period(), Duration::from_secs_f64(1.0 / 60.0));
}
