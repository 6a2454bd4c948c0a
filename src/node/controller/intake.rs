//! The joint-state intake: each `joint_states` message validated
//! ([`state_from_msg`]), put in order against the last accepted stamp, written to the loop's
//! state slot and fed to the IAE monitor. One copy, run by one of two threads:
//!
//! - by RustDDS's event-loop thread, as the subscription's data listener (wall clock, with
//!   `realtime.take_states_on_event_loop`, the default; RustDDS patch 24): the thread that
//!   received the datagram takes the sample and hands it to the loop, so no thread is woken
//!   per state but the loop, and that only when a cycle waits for its state (`state_grace`);
//! - by the I/O thread (simulated time, where it then steps the loop, or with the parameter
//!   false).
//!
//! It sits behind a mutex that the I/O side and the listener share; the loop never takes it.

use std::sync::atomic::Ordering::Relaxed;
use std::sync::{Arc, Mutex, MutexGuard};

use ros2_client::Subscription;
use tracing::info;

use super::diagnostics::Rejections;
use super::shared::Shared;
use crate::node::iae::IaeMonitor;
use crate::node::loop_core::Activation;
use crate::ros::msgs::JointState;
use crate::ros::node_params::ControllerParams;
use crate::ros::setpoint::state_from_msg;
use crate::rt::clock::now_ns;

/// The most samples one listener call takes (a burst beyond it waits for the next datagram,
/// which calls the listener again).
const STATES_PER_CALL: usize = 64;

/// The refusals' log and counts, shared by the I/O side and the intake.
pub(super) type SharedRejections = Arc<Mutex<Rejections>>;

/// `m`'s guard, also after a panic elsewhere poisoned it (the data stays usable).
pub(super) fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// What the intake keeps between states.
pub(super) struct StateIntake {
    joint_names: [String; 3],
    use_sim_time: bool,
    state_timeout_ns: i64,
    /// Stamp and receive time of the last accepted state.
    last_stamp: Option<i64>,
    last_accept_ns: i64,
    iae: IaeMonitor,
    rejections: SharedRejections,
    /// The configuration's loop share (`None` while unconfigured: states are dropped).
    shared: Option<Arc<Shared>>,
}

impl StateIntake {
    pub fn new(p: &ControllerParams, rejections: SharedRejections) -> Self {
        Self {
            joint_names: p.joint_names.clone(),
            use_sim_time: p.use_sim_time,
            state_timeout_ns: (p.state_timeout_s * 1e9) as i64,
            last_stamp: None,
            last_accept_ns: 0,
            iae: IaeMonitor::new(),
            rejections,
            shared: None,
        }
    }

    /// A new configuration (`shared`), or none (cleanup): everything from the start.
    pub fn reset(&mut self, p: &ControllerParams, shared: Option<Arc<Shared>>) {
        *self = Self::new(p, self.rejections.clone());
        self.shared = shared;
    }

    /// The parameters that changed (`state_timeout`).
    pub fn apply(&mut self, p: &ControllerParams) {
        self.state_timeout_ns = (p.state_timeout_s * 1e9) as i64;
    }

    /// The stamp of the last accepted state (plant time, ns).
    pub fn last_stamp(&self) -> Option<i64> {
        self.last_stamp
    }

    /// The loop applied a setpoint: the IAE from there.
    pub fn on_activation(&mut self, a: Activation) {
        self.iae.on_activation(a);
    }

    /// A message that could not be decoded: refused.
    pub fn undecodable(&self, e: impl std::fmt::Debug) {
        lock(&self.rejections).push(format!("joint_states: undecodable message: {e:?}"));
    }

    /// A joint state received at `recv_ns` (monotonic): validated, then written to the loop's
    /// slot unless it is older than the last (in lockstep a repeat is answered again; after a
    /// silence an older stamp is a restarted plant clock). Whether it was accepted; the
    /// caller wakes (or, in lockstep, steps) the loop.
    pub fn on_state(&mut self, msg: &JointState, recv_ns: i64) -> bool {
        // borrowed, not cloned: no reference count touched per state
        let Some(shared) = self.shared.as_deref() else {
            return false;
        };
        let s = match state_from_msg(msg, &self.joint_names, recv_ns) {
            Ok(s) => s,
            Err(e) => {
                lock(&self.rejections).push(e);
                return false;
            }
        };
        let sim = self.use_sim_time;
        // in lockstep the sim repeats a state it got no answer for: answer it again
        let repeat_ok = sim && self.last_stamp == Some(s.stamp_ns);
        // in simulated time, after a silence longer than state_timeout an older stamp is a
        // restarted plant clock, not a late sample: start over
        let silent = sim && s.recv_ns - self.last_accept_ns > self.state_timeout_ns;
        let last = self.last_stamp.unwrap_or_default();
        if silent && self.last_stamp.is_some_and(|l| s.stamp_ns < l) {
            info!(
                "joint_states: plant clock restarted ({} ns after {last} ns) after a silence; starting over",
                s.stamp_ns
            );
        }
        if !repeat_ok && !silent && self.last_stamp.is_some_and(|l| s.stamp_ns <= l) {
            shared.older_states.fetch_add(1, Relaxed);
            lock(&self.rejections).push(format!(
                "joint_states: stamp {} ns is not newer than the last accepted {last} ns (late, duplicated or out of order)",
                s.stamp_ns
            ));
            return false;
        }
        let fresh = self.last_stamp != Some(s.stamp_ns);
        self.last_stamp = Some(s.stamp_ns);
        self.last_accept_ns = s.recv_ns;
        shared.state.write(s);
        if fresh {
            self.iae.on_state(s.stamp_ns, &s.position);
            let v = self.iae.iae();
            for (i, a) in shared.iae_bits.iter().enumerate() {
                a.store(v[i].to_bits(), Relaxed);
            }
        }
        true
    }
}

/// Wall clock: make `intake` the data listener of `states` (RustDDS patch 24). Called on the
/// event-loop thread for each datagram that brought data: it takes what is there (up to
/// [`STATES_PER_CALL`]), stamps each with the time of the take (the datagram's arrival, to
/// within the take itself), and wakes a cycle waiting for it. It holds the subscription
/// weakly: the I/O side owns it, and [`stop_listening`] before dropping it.
pub(super) fn listen(states: &Arc<Subscription<JointState>>, intake: Arc<Mutex<StateIntake>>) {
    let weak = Arc::downgrade(states);
    states.set_data_listener(Some(Arc::new(move || {
        let Some(sub) = weak.upgrade() else {
            return;
        };
        let mut g = lock(&intake);
        for _ in 0..STATES_PER_CALL {
            match sub.take() {
                Ok(None) => break,
                Ok(Some((msg, _))) => {
                    if g.on_state(&msg, now_ns()) {
                        if let Some(s) = &g.shared {
                            s.state_arrived();
                        }
                    }
                }
                Err(e) => g.undecodable(e),
            }
        }
    })));
}

/// The listener off again (cleanup, before the subscription is dropped).
pub(super) fn stop_listening(states: &Subscription<JointState>) {
    states.set_data_listener(None);
}
