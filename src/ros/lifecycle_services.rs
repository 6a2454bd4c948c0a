//! The ROS 2 lifecycle interface of a managed node, as `rclcpp_lifecycle` exposes it:
//! services `~/change_state`, `~/get_state`, `~/get_available_states`,
//! `~/get_available_transitions`, `~/get_transition_graph` (`lifecycle_msgs/srv/*`, in
//! both request mappings of the Jazzy RMWs, [`super::services`]) and the topic
//! `~/transition_event` (`lifecycle_msgs/msg/TransitionEvent`, one sample per state
//! change: two per transition). The state machine itself is pure code
//! ([`super::lifecycle`]); the node's steps run inside [`LifecycleServices::poll`]
//! (as rclcpp runs `on_configure` & co. inside the `change_state` callback), so the reply
//! says whether the step succeeded.

use ros2_client::{Node, Publisher};
use serde::{Deserialize, Serialize};
use tracing::{info, warn};

use super::bus::qos_publisher;
use super::lifecycle::{Event, Machine, Outcome, State, Step, Transition, TRANSITIONS};
use super::msgs::{LifecycleState, LifecycleTransition, TransitionDescription, TransitionEvent};
use super::services::{decode_exact, encode, DualServices, Request, ServiceSpec};

const fn spec(name: &'static str, ty: &'static str) -> ServiceSpec {
    ServiceSpec {
        name,
        pkg: "lifecycle_msgs",
        namespace: "srv",
        ty,
    }
}

/// `~/<name>` and `lifecycle_msgs/srv/<Type>` of each lifecycle service.
const SPECS: [ServiceSpec; 5] = [
    spec("change_state", "ChangeState"),
    spec("get_state", "GetState"),
    spec("get_available_states", "GetAvailableStates"),
    spec("get_available_transitions", "GetAvailableTransitions"),
    spec("get_transition_graph", "GetAvailableTransitions"),
];

/// `lifecycle_msgs/srv/ChangeState` request.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Eq, Default)]
pub struct ChangeStateRequest {
    pub transition: LifecycleTransition,
}

/// `lifecycle_msgs/srv/ChangeState` response.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Eq, Default)]
pub struct ChangeStateResponse {
    pub success: bool,
}

/// `lifecycle_msgs/srv/GetState` response.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Eq, Default)]
pub struct GetStateResponse {
    pub current_state: LifecycleState,
}

/// `lifecycle_msgs/srv/GetAvailableStates` response.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Eq, Default)]
pub struct GetAvailableStatesResponse {
    pub available_states: Vec<LifecycleState>,
}

/// `lifecycle_msgs/srv/GetAvailableTransitions` response (also `~/get_transition_graph`'s).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Eq, Default)]
pub struct GetAvailableTransitionsResponse {
    pub available_transitions: Vec<TransitionDescription>,
}

/// The wire form of a state.
pub fn state_msg(s: State) -> LifecycleState {
    LifecycleState {
        id: s.id(),
        label: s.label().to_string(),
    }
}

/// The wire form of a transition with its start and goal states.
pub fn description_msg(t: &Transition) -> TransitionDescription {
    TransitionDescription {
        transition: LifecycleTransition {
            id: t.id,
            label: t.label.to_string(),
        },
        start_state: state_msg(t.start),
        goal_state: state_msg(t.goal),
    }
}

/// The wire form of a state change, stamped `timestamp_ns` (wall clock).
pub fn event_msg(e: &Event, timestamp_ns: u64) -> TransitionEvent {
    TransitionEvent {
        timestamp: timestamp_ns,
        transition: LifecycleTransition {
            id: e.transition.id,
            label: e.transition.label.to_string(),
        },
        start_state: state_msg(e.start),
        goal_state: state_msg(e.goal),
    }
}

/// A request with no fields carries rosidl's one `uint8` member; accept it, or nothing.
fn check_empty_request(body: &[u8]) -> Result<(), String> {
    if body.len() <= 4 {
        Ok(())
    } else {
        Err(format!("{} bytes for a request with no fields", body.len()))
    }
}

