//! What the controller puts on the bus, and the thread that does it off the loop.
//!
//! Two parts ([`Publishing`]): [`CommandOut`] — `joint_commands` in the type
//! `command_interface` names — and [`StateOut`] — every `state_publish_every` commands the
//! state topics (`controller_state`, `fuzzy_state`, `adaptive_state`), `/tf` when
//! `publish_tf`. On the wall clock with `realtime.publish_on_loop` (the default) the loop
//! thread sends each command itself right after its cycle, as ros2_control's `write()` runs
//! on the control thread, and the publisher thread (one SCHED_FIFO priority below the loop)
//! publishes the rest, as its realtime publishers do a broadcaster's topics; without it the
//! publisher thread sends everything. A state topic nobody reads is not built at all
//! ([`StateReaders`]: the writers' matched-reader counts, RustDDS patch 26), and the loop
//! hands a state-topic step over only while one is read, so an unread controller wakes no
//! publisher thread.
//!
//! How the publisher thread finds its work ([`idle`]): the loop does not wake it on time,
//! so this thread sleeps to each cycle's deadline plus [`HANDOFF_NS`] and takes what the
//! loop pushed. `Shared::next_cycle_ns` is the deadline the loop sleeps to, or once a
//! cycle's command is computed, the next one. When the publisher wakes after a deadline
//! whose item is not there yet (the loop woke late, or waits for a late state), it parks
//! with `Shared::publisher_waiting` set, and that one push unparks it: the loop makes a
//! wake-up syscall only in a cycle that is late anyway. An item waits ≈ `HANDOFF_NS` − (the
//! loop's wake-up lateness + its compute) on time. With nothing to expect (the commands on
//! the loop, no state topic read) it sleeps 50 ms at a time, or the `/tf` period. In
//! simulated time there is no publisher thread: the I/O thread steps the loop per state and
//! publishes through the same [`Publishing`] (lockstep has no deadline to protect, and each
//! thread hop is a wake-up in every round trip), as the sim's I/O thread steps its plant.

use std::sync::atomic::Ordering::{Relaxed, SeqCst};
use std::sync::{Arc, Mutex};

use super::shared::{Outgoing, Shared};
use crate::ros::msgs::{
    self as m, AdaptiveState, Float64MultiArray, FuzzyPdState, JointState, JointTrajectoryControllerState,
    JointTrajectoryPoint, TfMessage,
};
use crate::rt::clock::{now_ns, sleep_until_ns};

/// Wall clock: how long after a cycle's deadline the publisher looks for its command (ns).
pub(super) const HANDOFF_NS: i64 = 20_000;
/// The longest it sleeps or parks at once (a stopped loop, shutdown) (ns).
const MAX_SLEEP_NS: i64 = 50_000_000;

/// What the publisher does after a pass that found nothing to publish.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Idle {
    /// Sleep to this time (monotonic ns): the next deadline + `HANDOFF_NS`.
    SleepUntil(i64),
    /// That time has passed and nothing came: park until the loop's push unparks it
    /// (at most `MAX_SLEEP_NS`).
    Park,
}

/// [`Idle`] at `now` given the loop's `next_cycle_ns`. Pure.
pub(super) fn idle(now: i64, next_cycle_ns: i64) -> Idle {
    let at = next_cycle_ns + HANDOFF_NS;
    if at > now {
        Idle::SleepUntil(at.min(now + MAX_SLEEP_NS))
    } else {
        Idle::Park
    }
}

/// `joint_commands` as `command_interface` says.
pub(super) enum CommandPublisher {
    /// `sensor_msgs/JointState`: `name` = `joint_names`, `effort` in that order.
    JointState(ros2_client::Publisher<JointState>),
    /// `std_msgs/Float64MultiArray`: `data[k]` = effort of `joint_names[order[k]]` (`joints`).
    Array(ros2_client::Publisher<Float64MultiArray>, [usize; 3]),
}

impl CommandPublisher {
    /// Let the publisher thread send the commands itself while every subscriber is
    /// best-effort (RustDDS patch 23: one DDS event-loop wake-up fewer per cycle).
    pub(super) fn set_direct_send(&self, enabled: bool) {
        match self {
            Self::JointState(p) => p.set_direct_send(enabled),
            Self::Array(p, _) => p.set_direct_send(enabled),
        }
    }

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
    /// `/tf` (publish_tf): publisher, base height, period (ns; the loop marks the commands
    /// it is due with, `Outgoing::with_tf`).
    pub tf: Option<(ros2_client::Publisher<TfMessage>, f64, i64)>,
}

/// Whether anybody reads the state topics (`controller_state`, `fuzzy_state`,
/// `adaptive_state`): their writers' matched-reader counts (RustDDS patch 26), atomic loads
/// the loop may make. The writers are VOLATILE, so a sample nobody is matched for would
/// reach nobody, not even a reader that matches later: skipping it loses nothing.
#[derive(Clone)]
pub(super) struct StateReaders([ros2_client::dds::rustdds::MatchedReaders; 3]);

