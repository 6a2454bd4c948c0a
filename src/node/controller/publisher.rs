//! The controller's publisher thread: takes each command the loop hands over and puts it
//! on the bus (`joint_commands` in the type `command_interface` names, `/tf` when
//! `publish_tf`), and every `state_publish_every` commands the state topics
//! (`controller_state`, `fuzzy_state`, `adaptive_state`). Runs one SCHED_FIFO priority
//! below the loop; it sleeps between commands.
//!
//! How it finds the commands ([`Wake`]): on the wall clock the loop wakes nobody, so this
//! thread sleeps to each cycle's deadline (`Shared::next_cycle_ns`, which the loop stores
//! before it sleeps) plus [`HANDOFF_NS`], takes what the loop pushed, and while the loop is
//! behind (the deadline passed and nothing came) looks again every [`POLL_NS`]. A command
//! waits for it ≈ `HANDOFF_NS` − (the loop's wake-up lateness + its compute). In simulated
//! time the loop unparks it after each push.

use std::sync::atomic::Ordering::Relaxed;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use super::rt_loop::{Outgoing, Shared};
use crate::ros::msgs::{
    self as m, AdaptiveState, Float64MultiArray, FuzzyPdState, JointState, JointTrajectoryControllerState,
    JointTrajectoryPoint, TfMessage,
};
use crate::rt::clock::{now_ns, sleep_until_ns};

/// Wall clock: how long after a cycle's deadline the publisher looks for its command (ns).
pub(super) const HANDOFF_NS: i64 = 20_000;
/// Wall clock: how often it looks again while the loop is behind (ns).
pub(super) const POLL_NS: i64 = 20_000;
/// The longest it sleeps at once (a stopped loop, shutdown) (ns).
const MAX_SLEEP_NS: i64 = 50_000_000;

/// How the publisher learns that a command is there.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Wake {
    /// Sleep to the loop's next deadline + [`HANDOFF_NS`] (the loop never wakes it).
    Deadline,
    /// Parked; the loop unparks it after each push (simulated time).
    Unpark,
}

/// When to look next (monotonic ns), `now` after a pass that found nothing to publish:
/// the loop's next deadline + `HANDOFF_NS` if that is still ahead, else (the loop is late)
/// `now + POLL_NS`; never more than `MAX_SLEEP_NS` ahead. Pure.
pub(super) fn next_look_ns(now: i64, next_cycle_ns: i64) -> i64 {
    let at = next_cycle_ns + HANDOFF_NS;
    let at = if at > now { at } else { now + POLL_NS };
    at.min(now + MAX_SLEEP_NS)
}

/// `joint_commands` as `command_interface` says.
pub(super) enum CommandPublisher {
    /// `sensor_msgs/JointState`: `name` = `joint_names`, `effort` in that order.
    JointState(ros2_client::Publisher<JointState>),
    /// `std_msgs/Float64MultiArray`: `data[k]` = effort of `joint_names[order[k]]` (`joints`).
    Array(ros2_client::Publisher<Float64MultiArray>, [usize; 3]),
}

impl CommandPublisher {
    fn publish(&self, header: &m::Header, names: &[String], effort: &nalgebra::Vector3<f64>) -> bool {
        match self {
            Self::JointState(p) => p
                .publish(JointState {
                    header: header.clone(),
                    name: names.to_vec(),
                    position: vec![],
                    velocity: vec![],
                    effort: effort.as_slice().to_vec(),
                })
                .is_ok(),
            Self::Array(p, order) => p
                .publish(Float64MultiArray {
                    layout: Default::default(),
                    data: order.iter().map(|&i| effort[i]).collect(),
                })
                .is_ok(),
        }
    }
}

pub(super) struct Publishers {
    pub command: CommandPublisher,
    pub state: ros2_client::Publisher<JointTrajectoryControllerState>,
    pub fuzzy: ros2_client::Publisher<FuzzyPdState>,
    pub adaptive: ros2_client::Publisher<AdaptiveState>,
    /// `/tf` (publish_tf): publisher, base height, period and next time (monotonic ns).
    pub tf: Option<(ros2_client::Publisher<TfMessage>, f64, i64)>,
}

