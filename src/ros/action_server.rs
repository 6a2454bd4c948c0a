//! `rpp_controller`'s `~/follow_joint_trajectory` action server
//! (`control_msgs/action/FollowJointTrajectory`, as ros2_controllers'
//! joint_trajectory_controller serves it), on the bus: its three services on the
//! dual-mapping endpoints of [`super::services`] (`_action/send_goal`, `_action/cancel_goal`,
//! `_action/get_result`: answered in the request mapping of either Jazzy RMW), its
//! `_action/feedback` (reliable, volatile) and `_action/status` (reliable, transient local,
//! keep last 1: a late subscriber sees the last statuses) writers, every endpoint listed in
//! the node's `ros_discovery_info` and carrying its rosidl type hash.
//!
//! The rules are [`crate::action`]'s; the node supplies what a goal needs through
//! [`GoalSink`] (whether it is active, its clock, starting and canceling the motion).

use serde::{Deserialize, Serialize};

use crate::action::goals::{status, GoalId, Goals, Outcome, ResultQuery};
use crate::action::{error_code, text};
use crate::ros::msgs::{
    Duration, GoalInfo, GoalStatus, GoalStatusArray, Header, JointComponentTolerance, JointTolerance, JointTrajectory,
    JointTrajectoryPoint, MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint, Time, Uuid,
};
use crate::ros::services::{decode_exact, encode, Answer, DualServices, RawWriter, Request, ServiceSpec};

/// `FollowJointTrajectory_Goal`.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
pub struct Goal {
    pub trajectory: JointTrajectory,
    pub multi_dof_trajectory: MultiDOFJointTrajectory,
    pub path_tolerance: Vec<JointTolerance>,
    pub component_path_tolerance: Vec<JointComponentTolerance>,
    pub goal_tolerance: Vec<JointTolerance>,
    pub component_goal_tolerance: Vec<JointComponentTolerance>,
    pub goal_time_tolerance: Duration,
}

/// `FollowJointTrajectory_Result`.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
pub struct ActionResult {
    pub error_code: i32,
    pub error_string: String,
}

/// `FollowJointTrajectory_Feedback`.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
pub struct Feedback {
    pub header: Header,
    pub joint_names: Vec<String>,
    pub desired: JointTrajectoryPoint,
    pub actual: JointTrajectoryPoint,
    pub error: JointTrajectoryPoint,
    pub multi_dof_joint_names: Vec<String>,
    pub multi_dof_desired: MultiDOFJointTrajectoryPoint,
    pub multi_dof_actual: MultiDOFJointTrajectoryPoint,
    pub multi_dof_error: MultiDOFJointTrajectoryPoint,
}

/// `FollowJointTrajectory_SendGoal_Request`.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
pub struct SendGoalRequest {
    pub goal_id: Uuid,
    pub goal: Goal,
}

/// `FollowJointTrajectory_SendGoal_Response`.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
pub struct SendGoalResponse {
    pub accepted: bool,
    pub stamp: Time,
}

/// `FollowJointTrajectory_GetResult_Request`.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
pub struct GetResultRequest {
    pub goal_id: Uuid,
}

/// `FollowJointTrajectory_GetResult_Response`.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
pub struct GetResultResponse {
    pub status: i8,
    pub result: ActionResult,
}

/// `FollowJointTrajectory_FeedbackMessage`.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
pub struct FeedbackMessage {
    pub goal_id: Uuid,
    pub feedback: Feedback,
}

/// `action_msgs/CancelGoal_Request`.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
pub struct CancelGoalRequest {
    pub goal_info: GoalInfo,
}

/// `action_msgs/CancelGoal_Response`.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
pub struct CancelGoalResponse {
    pub return_code: i8,
    pub goals_canceling: Vec<GoalInfo>,
}

/// The action's name under the node.
pub const ACTION: &str = "follow_joint_trajectory";

const SEND_GOAL: usize = 0;
const CANCEL_GOAL: usize = 1;

const SPECS: [ServiceSpec; 3] = [
    ServiceSpec {
        name: "follow_joint_trajectory/_action/send_goal",
        pkg: "control_msgs",
        namespace: "action",
        ty: "FollowJointTrajectory_SendGoal",
    },
    ServiceSpec {
        name: "follow_joint_trajectory/_action/cancel_goal",
        pkg: "action_msgs",
        namespace: "srv",
        ty: "CancelGoal",
    },
    ServiceSpec {
        name: "follow_joint_trajectory/_action/get_result",
        pkg: "control_msgs",
        namespace: "action",
        ty: "FollowJointTrajectory_GetResult",
    },
];

/// What the node does for the action server.
pub trait GoalSink {
    /// Whether goals are accepted (the lifecycle state is active).
    fn active(&self) -> bool;
    /// The node's clock (ns of ROS time: wall or simulated): goal stamps, the header rule.
    fn now_ns(&self) -> i64;
    /// Validate `goal` and start it as `token` (judged by the loop), or say why it is
    /// rejected.
    fn start(&mut self, goal: &Goal, token: u64) -> Result<(), String>;
    /// The executing goal was canceled: hold.
    fn cancel(&mut self);
}

