//! `rpp_floor`: the machine's real-time floor (a bare absolute-deadline loop, the
//! controller's loop with nothing in it), printed as `floor summary: …`.
//! Usage: rpp_floor [--rate HZ] [--seconds S] [--priority P] [--cpu N] [--json]

use std::sync::atomic::AtomicBool;

use clap::Parser;

#[derive(Parser, Debug)]
#[command(about = "The machine's real-time floor: the controller's absolute-deadline loop with nothing in it")]
struct Args {
    /// Loop rate (Hz)
    #[arg(long, default_value_t = 1000.0)]
    rate: f64,
    /// Duration (s)
    #[arg(long, default_value_t = 10.0)]
    seconds: f64,
    /// SCHED_FIFO priority (0: the default scheduler); refused → one warning, run anyway
    #[arg(long, default_value_t = 0)]
    priority: i32,
    /// Pin to this CPU (-1: no pinning)
    #[arg(long, default_value_t = -1)]
    cpu: i32,
    /// Also print the figures as one JSON object
    #[arg(long)]
    json: bool,
}

fn main() {
    let a = Args::parse();
    if !(a.rate.is_finite() && a.rate > 0.0 && a.rate <= 100_000.0) {
        eprintln!("rpp_floor: --rate {} must be in (0, 100000] Hz", a.rate);
        std::process::exit(2);
    }
    if !(a.seconds.is_finite() && a.seconds > 0.0) {
        eprintln!("rpp_floor: --seconds {} must be > 0", a.seconds);
        std::process::exit(2);
    }
    if !(0..=99).contains(&a.priority) {
        eprintln!("rpp_floor: --priority {} must be 0 (off) or 1..=99", a.priority);
        std::process::exit(2);
    }
    for w in rpp_control::rt::realtime::apply(a.priority, a.cpu, false) {
        eprintln!("rpp_floor: warning: {w}");
    }
    let s = rpp_control::rt::floor::run(a.rate, a.seconds, &AtomicBool::new(false));
    println!("{}", s.summary_line());
    if a.json {
        println!(
            "{{\"rate_hz\": {}, \"priority\": {}, \"cycles\": {}, \"missed\": {}, \"missed_pct\": {:.4}, \"lateness_p50_us\": {:.1}, \"lateness_p99_us\": {:.1}, \"lateness_p999_us\": {:.1}, \"lateness_max_us\": {:.1}}}",
            a.rate, a.priority, s.cycles, s.missed, s.missed_pct(), s.lateness.p50_us, s.lateness.p99_us, s.lateness.p999_us, s.lateness.max_us
        );
    }
}