pub(super) fn run_publisher(
    shared: Arc<Shared>,
    pubs: Publishers,
    names: [String; 3],
    mode: Arc<Mutex<String>>,
    initial_theta: Vec<f64>,
    wake: Wake,
) {
    let _ = shared.publisher_thread.set(std::thread::current());
    let names: Vec<String> = names.to_vec();
    let mut next_tf_ns = 0i64;
    loop {
        let Some(o) = shared.outgoing.pop() else {
            if shared.shutdown.load(Relaxed) && shared.outgoing.is_empty() {
                break;
            }
            match wake {
                Wake::Unpark => std::thread::park_timeout(Duration::from_millis(50)),
                Wake::Deadline => sleep_until_ns(next_look_ns(now_ns(), shared.next_cycle_ns.load(Relaxed))),
            }
            continue;
        };
        let header = m::Header {
            stamp: m::Time::from_nanos(o.state.stamp_ns),
            frame_id: String::new(),
        };
        if let Some(tf) = &pubs.tf {
            publish_tf(tf, &mut next_tf_ns, &o, &header);
        }
        if !pubs.command.publish(&header, &names, &o.command.effort) {
            shared.stats.outgoing_dropped.fetch_add(1, Relaxed);
        } else {
            shared.commands_sent.fetch_add(1, Relaxed);
        }
        if o.fresh_state {
            shared.stats.latency.record((now_ns() - o.state.recv_ns).max(0) as u64);
        }
        if !o.with_state_topics {
            continue;
        }
        publish_state_topics(&shared, &pubs, &names, &mode, &initial_theta, &o, header);
    }
}

/// `/tf` of the answered state and the reference (frame `tool0_setpoint`), at most every period.
fn publish_tf(
    tf: &(ros2_client::Publisher<TfMessage>, f64, i64),
    next_tf_ns: &mut i64,
    o: &Outgoing,
    header: &m::Header,
) {
    let (tf, base_height_m, period_ns) = tf;
    let now = now_ns();
    if now >= *next_tf_ns {
        *next_tf_ns = now + period_ns;
        let mut transforms = crate::view::tf::link_transforms(*base_height_m, &o.state.position, header.stamp);
        transforms.push(crate::view::tf::setpoint_transform(
            *base_height_m,
            &o.reference.position,
            header.stamp,
        ));
        let _ = tf.publish(TfMessage { transforms });
    }
}

/// `controller_state`, `adaptive_state` (adaptive mode) and `fuzzy_state` of one command.
fn publish_state_topics(
    shared: &Shared,
    pubs: &Publishers,
    names: &[String],
    mode: &Mutex<String>,
    initial_theta: &[f64],
    o: &Outgoing,
    header: m::Header,
) {
    let v = |x: &nalgebra::Vector3<f64>| x.as_slice().to_vec();
    let point = |p: Vec<f64>, vel: Vec<f64>| JointTrajectoryPoint {
        positions: p,
        velocities: vel,
        ..Default::default()
    };
    let cs = JointTrajectoryControllerState {
        header: header.clone(),
        joint_names: names.to_vec(),
        reference: JointTrajectoryPoint {
            positions: v(&o.reference.position),
            velocities: v(&o.reference.velocity),
            accelerations: v(&o.reference.acceleration),
            ..Default::default()
        },
        feedback: point(v(&o.state.position), v(&o.state.velocity)),
        error: point(v(&o.command.error), v(&o.command.error_rate)),
        output: JointTrajectoryPoint {
            effort: v(&o.command.effort),
            ..Default::default()
        },
        speed_scaling_factor: 1.0,
        ..Default::default()
    };
    let _ = pubs.state.publish(cs);
    if let Some(est) = o.estimates {
        shared.estimates.write(est);
        let ad = AdaptiveState {
            header: header.clone(),
            names: est.names.iter().map(|n| n.to_string()).collect(),
            estimates: est.values.to_vec(),
            lower: est.lower.to_vec(),
            upper: est.upper.to_vec(),
            initial: initial_theta.to_vec(),
            joint_names: names.to_vec(),
            sliding: v(&o.command.sliding),
        };
        let _ = pubs.adaptive.publish(ad);
    }
    let fz = FuzzyPdState {
        header,
        joint_names: names.to_vec(),
        mode: mode.lock().map(|g| g.clone()).unwrap_or_default(),
        kp: v(&o.command.kp),
        kd: v(&o.command.kd),
        dw1: v(&o.command.dw1),
        dw2: v(&o.command.dw2),
        saturated: o.command.saturated.to_vec(),
        effort_unsaturated: v(&o.command.effort_unsaturated),
    };
    let _ = pubs.fuzzy.publish(fz);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn looks_just_after_the_next_deadline_and_polls_while_the_loop_is_late() {
        let t = 1_000_000_000i64;
        // the loop sleeps to t + 600 µs: look 20 µs after that
        assert_eq!(next_look_ns(t, t + 600_000), t + 600_000 + HANDOFF_NS);
        // its deadline passed 5 µs ago and nothing came (the loop woke late): poll
        assert_eq!(next_look_ns(t, t - 5_000 - HANDOFF_NS + 1), t + POLL_NS);
        assert_eq!(next_look_ns(t, t - 1_000_000), t + POLL_NS);
        // a loop that has not announced a deadline yet (0) or one far ahead: bounded sleep
        assert_eq!(next_look_ns(t, 0), t + POLL_NS);
        assert_eq!(next_look_ns(t, t + 10_000_000_000), t + MAX_SLEEP_NS);
    }
}