/// How a goal ended, seen by the node (its log and `/diagnostics`).
#[derive(Clone, Debug, PartialEq)]
pub enum Event {
    Accepted(GoalId),
    Rejected(String),
    Finished(GoalId, Outcome),
}

/// The server.
pub struct ActionServer {
    services: DualServices,
    feedback: RawWriter,
    status: RawWriter,
    goals: Goals,
    /// Deferred `get_result` requests: (goal, reply token).
    waiting: Vec<(GoalId, u64)>,
    /// The loop's token of the executing goal.
    executing_token: Option<(u64, GoalId)>,
    next_token: u64,
    /// What happened since the node last asked ([`ActionServer::take_events`]).
    events: Vec<Event>,
    status_dirty: bool,
}

/// The `rt/…` name of one of the action's topics (`feedback`, `status`).
fn topic_name(node: &ros2_client::Node, part: &str) -> String {
    format!(
        "rt{}/{ACTION}/_action/{part}",
        node.fully_qualified_name().trim_end_matches('/')
    )
}

impl ActionServer {
    /// The action's endpoints on `node`.
    pub fn new(node: &mut ros2_client::Node) -> anyhow::Result<Self> {
        let services = DualServices::new(node, &SPECS)?;
        let feedback = RawWriter::new(
            node,
            &topic_name(node, "feedback"),
            "control_msgs::action::dds_::FollowJointTrajectory_FeedbackMessage_",
            10,
            false,
        )?;
        let status = RawWriter::new(
            node,
            &topic_name(node, "status"),
            "action_msgs::msg::dds_::GoalStatusArray_",
            1,
            true,
        )?;
        let s = Self {
            services,
            feedback,
            status,
            goals: Goals::new(),
            waiting: Vec::new(),
            executing_token: None,
            next_token: 1,
            events: Vec::new(),
            status_dirty: false,
        };
        s.publish_status();
        Ok(s)
    }

    /// Call `wake` when a goal, cancel or result request arrives ([`DualServices::set_wake`]).
    pub fn set_wake(&self, wake: &ros2_client::dds::rustdds::DataListener) {
        self.services.set_wake(wake);
    }

    /// Work left that no request announces: a goal executing (its feedback, its verdict
    /// from the loop), `get_result` requests waiting for it, requests kept back
    /// ([`DualServices::busy`]).
    pub fn busy(&self) -> bool {
        self.executing_token.is_some() || !self.waiting.is_empty() || self.services.busy()
    }

    /// The executing goal and the loop's token for it.
    pub fn executing(&self) -> Option<(u64, GoalId)> {
        self.executing_token
    }