impl StateReaders {
    /// Some state topic has a reader.
    pub fn any(&self) -> bool {
        self.0.iter().any(|m| m.count() > 0)
    }
}

/// `joint_commands`: put on the bus by the loop thread (`realtime.publish_on_loop`, the
/// default) or by the publisher thread.
pub(super) struct CommandOut {
    shared: Arc<Shared>,
    command: CommandPublisher,
    names: Vec<String>,
}

impl CommandOut {
    /// Put one command on the bus, count it, record its latency (first command of its state
    /// only). A command computed before a deactivation but still queued when it came is
    /// dropped: nothing reaches the hardware once the controller is inactive, however late
    /// this thread runs.
    pub fn publish(&self, o: &Outgoing) {
        let shared = &self.shared;
        if !shared.active.load(SeqCst) {
            return;
        }
        if !self.command.publish(&header_of(o), &self.names, &o.command.effort) {
            shared.stats.outgoing_dropped.fetch_add(1, Relaxed);
        } else {
            shared.commands_sent.fetch_add(1, Relaxed);
        }
        if o.fresh_state {
            shared.stats.latency.record((now_ns() - o.state.recv_ns).max(0) as u64);
        }
    }
}

/// The state topics and `/tf`: always off the real-time thread on the wall clock (the
/// publisher thread), as ros2_control's realtime publishers keep a broadcaster's topics.
pub(super) struct StateOut {
    shared: Arc<Shared>,
    state: ros2_client::Publisher<JointTrajectoryControllerState>,
    fuzzy: ros2_client::Publisher<FuzzyPdState>,
    adaptive: ros2_client::Publisher<AdaptiveState>,
    /// `/tf`: publisher, base height, period (ns).
    tf: Option<(ros2_client::Publisher<TfMessage>, f64, i64)>,
    names: Vec<String>,
    mode: Arc<Mutex<String>>,
    initial_theta: Vec<f64>,
    /// Build every sample, read or not (simulated time: see `start_threads`).
    always: bool,
}

impl StateOut {
    /// What a pushed [`Outgoing`] asks for: `/tf` when due, the state topics on state-topic
    /// steps — on the wall clock each only while a reader is matched (nothing is built for
    /// nobody), in simulated time each (`always`).
    pub fn publish(&self, o: &Outgoing) {
        if !self.shared.active.load(SeqCst) {
            return;
        }
        let header = header_of(o);
        if let (Some(tf), true) = (&self.tf, o.with_tf) {
            publish_tf(tf, o, &header);
        }
        if o.with_state_topics {
            self.publish_state_topics(o, header);
        }
    }

    /// Whether to build a sample for a writer with these readers.
    fn read(&self, m: &ros2_client::dds::rustdds::MatchedReaders) -> bool {
        self.always || m.count() > 0
    }

    /// `controller_state`, `adaptive_state` (adaptive mode) and `fuzzy_state` of one
    /// command, each if somebody reads it.
    fn publish_state_topics(&self, o: &Outgoing, header: m::Header) {
        let names = &self.names;
        let v = |x: &nalgebra::Vector3<f64>| x.as_slice().to_vec();
        let point = |p: Vec<f64>, vel: Vec<f64>| JointTrajectoryPoint {
            positions: p,
            velocities: vel,
            ..Default::default()
        };
        if self.read(&self.state.matched_readers()) {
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
            let _ = self.state.publish(cs);
        }
        if let (Some(est), true) = (o.estimates, self.read(&self.adaptive.matched_readers())) {
            let ad = AdaptiveState {
                header: header.clone(),
                names: est.names.iter().map(|n| n.to_string()).collect(),
                estimates: est.values.to_vec(),
                lower: est.lower.to_vec(),
                upper: est.upper.to_vec(),
                initial: self.initial_theta.to_vec(),
                joint_names: names.to_vec(),
                sliding: v(&o.command.sliding),
            };
            let _ = self.adaptive.publish(ad);
        }
        if self.read(&self.fuzzy.matched_readers()) {
            let fz = FuzzyPdState {
                header,
                joint_names: names.to_vec(),
                mode: self.mode.lock().map(|g| g.clone()).unwrap_or_default(),
                kp: v(&o.command.kp),
                kd: v(&o.command.kd),
                dw1: v(&o.command.dw1),
                dw2: v(&o.command.dw2),
                saturated: o.command.saturated.to_vec(),
                effort_unsaturated: v(&o.command.effort_unsaturated),
            };
            let _ = self.fuzzy.publish(fz);
        }
    }
}

fn header_of(o: &Outgoing) -> m::Header {
    m::Header {
        stamp: m::Time::from_nanos(o.state.stamp_ns),
        frame_id: String::new(),
    }
}

/// Everything the controller publishes per cycle: split between the loop thread (the
/// commands) and the publisher thread (the rest) with `realtime.publish_on_loop`, all on
/// the publisher thread without it, all on the I/O thread in simulated time.
pub(super) struct Publishing {
    pub commands: CommandOut,
    pub states: StateOut,
}

