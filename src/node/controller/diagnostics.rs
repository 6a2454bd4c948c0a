//! The controller's `/diagnostics` status and the refusals it reports.

use std::collections::VecDeque;
use std::sync::atomic::Ordering::Relaxed;

use tracing::warn;

use super::shared::Shared;
use crate::node::kv;
use crate::node::log_throttle::LogThrottle;
use crate::ros::msgs::{DiagnosticArray, DiagnosticStatus, KeyValue};
use crate::ros::node_params::ControllerParams;
use crate::rt::clock::now_ns;
use crate::rt::stats::LoopStatsSnapshot;

/// Refusals kept for diagnostics (all counted; identical ones logged at most once a second).
pub(super) struct Rejections {
    count: u64,
    /// Trajectories dropped because the controller was not active (also in `count`).
    pub dropped_inactive: u64,
    recent: VecDeque<String>,
    log: LogThrottle,
}

impl Default for Rejections {
    fn default() -> Self {
        Self {
            count: 0,
            dropped_inactive: 0,
            recent: VecDeque::new(),
            log: LogThrottle::new(1.0),
        }
    }
}

impl Rejections {
    pub fn push(&mut self, what: String) {
        let what = crate::ros::setpoint::truncate(&what, 512);
        if let Some(skipped) = self.log.admit(&what, now_ns()) {
            warn!("refused: {}", LogThrottle::line(&what, skipped));
        }
        self.count += 1;
        if self.recent.len() == 8 {
            self.recent.pop_front();
        }
        self.recent.push_back(what);
    }
}

/// How the action's goals went (`/diagnostics` `action_goals_*`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(super) struct GoalCounts {
    pub accepted: u64,
    pub rejected: u64,
    pub succeeded: u64,
    pub aborted: u64,
    pub canceled: u64,
}

pub(super) fn diagnostics(
    shared: &Shared,
    fqn: &str,
    p: &ControllerParams,
    rej: &Rejections,
    goals: &GoalCounts,
    mode: &str,
) -> DiagnosticArray {
    let s = shared.stats.snapshot();
    let stale = shared.stale.load(Relaxed);
    let active = shared.active.load(Relaxed);
    let (level, message) = verdict(active, stale, &s);
    let mut values = vec![
        kv("lifecycle", if active { "active" } else { "inactive" }),
        kv("inactive_cycles", shared.inactive_cycles.load(Relaxed)),
        kv("trajectories_dropped_inactive", rej.dropped_inactive),
        kv("action_goals_accepted", goals.accepted),
        kv("action_goals_rejected", goals.rejected),
        kv("action_goals_succeeded", goals.succeeded),
        kv("action_goals_aborted", goals.aborted),
        kv("action_goals_canceled", goals.canceled),
        kv("mode", mode),
        kv("rate_hz", p.rate_hz),
        kv("watchdog", if stale { "stale" } else { "ok" }),
        kv("state_timeout_s", p.state_timeout_s),
        kv("cycles", s.cycles),
        kv("missed_cycles", s.missed_cycles),
        kv("stale_cycles", s.stale_cycles),
        kv("held_cycles", s.held_cycles),
        kv("saturated_cycles", s.saturated_cycles),
        kv("outgoing_dropped", s.outgoing_dropped),
        kv("commands_sent", shared.commands_sent.load(Relaxed)),
        kv("stale_events", shared.stale_events.load(Relaxed)),
        kv("resume_events", shared.resume_events.load(Relaxed)),
        kv("older_states_discarded", shared.older_states.load(Relaxed)),
    ];
    timing_values(shared, p, &s, &mut values);
    values.push(kv("rejected_inputs", rej.count));
    for (i, n) in p.joint_names.iter().enumerate() {
        values.push(kv(
            &format!("iae_{n}"),
            format!("{:?}", f64::from_bits(shared.iae_bits[i].load(Relaxed))),
        ));
    }
    if mode == "adaptive" {
        adaptive_values(shared, &mut values);
    }
    if let Some(last) = rej.recent.back() {
        values.push(kv("last_rejection", last));
    }
    crate::node::diagnostic_array(DiagnosticStatus {
        level,
        name: format!("{fqn}: control loop"),
        message,
        hardware_id: "rpp_arm".into(),
        values,
    })
}

/// The status's level and message: inactive, stale, missing cycles (> 0.1 %) or running.
fn verdict(active: bool, stale: bool, s: &LoopStatsSnapshot) -> (u8, String) {
    let (level, message) = if !active {
        (DiagnosticStatus::OK, "inactive: not commanding (lifecycle)")
    } else if stale {
        (DiagnosticStatus::WARN, "no fresh joint state: not commanding")
    } else if s.missed_cycles > 0 && s.missed_cycles * 1000 > s.cycles {
        (DiagnosticStatus::WARN, "missing more than 0.1 % of cycles")
    } else {
        (DiagnosticStatus::OK, "running")
    };
    (level, message.to_string())
}

/// The loop's timing keys: period jitter, compute time and state→command latency (µs), and
/// the phase lock with its last error.
fn timing_values(shared: &Shared, p: &ControllerParams, s: &LoopStatsSnapshot, values: &mut Vec<KeyValue>) {
    values.extend([
        kv("jitter_p50_us", format!("{:.2}", s.jitter.p50_us)),
        kv("jitter_p99_us", format!("{:.2}", s.jitter.p99_us)),
        kv("jitter_max_us", format!("{:.2}", s.jitter.max_us)),
        kv("compute_p50_us", format!("{:.2}", s.compute.p50_us)),
        kv("compute_p99_us", format!("{:.2}", s.compute.p99_us)),
        kv("latency_p50_us", format!("{:.2}", s.latency.p50_us)),
        kv("latency_p99_us", format!("{:.2}", s.latency.p99_us)),
        kv("latency_max_us", format!("{:.2}", s.latency.max_us)),
        kv("phase_lock", if p.phase_lock && !p.use_sim_time { "on" } else { "off" }),
        kv(
            "phase_error_us",
            format!("{:.1}", shared.phase_error_ns.load(Relaxed) as f64 * 1e-3),
        ),
    ]);
}

/// One key per adaptive estimate, and which of them sit on a bound of the box.
fn adaptive_values(shared: &Shared, values: &mut Vec<KeyValue>) {
    if let Some((_, est)) = shared.estimates.read() {
        // one key per estimated parameter, and which of them sit on a bound of the box
        let mut at_bound = Vec::new();
        for k in 0..est.names.len() {
            values.push(kv(
                &format!("adaptive.{}", est.names[k]),
                format!("{:?}", est.values[k]),
            ));
            if est.values[k] <= est.lower[k] || est.values[k] >= est.upper[k] {
                at_bound.push(est.names[k]);
            }
        }
        values.push(kv("adaptive.at_bound", at_bound.join(",")));
    }
}
