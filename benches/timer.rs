//! The machine's own timer latency: the controller's absolute-deadline sleep
//! (`rt::clock::sleep_until_ns`) alone, no DDS, no work — the floor under the loop's
//! jitter figures. Run: `cargo bench --bench timer [-- SECONDS]`.

use rpp_control::rt::clock::{now_ns, set_min_timer_slack, sleep_until_ns};

fn main() {
    let secs: f64 = std::env::args().skip(1).find_map(|a| a.parse().ok()).unwrap_or(10.0);
    set_min_timer_slack();
    for rate in [1000.0, 2000.0, 5000.0] {
        let period = (1e9 / rate) as i64;
        let n = (secs * rate) as usize;
        let mut late = Vec::with_capacity(n);
        let mut missed = 0u64;
        let mut next = now_ns() + period;
        for _ in 0..n {
            sleep_until_ns(next);
            let l = now_ns() - next;
            late.push(l);
            if l > period {
                missed += (l / period) as u64;
                next += (l / period) * period;
            }
            next += period;
        }
        late.sort_unstable();
        let q = |f: f64| late[((late.len() as f64 * f) as usize).min(late.len() - 1)] as f64 / 1e3;
        println!(
            "timer alone at {rate} Hz for {secs} s: wake-up lateness p50 {:.1} µs, p99 {:.1} µs, p99.9 {:.1} µs, max {:.1} µs; missed {missed} ({:.3} %)",
            q(0.5),
            q(0.99),
            q(0.999),
            *late.last().unwrap_or(&0) as f64 / 1e3,
            100.0 * missed as f64 / n as f64
        );
    }
}