impl Publishing {
    /// `always_build_states`: build every state-topic sample, read or not (simulated time).
    pub fn new(
        shared: Arc<Shared>,
        pubs: Publishers,
        names: [String; 3],
        mode: Arc<Mutex<String>>,
        initial_theta: Vec<f64>,
        always_build_states: bool,
    ) -> Self {
        let names = names.to_vec();
        Self {
            commands: CommandOut {
                shared: shared.clone(),
                command: pubs.command,
                names: names.clone(),
            },
            states: StateOut {
                shared,
                state: pubs.state,
                fuzzy: pubs.fuzzy,
                adaptive: pubs.adaptive,
                tf: pubs.tf,
                names,
                mode,
                initial_theta,
                always: always_build_states,
            },
        }
    }

    /// Who reads the state topics (for the loop: it hands a state-topic step over only
    /// then, with `realtime.publish_on_loop`).
    pub fn state_readers(&self) -> StateReaders {
        let s = &self.states;
        StateReaders([
            s.state.matched_readers(),
            s.fuzzy.matched_readers(),
            s.adaptive.matched_readers(),
        ])
    }

    /// One pushed [`Outgoing`]: its command, then what else it asks for.
    pub fn publish(&self, o: &Outgoing) {
        self.commands.publish(o);
        self.states.publish(o);
    }
}

/// What the publisher thread publishes: everything, or with `realtime.publish_on_loop`
/// the state topics and `/tf` only (the loop sends the commands).
pub(super) enum PublisherWork {
    All(Box<Publishing>),
    States(Box<StateOut>, StateReaders),
}

impl PublisherWork {
    fn publish(&self, o: &Outgoing) {
        match self {
            Self::All(p) => p.publish(o),
            Self::States(s, _) => s.publish(o),
        }
    }

    /// Whether the loop pushes every cycle (commands) or only while a state topic is read.
    /// A thread with nothing to expect sleeps [`MAX_SLEEP_NS`] at a time (or the `/tf`
    /// period, which the loop marks on its own clock, when that is shorter).
    fn idle_sleep_ns(&self) -> Option<i64> {
        match self {
            Self::All(_) => None,
            Self::States(s, readers) if !readers.any() => {
                Some(s.tf.as_ref().map_or(MAX_SLEEP_NS, |t| t.2.min(MAX_SLEEP_NS)))
            }
            Self::States(..) => None,
        }
    }
}

/// The publisher thread (wall clock): each item the loop pushed, found just after its
/// cycle's deadline (see the module's text), until shutdown.
pub(super) fn run_publisher(work: PublisherWork, shared: Arc<Shared>) {
    let _ = shared.publisher_thread.set(std::thread::current());
    loop {
        match shared.outgoing.pop() {
            Some(o) => work.publish(&o),
            None if shared.shutdown.load(Relaxed) => break,
            None => match work.idle_sleep_ns() {
                Some(ns) => sleep_until_ns(now_ns() + ns),
                None => match idle(now_ns(), shared.next_cycle_ns.load(SeqCst)) {
                    Idle::SleepUntil(t) => sleep_until_ns(t),
                    Idle::Park => {
                        // (Dekker: either the loop sees the flag after its push, or this sees
                        // the pushed command; an unpark before the park makes it return at once)
                        shared.publisher_waiting.store(true, SeqCst);
                        std::sync::atomic::fence(SeqCst);
                        if shared.outgoing.is_empty() && !shared.shutdown.load(Relaxed) {
                            std::thread::park_timeout(std::time::Duration::from_nanos(MAX_SLEEP_NS as u64));
                        }
                        shared.publisher_waiting.store(false, SeqCst);
                    }
                },
            },
        }
    }
}

/// `/tf` of the answered state and the reference (frame `tool0_setpoint`).
fn publish_tf(tf: &(ros2_client::Publisher<TfMessage>, f64, i64), o: &Outgoing, header: &m::Header) {
    let (tf, base_height_m, _) = tf;
    let mut transforms = crate::view::tf::link_transforms(*base_height_m, &o.state.position, header.stamp);
    transforms.push(crate::view::tf::setpoint_transform(
        *base_height_m,
        &o.reference.position,
        header.stamp,
    ));
    let _ = tf.publish(TfMessage { transforms });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn looks_just_after_the_next_deadline_and_parks_while_the_loop_is_late() {
        let t = 1_000_000_000i64;
        // the loop sleeps to t + 600 µs: look 20 µs after that
        assert_eq!(idle(t, t + 600_000), Idle::SleepUntil(t + 600_000 + HANDOFF_NS));
        assert_eq!(idle(t, t - HANDOFF_NS + 1), Idle::SleepUntil(t + 1));
        // deadline + 20 µs has passed and nothing came (the loop woke late, or waits for
        // a late state): park until its push
        assert_eq!(idle(t, t - HANDOFF_NS), Idle::Park);
        assert_eq!(idle(t, t - 1_000_000), Idle::Park);
        // a loop that has not announced a deadline yet (0); one far ahead: bounded sleep
        assert_eq!(idle(t, 0), Idle::Park);
        assert_eq!(idle(t, t + 10_000_000_000), Idle::SleepUntil(t + MAX_SLEEP_NS));
    }
}
