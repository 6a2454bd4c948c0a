//! What the controller's I/O side, loop and publisher thread share: the hand-off slots, the
//! loop→publisher ring, the counters and the lifecycle flag (a leaf: the threads' modules
//! import it, it imports none of them).

use std::sync::atomic::{AtomicBool, AtomicI64, AtomicU64, Ordering::SeqCst};
use std::sync::OnceLock;
use std::thread::Thread;

use crate::action::tolerance::Verdict;
use crate::control::{Command, ControllerConfig, Estimates, Reference};
use crate::node::loop_core::{Activation, SetpointCmd};
use crate::ros::setpoint::StateSample;
use crate::rt::handoff::Slot;
use crate::rt::ring::Ring;
use crate::rt::stats::LoopStats;

/// How many items may wait for the publisher thread (256 periods: 0.26 s at 1 kHz).
pub(super) const OUTGOING_CAPACITY: usize = 256;

/// One cycle's output, as the loop hands it to whoever publishes it.
#[derive(Clone, Copy, Debug)]
pub(super) struct Outgoing {
    pub state: StateSample,
    pub reference: Reference,
    pub command: Command,
    /// A state-topic step (every `state_publish_every` commands).
    pub with_state_topics: bool,
    /// `/tf` is due with this command (`publish_tf`, at most every `SIM_TF_PERIOD_S`).
    pub with_tf: bool,
    /// The first command computed from this state (a held cycle's repeat: false).
    pub fresh_state: bool,
    /// The adaptive mode's estimates after this step (on state-topic steps only).
    pub estimates: Option<Estimates>,
}

/// The executing action goal as the loop saw it in its last cycle (for the feedback).
#[derive(Clone, Copy, Debug)]
pub(super) struct GoalSample {
    pub token: u64,
    /// Time into the goal's trajectory (s).
    pub t_s: f64,
    pub state: StateSample,
    pub reference: Reference,
}

/// Shared between the I/O side, the loop and the publisher thread.
pub(super) struct Shared {
    pub state: Slot<StateSample>,
    pub setpoint: Slot<SetpointCmd>,
    pub config: Slot<(ControllerConfig, f64)>,
    pub stats: LoopStats,
    pub shutdown: AtomicBool,
    /// Lifecycle: the loop runs its law and commands only while this is set.
    pub active: AtomicBool,
    /// Cycles run while inactive (no law, no command).
    pub inactive_cycles: AtomicU64,
    pub stale: AtomicBool,
    pub stale_events: AtomicU64,
    pub resume_events: AtomicU64,
    pub older_states: AtomicU64,
    pub commands_sent: AtomicU64,
    /// The phase lock's last error (ns; > 0: the cycle came later than wanted after the state).
    pub phase_error_ns: AtomicI64,
    /// The setpoint the loop applied last (read by the IAE monitor).
    pub activation: Slot<Activation>,
    /// ∫|e| dt per joint since that setpoint (f64 bits), from the IAE monitor.
    pub iae_bits: [AtomicU64; 3],
    /// The adaptive mode's newest estimates of a state-topic step (written by the loop).
    pub estimates: Slot<Estimates>,
    /// Commands (or, with `realtime.publish_on_loop`, state-topic and `/tf` steps) on their
    /// way to the publisher thread.
    pub outgoing: Ring<Outgoing>,
    /// Wall clock, for the publisher: the deadline after which it looks for its next item
    /// (monotonic ns): the one the loop sleeps to, or once that cycle's item is pushed, the
    /// next (with `realtime.publish_on_loop`: the next state-topic step's).
    pub next_cycle_ns: AtomicI64,
    /// The publisher thread is parked until the next push (it found a deadline passed
    /// and no command): the loop unparks it.
    pub publisher_waiting: AtomicBool,
    pub publisher_thread: OnceLock<Thread>,
    /// The loop waits (parked) for a late state (`state_grace`): the I/O side unparks it.
    pub waiting_for_state: AtomicBool,
    pub loop_thread: OnceLock<Thread>,
    /// The loop's verdict on the goal it judged: `(token, verdict)`.
    pub verdict: Slot<(u64, Verdict)>,
    /// The executing goal's last cycle.
    pub goal_sample: Slot<GoalSample>,
}

impl Shared {
    pub fn new() -> Self {
        Self {
            state: Slot::new(),
            setpoint: Slot::new(),
            config: Slot::new(),
            stats: LoopStats::default(),
            shutdown: AtomicBool::new(false),
            active: AtomicBool::new(false),
            inactive_cycles: AtomicU64::new(0),
            stale: AtomicBool::new(true),
            stale_events: AtomicU64::new(0),
            resume_events: AtomicU64::new(0),
            older_states: AtomicU64::new(0),
            commands_sent: AtomicU64::new(0),
            phase_error_ns: AtomicI64::new(0),
            activation: Slot::new(),
            iae_bits: [AtomicU64::new(0), AtomicU64::new(0), AtomicU64::new(0)],
            estimates: Slot::new(),
            outgoing: Ring::new(OUTGOING_CAPACITY),
            next_cycle_ns: AtomicI64::new(0),
            publisher_waiting: AtomicBool::new(false),
            publisher_thread: OnceLock::new(),
            waiting_for_state: AtomicBool::new(false),
            loop_thread: OnceLock::new(),
            verdict: Slot::new(),
            goal_sample: Slot::new(),
        }
    }

    /// The state intake, after each accepted state: wake a cycle that waits for it.
    pub fn state_arrived(&self) {
        if self.waiting_for_state.load(SeqCst) {
            if let Some(t) = self.loop_thread.get() {
                t.unpark();
            }
        }
    }
}