/// The lifecycle services and `~/transition_event` of one node.
pub struct LifecycleServices {
    core: DualServices,
    events: Publisher<TransitionEvent>,
    fqn: String,
}

impl LifecycleServices {
    /// Create the five services and the `~/transition_event` publisher (reliable,
    /// volatile, keep last 10, as rcl_lifecycle's) of `node`.
    pub fn new(node: &mut Node) -> anyhow::Result<Self> {
        let core = DualServices::new(node, &SPECS)?;
        let fqn = node.fully_qualified_name();
        let events = super::bus::publisher::<TransitionEvent>(
            node,
            &format!("{}/transition_event", fqn.trim_end_matches('/')),
            &qos_publisher(10),
        )?;
        Ok(Self { core, events, fqn })
    }

    /// Call `wake` when a request arrives ([`DualServices::set_wake`]).
    pub fn set_wake(&self, wake: &ros2_client::dds::rustdds::DataListener) {
        self.core.set_wake(wake);
    }

    /// Work left that no arrival announces ([`DualServices::busy`]).
    pub fn busy(&self) -> bool {
        self.core.busy()
    }

    /// Publish `events` on `~/transition_event` and log each change.
    pub fn publish(&self, events: &[Event]) {
        for e in events {
            info!(
                "{}: lifecycle {} → {} ({})",
                self.fqn,
                e.start.label(),
                e.goal.label(),
                e.transition.label
            );
            let _ = self.events.publish(event_msg(e, wall_ns()));
        }
    }

    /// Request the transition `id`/`label` of `machine` and run its step with `run` (given
    /// the primary state it starts from), publishing the events; returns whether it
    /// succeeded (refusals are logged).
    pub fn request(
        &self,
        machine: &mut Machine,
        id: u8,
        label: &str,
        run: &mut dyn FnMut(Step, State) -> Outcome,
    ) -> bool {
        let from = machine.state();
        let mut events = Vec::with_capacity(3);
        let pending = match machine.begin(id, label, &mut events) {
            Ok(p) => p,
            Err(e) => {
                warn!("{}: change_state refused: {e}", self.fqn);
                return false;
            }
        };
        self.publish(&events);
        events.clear();
        let outcome = run(pending.step, from);
        let ok = machine.finish(pending, outcome, &mut events);
        self.publish(&events);
        ok
    }

    /// Answer every pending lifecycle request; a `change_state` runs the node's step with
    /// `run` before it is answered. Returns how many requests were answered.
    pub fn poll(&self, machine: &mut Machine, run: &mut dyn FnMut(Step, State) -> Outcome) -> usize {
        self.core.poll(&mut |r: Request<'_>| match r.index {
            0 => {
                let q: ChangeStateRequest = decode_exact(r.body, r.encoding)?;
                let success = self.request(machine, q.transition.id, &q.transition.label, run);
                encode(&ChangeStateResponse { success })
            }
            1 => {
                check_empty_request(r.body)?;
                encode(&GetStateResponse {
                    current_state: state_msg(machine.state()),
                })
            }
            2 => {
                check_empty_request(r.body)?;
                encode(&GetAvailableStatesResponse {
                    available_states: State::ALL.iter().map(|s| state_msg(*s)).collect(),
                })
            }
            3 => {
                check_empty_request(r.body)?;
                encode(&GetAvailableTransitionsResponse {
                    available_transitions: machine.available().map(description_msg).collect(),
                })
            }
            _ => {
                check_empty_request(r.body)?;
                encode(&GetAvailableTransitionsResponse {
                    available_transitions: TRANSITIONS.iter().map(description_msg).collect(),
                })
            }
        })
    }
}

fn wall_ns() -> u64 {
    let (sec, nanosec) = crate::rt::clock::wall_time();
    (sec.max(0) as u64) * 1_000_000_000 + nanosec as u64
}
