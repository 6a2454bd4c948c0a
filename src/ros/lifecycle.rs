//! The ROS 2 managed-node (lifecycle) state machine, as `rcl_lifecycle`'s default state
//! machine defines it: pure data and transitions, no I/O, no clock.
//!
//! Primary states: `unconfigured` (1), `inactive` (2), `active` (3), `finalized` (4);
//! transition states: `configuring` (10), `cleaningup` (11), `shuttingdown` (12),
//! `activating` (13), `deactivating` (14), `errorprocessing` (15); ids and labels as
//! `lifecycle_msgs/msg/State` and Jazzy's `rcl_lifecycle` (`default_state_machine.c`:
//! the three shutdown transitions, ids 5/6/7, are all labelled `shutdown`, and every
//! outcome `transition_success` / `_failure` / `_error`; later releases renamed them).
//! `tests/ros2/lifecycle_probe.py` compares the graph with rclpy's own lifecycle node.
//!
//! A transition requested from a primary state ([`Machine::begin`]) moves to its
//! transition state; the node runs its step (configure, activate, ...) and reports the
//! outcome ([`Machine::finish`]), which moves to the goal primary state (success), back
//! (failure) or to `errorprocessing` and then `unconfigured` (error). Each move is one
//! [`Event`] (what `~/transition_event` publishes): two per requested transition, three
//! when an error is processed.

/// A lifecycle state: `(id, label)` as `lifecycle_msgs/msg/State`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum State {
    Unknown,
    Unconfigured,
    Inactive,
    Active,
    Finalized,
    Configuring,
    CleaningUp,
    ShuttingDown,
    Activating,
    Deactivating,
    ErrorProcessing,
}

impl State {
    /// Every state, in `rcl_lifecycle`'s registration order (what `~/get_available_states`
    /// lists).
    pub const ALL: [State; 11] = [
        State::Unknown,
        State::Unconfigured,
        State::Inactive,
        State::Active,
        State::Finalized,
        State::Configuring,
        State::CleaningUp,
        State::ShuttingDown,
        State::Activating,
        State::Deactivating,
        State::ErrorProcessing,
    ];

    /// `lifecycle_msgs/msg/State` id.
    pub fn id(self) -> u8 {
        match self {
            State::Unknown => 0,
            State::Unconfigured => 1,
            State::Inactive => 2,
            State::Active => 3,
            State::Finalized => 4,
            State::Configuring => 10,
            State::CleaningUp => 11,
            State::ShuttingDown => 12,
            State::Activating => 13,
            State::Deactivating => 14,
            State::ErrorProcessing => 15,
        }
    }

    /// `rcl_lifecycle`'s label.
    pub fn label(self) -> &'static str {
        match self {
            State::Unknown => "unknown",
            State::Unconfigured => "unconfigured",
            State::Inactive => "inactive",
            State::Active => "active",
            State::Finalized => "finalized",
            State::Configuring => "configuring",
            State::CleaningUp => "cleaningup",
            State::ShuttingDown => "shuttingdown",
            State::Activating => "activating",
            State::Deactivating => "deactivating",
            State::ErrorProcessing => "errorprocessing",
        }
    }

    /// A primary state (not a transition state).
    pub fn is_primary(self) -> bool {
        self.id() <= 4
    }
}

/// A transition of the default state machine: `(id, label, start, goal)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Transition {
    /// `lifecycle_msgs/msg/Transition` id.
    pub id: u8,
    /// `rcl_lifecycle`'s label.
    pub label: &'static str,
    pub start: State,
    pub goal: State,
}

const fn t(id: u8, label: &'static str, start: State, goal: State) -> Transition {
    Transition { id, label, start, goal }
}

/// Transition ids a client may request (`lifecycle_msgs/msg/Transition`).
pub mod id {
    pub const CONFIGURE: u8 = 1;
    pub const CLEANUP: u8 = 2;
    pub const ACTIVATE: u8 = 3;
    pub const DEACTIVATE: u8 = 4;
    pub const UNCONFIGURED_SHUTDOWN: u8 = 5;
    pub const INACTIVE_SHUTDOWN: u8 = 6;
    pub const ACTIVE_SHUTDOWN: u8 = 7;
}

use State as S;