    /// Answer the pending requests; then expire old results and publish the status if it
    /// changed.
    pub fn poll(&mut self, sink: &mut dyn GoalSink) {
        let now = sink.now_ns();
        // decoded in the handler (strict: an undecodable request is dropped there), acted on
        // after the poll (the handler cannot borrow `self`), every reply through its token
        let mut requests: Vec<Decoded> = Vec::new();
        self.services.poll_deferring(&mut |r: Request<'_>| {
            let d = match r.index {
                SEND_GOAL => Decoded::SendGoal(r.token, Box::new(decode_exact(r.body, r.encoding)?)),
                CANCEL_GOAL => Decoded::Cancel(r.token, decode_exact(r.body, r.encoding)?),
                _ => Decoded::GetResult(r.token, decode_exact(r.body, r.encoding)?),
            };
            requests.push(d);
            Ok(Answer::Later)
        });
        for d in requests {
            let (token, reply) = match d {
                Decoded::SendGoal(t, req) => (t, self.send_goal(*req, sink, now)),
                Decoded::Cancel(t, req) => (t, self.cancel_goal(req, sink, now)),
                Decoded::GetResult(t, req) => (t, self.get_result(req, t)),
            };
            if let Some(reply) = reply {
                self.services.reply_later(token, reply);
            }
        }
        if self.goals.expire(now) {
            self.status_dirty = true;
        }
        if self.status_dirty {
            self.publish_status();
            self.status_dirty = false;
        }
    }

    fn send_goal(&mut self, req: SendGoalRequest, sink: &mut dyn GoalSink, now: i64) -> Option<Vec<u8>> {
        let id = req.goal_id.uuid;
        let verdict = if !sink.active() {
            Err("Can't accept new action goals. Controller is not running.".to_string())
        } else if self.goals.knows(&id) {
            Err("a goal with this id was already sent".to_string())
        } else {
            let token = self.next_token;
            sink.start(&req.goal, token).map(|_| token)
        };
        let accepted = match verdict {
            Ok(token) => {
                self.next_token += 1;
                if let Some(old) = self.goals.accept(id, now) {
                    self.answer_waiting(&old);
                    self.note_finished(old);
                }
                self.executing_token = Some((token, id));
                self.events.push(Event::Accepted(id));
                self.status_dirty = true;
                true
            }
            Err(reason) => {
                self.events.push(Event::Rejected(reason));
                false
            }
        };
        encode(&SendGoalResponse {
            accepted,
            stamp: if accepted {
                Time::from_nanos(now)
            } else {
                Time::default()
            },
        })
        .ok()
    }

    fn cancel_goal(&mut self, req: CancelGoalRequest, sink: &mut dyn GoalSink, now: i64) -> Option<Vec<u8>> {
        let executing = self.goals.executing();
        let a = self
            .goals
            .cancel(req.goal_info.goal_id.uuid, req.goal_info.stamp.to_nanos(), now);
        for (id, _) in &a.canceling {
            if Some(*id) == executing {
                sink.cancel();
                self.executing_token = None;
            }
            self.answer_waiting(id);
            self.note_finished(*id);
        }
        if !a.canceling.is_empty() {
            self.status_dirty = true;
        }
        encode(&CancelGoalResponse {
            return_code: a.return_code,
            goals_canceling: a
                .canceling
                .iter()
                .map(|(id, stamp)| GoalInfo {
                    goal_id: Uuid { uuid: *id },
                    stamp: Time::from_nanos(*stamp),
                })
                .collect(),
        })
        .ok()
    }

    fn get_result(&mut self, req: GetResultRequest, token: u64) -> Option<Vec<u8>> {
        match self.goals.result(&req.goal_id.uuid) {
            ResultQuery::Pending => {
                self.waiting.push((req.goal_id.uuid, token));
                None
            }
            ResultQuery::Unknown => encode(&GetResultResponse {
                status: status::UNKNOWN,
                result: ActionResult::default(),
            })
            .ok(),
            ResultQuery::Done(o) => encode(&result_response(&o)).ok(),
        }
    }

    /// The loop's verdict on goal `token`, or the node's end of the executing goal
    /// (deactivation): finish it, answer its waiting `get_result`s.
    pub fn finish(&mut self, token: u64, outcome: Outcome, now: i64) {
        let Some((_, id)) = self.executing_token.filter(|(t, _)| *t == token) else {
            return;
        };
        if self.goals.finish(&id, outcome, now) {
            self.executing_token = None;
            self.answer_waiting(&id);
            self.note_finished(id);
            self.publish_status();
        }
    }

    /// Abort the executing goal because the node deactivates (JTC's text).
    pub fn abort_for_deactivation(&mut self, now: i64) {
        if let Some((token, _)) = self.executing_token {
            self.finish(
                token,
                Outcome {
                    status: status::ABORTED,
                    error_code: error_code::INVALID_GOAL,
                    error_string: text::DEACTIVATED.into(),
                },
                now,
            );
        }
    }

    /// Publish the executing goal's feedback.
    pub fn publish_feedback(&self, feedback: Feedback) {
        let Some((_, id)) = self.executing_token else {
            return;
        };
        if let Ok(body) = encode(&FeedbackMessage {
            goal_id: Uuid { uuid: id },
            feedback,
        }) {
            self.feedback.write(body);
        }
    }

    /// What happened since the last call.
    pub fn take_events(&mut self) -> Vec<Event> {
        std::mem::take(&mut self.events)
    }

    fn note_finished(&mut self, id: GoalId) {
        if let Some(o) = self.goals.get(&id).and_then(|g| g.outcome.clone()) {
            self.events.push(Event::Finished(id, o));
        }
    }

    fn answer_waiting(&mut self, id: &GoalId) {
        let ResultQuery::Done(o) = self.goals.result(id) else {
            return;
        };
        let Ok(body) = encode(&result_response(&o)) else {
            return;
        };
        let (now, later): (Vec<_>, Vec<_>) = self.waiting.drain(..).partition(|(g, _)| g == id);
        self.waiting = later;
        for (_, token) in now {
            self.services.reply_later(token, body.clone());
        }
    }

    fn publish_status(&self) {
        let list = GoalStatusArray {
            status_list: self
                .goals
                .all()
                .iter()
                .map(|g| GoalStatus {
                    goal_info: GoalInfo {
                        goal_id: Uuid { uuid: g.id },
                        stamp: Time::from_nanos(g.accepted_ns),
                    },
                    status: g.status,
                })
                .collect(),
        };
        if let Ok(body) = encode(&list) {
            self.status.write(body);
        }
    }
}

fn result_response(o: &Outcome) -> GetResultResponse {
    GetResultResponse {
        status: o.status,
        result: ActionResult {
            error_code: o.error_code,
            error_string: o.error_string.clone(),
        },
    }
}

/// A request, decoded.
enum Decoded {
    SendGoal(u64, Box<SendGoalRequest>),
    Cancel(u64, CancelGoalRequest),
    GetResult(u64, GetResultRequest),
}