/// Every transition, in `rcl_lifecycle`'s registration order (what
/// `~/get_transition_graph` lists): each requested transition followed by its
/// success / failure / error transitions, then error processing's.
pub const TRANSITIONS: [Transition; 25] = [
    t(1, "configure", S::Unconfigured, S::Configuring),
    t(10, "transition_success", S::Configuring, S::Inactive),
    t(11, "transition_failure", S::Configuring, S::Unconfigured),
    t(12, "transition_error", S::Configuring, S::ErrorProcessing),
    t(2, "cleanup", S::Inactive, S::CleaningUp),
    t(20, "transition_success", S::CleaningUp, S::Unconfigured),
    t(21, "transition_failure", S::CleaningUp, S::Inactive),
    t(22, "transition_error", S::CleaningUp, S::ErrorProcessing),
    t(3, "activate", S::Inactive, S::Activating),
    t(30, "transition_success", S::Activating, S::Active),
    t(31, "transition_failure", S::Activating, S::Inactive),
    t(32, "transition_error", S::Activating, S::ErrorProcessing),
    t(4, "deactivate", S::Active, S::Deactivating),
    t(40, "transition_success", S::Deactivating, S::Inactive),
    t(41, "transition_failure", S::Deactivating, S::Active),
    t(42, "transition_error", S::Deactivating, S::ErrorProcessing),
    t(5, "shutdown", S::Unconfigured, S::ShuttingDown),
    t(6, "shutdown", S::Inactive, S::ShuttingDown),
    t(7, "shutdown", S::Active, S::ShuttingDown),
    t(50, "transition_success", S::ShuttingDown, S::Finalized),
    t(51, "transition_failure", S::ShuttingDown, S::Finalized),
    t(52, "transition_error", S::ShuttingDown, S::ErrorProcessing),
    t(60, "transition_success", S::ErrorProcessing, S::Unconfigured),
    t(61, "transition_failure", S::ErrorProcessing, S::Finalized),
    t(62, "transition_error", S::ErrorProcessing, S::Finalized),
];

/// What a node's step for a transition may end with (`on_configure` & co. in rclcpp).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Outcome {
    Success,
    /// Refused (e.g. a bad gain file): back to the start state.
    Failure,
    /// Raised an error: through `errorprocessing` (which cleans up) to `unconfigured`.
    Error,
}

/// The step a node runs for a requested transition.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Step {
    Configure,
    Cleanup,
    Activate,
    Deactivate,
    Shutdown,
}

/// One state change: what `~/transition_event` publishes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Event {
    pub transition: Transition,
    pub start: State,
    pub goal: State,
}

/// Why a requested transition was not started.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum Refused {
    #[error("transition {requested} is not available in state `{state}` (available: {available})")]
    NotAvailable {
        requested: String,
        state: &'static str,
        available: String,
    },
    #[error("a transition is already running (state `{0}`)")]
    Busy(&'static str),
}

/// A started transition, to be finished with the node step's outcome.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[must_use = "finish the transition with the step's outcome"]
pub struct Pending {
    pub step: Step,
    requested: Transition,
}

/// The lifecycle state of one node.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Machine {
    state: State,
}

impl Default for Machine {
    fn default() -> Self {
        Self::new()
    }
}

impl Machine {
    /// A node just created: `unconfigured`.
    pub fn new() -> Self {
        Self {
            state: State::Unconfigured,
        }
    }

    pub fn state(&self) -> State {
        self.state
    }

    /// The transitions that start from the current state (`~/get_available_transitions`):
    /// from a primary state the requestable ones, from a transition state its outcomes.
    pub fn available(&self) -> impl Iterator<Item = &'static Transition> {
        let s = self.state;
        TRANSITIONS.iter().filter(move |t| t.start == s)
    }

    /// Start the transition `id` — or, when `label` is not empty, the one with that label
    /// (rclcpp: the label takes precedence, since `ros2 service call` leaves ids at 0).
    /// Returns the step the node must run, or why the request is refused (nothing
    /// changes then). `events` gets the move to the transition state.
    pub fn begin(&mut self, id: u8, label: &str, events: &mut Vec<Event>) -> Result<Pending, Refused> {
        if !self.state.is_primary() {
            return Err(Refused::Busy(self.state.label()));
        }
        let found = self
            .available()
            .find(|t| if label.is_empty() { t.id == id } else { t.label == label })
            .copied();
        let Some(tr) = found else {
            let requested = if label.is_empty() {
                format!("id {id}")
            } else {
                format!("`{label}`")
            };
            return Err(Refused::NotAvailable {
                requested,
                state: self.state.label(),
                available: self.available().map(|t| t.label).collect::<Vec<_>>().join(", "),
            });
        };
        let step = match tr.id {
            id::CONFIGURE => Step::Configure,
            id::CLEANUP => Step::Cleanup,
            id::ACTIVATE => Step::Activate,
            id::DEACTIVATE => Step::Deactivate,
            _ => Step::Shutdown,
        };
        self.go(tr, events);
        Ok(Pending { step, requested: tr })
    }

    /// Finish `pending` with the step's outcome; returns whether the requested
    /// transition succeeded (what `~/change_state` answers). An error is processed at
    /// once (errorprocessing → unconfigured: the node has cleaned up).
    pub fn finish(&mut self, pending: Pending, outcome: Outcome, events: &mut Vec<Event>) -> bool {
        let via = pending.requested.goal;
        let pick = |suffix: &str| {
            TRANSITIONS
                .iter()
                .find(|t| t.start == via && t.label == suffix)
                .copied()
        };
        let tr = match outcome {
            Outcome::Success => pick("transition_success"),
            Outcome::Failure => pick("transition_failure"),
            Outcome::Error => pick("transition_error"),
        };
        if let Some(tr) = tr {
            self.go(tr, events);
        }
        if self.state == State::ErrorProcessing {
            if let Some(tr) = TRANSITIONS.iter().find(|t| t.id == 60).copied() {
                self.go(tr, events);
            }
        }
        outcome == Outcome::Success
    }

    fn go(&mut self, tr: Transition, events: &mut Vec<Event>) {
        events.push(Event {
            transition: tr,
            start: self.state,
            goal: tr.goal,
        });
        self.state = tr.goal;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn walk(m: &mut Machine, id: u8, outcome: Outcome) -> (bool, Vec<Event>) {
        let mut ev = Vec::new();
        let p = m.begin(id, "", &mut ev).expect("available");
        let ok = m.finish(p, outcome, &mut ev);
        (ok, ev)
    }

    #[test]
    fn every_transition_goes_where_rcl_lifecycle_says() {
        let mut m = Machine::new();
        let (ok, ev) = walk(&mut m, id::CONFIGURE, Outcome::Success);
        assert!(ok);
        assert_eq!(
            ev.iter()
                .map(|e| (e.start.id(), e.transition.id, e.goal.id()))
                .collect::<Vec<_>>(),
            vec![(1, 1, 10), (10, 10, 2)]
        );
        assert_eq!(walk(&mut m, id::ACTIVATE, Outcome::Success).1[1].goal, State::Active);
        assert_eq!(
            walk(&mut m, id::DEACTIVATE, Outcome::Success).1[1].goal,
            State::Inactive
        );
        assert_eq!(
            walk(&mut m, id::CLEANUP, Outcome::Success).1[1].goal,
            State::Unconfigured
        );
        let (ok, ev) = walk(&mut m, id::UNCONFIGURED_SHUTDOWN, Outcome::Success);
        assert!(ok);
        assert_eq!((ev[0].goal, ev[1].goal), (State::ShuttingDown, State::Finalized));
        assert_eq!(m.available().count(), 0);
    }

    #[test]
    fn a_failed_configure_stays_unconfigured_and_an_error_is_processed() {
        let mut m = Machine::new();
        let (ok, ev) = walk(&mut m, id::CONFIGURE, Outcome::Failure);
        assert!(!ok);
        assert_eq!(m.state(), State::Unconfigured);
        assert_eq!(ev[1].transition.label, "transition_failure");
        walk(&mut m, id::CONFIGURE, Outcome::Success);
        let (ok, ev) = walk(&mut m, id::ACTIVATE, Outcome::Error);
        assert!(!ok);
        assert_eq!(
            ev.iter().map(|e| e.transition.id).collect::<Vec<_>>(),
            vec![3, 32, 60],
            "activate, its error, error processing's success"
        );
        assert_eq!(m.state(), State::Unconfigured);
    }

    #[test]
    fn invalid_requests_change_nothing() {
        let mut m = Machine::new();
        let mut ev = Vec::new();
        let e = m.begin(id::ACTIVATE, "", &mut ev).unwrap_err();
        assert!(e.to_string().contains("configure, shutdown"), "{e}");
        assert!(m.begin(0, "deactivate", &mut ev).is_err());
        assert!(ev.is_empty());
        assert_eq!(m.state(), State::Unconfigured);
        // the label wins over the id (ros2 service call leaves the id at 0)
        let p = m.begin(0, "configure", &mut ev).unwrap();
        assert_eq!(p.step, Step::Configure);
        // busy while the step runs
        assert!(matches!(m.begin(id::CONFIGURE, "", &mut ev), Err(Refused::Busy(_))));
        let _ = m.finish(p, Outcome::Success, &mut ev);
        assert_eq!(m.state(), State::Inactive);
    }

    #[test]
    fn shutdown_by_label_picks_the_id_of_the_current_state() {
        for (prep, sid, label) in [
            (vec![], id::UNCONFIGURED_SHUTDOWN, "shutdown"),
            (vec![id::CONFIGURE], id::INACTIVE_SHUTDOWN, "shutdown"),
            (vec![id::CONFIGURE, id::ACTIVATE], id::ACTIVE_SHUTDOWN, "shutdown"),
        ] {
            let mut m = Machine::new();
            for p in prep {
                walk(&mut m, p, Outcome::Success);
            }
            let mut ev = Vec::new();
            let p = m.begin(0, label, &mut ev).unwrap();
            assert_eq!((p.step, ev[0].transition.id), (Step::Shutdown, sid));
        }
    }

    #[test]
    fn ids_are_unique_and_every_state_is_reachable() {
        let mut ids: Vec<u8> = TRANSITIONS.iter().map(|t| t.id).collect();
        ids.sort();
        ids.dedup();
        assert_eq!(ids.len(), TRANSITIONS.len());
        for s in State::ALL
            .iter()
            .filter(|s| **s != State::Unknown && **s != State::Unconfigured)
        {
            assert!(TRANSITIONS.iter().any(|t| t.goal == *s), "{s:?}");
        }
    }
}
