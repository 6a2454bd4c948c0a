//! The controller's I/O side (step 5 of start-up): a tokio current-thread loop over the
//! setpoints, parameter changes, signals and the diagnostics timer, and over the joint
//! states where the event loop does not take them ([`intake`]: lockstep, or
//! `realtime.take_states_on_event_loop:=false`). Every input is validated; a refusal is
//! counted, logged (identical ones at most once a second) and leaves the loop running on its
//! last good state.

use std::sync::{Arc, Mutex};
use std::time::Duration;

use futures::stream::{LocalBoxStream, StreamExt};
use ros2_client::dds::rustdds::DataListener;
use ros2_client::{Node, ParameterValue};
use tracing::{info, warn};

use super::diagnostics::{diagnostics, GoalCounts, Rejections};
use super::intake::{self, lock, SharedRejections, StateIntake};
use super::rt_loop::RtLoop;
use super::shared::{GoalSample, Shared};
use super::{create_topics, shut_down, start_threads, Threads, Topics};
use crate::action::goals::{status, Outcome};
use crate::action::tolerance::{GoalJudge, Verdict};
use crate::action::{error_code, text};
use crate::gains::ParamValue;
use crate::node::loop_core::SetpointCmd;
use crate::node::params::{NodeParams, ParamEvent};
use crate::node::shell::{Managed, ManagedNode};
use crate::node::NodeStart;
use crate::ros::action_server::{ActionServer, Event, Feedback, Goal, GoalSink};
use crate::ros::msgs::{Duration as RosDuration, Header, JointTrajectoryPoint, Time};
use crate::ros::msgs::{JointState, JointTrajectory};
use crate::ros::node_params::ControllerParams;
use crate::ros::setpoint::{goal_trajectory_from_msg, trajectory_from_msg};
use crate::rt::clock::now_ns;

/// What `configure` created: the topics, the loop (and publisher) threads and what they
/// share with the I/O side; dropped by `cleanup`.
pub(super) struct Running {
    shared: Arc<Shared>,
    topics: Topics,
    threads: Threads,
}

/// The I/O side's state.
pub(super) struct Io {
    /// Names and arguments; `start.params` are the validated parameters in force.
    start: NodeStart<ControllerParams>,
    node_params: NodeParams<ControllerParams>,
    running: Option<Running>,
    /// Simulated time: the loop, stepped here as each state comes in.
    inline: Option<RtLoop>,
    /// Shared with the state intake.
    rejections: SharedRejections,
    /// The joint states' validation and hand-off (run here, or by RustDDS's event loop).
    intake: Arc<Mutex<StateIntake>>,
    seen_activation: u64,
    /// Counts configure and cleanup: the I/O loop re-creates its streams when it changes.
    generation: u64,
    /// `~/follow_joint_trajectory` (served for the node's whole life; goals only while active).
    action: Option<ActionServer>,
    /// The executing goal's judge (a topic trajectory during the goal keeps it).
    judge: Option<GoalJudge>,
    seen_verdict: u64,
    next_feedback_ns: i64,
    goal_counts: GoalCounts,
}

impl Io {
    pub fn new(
        start: NodeStart<ControllerParams>,
        node_params: NodeParams<ControllerParams>,
        action: Option<ActionServer>,
    ) -> Self {
        let rejections = SharedRejections::new(Mutex::new(Rejections::default()));
        Self {
            intake: Arc::new(Mutex::new(StateIntake::new(&start.params, rejections.clone()))),
            rejections,
            start,
            node_params,
            action,
            judge: None,
            seen_verdict: 0,
            next_feedback_ns: 0,
            goal_counts: GoalCounts::default(),
            running: None,
            inline: None,
            seen_activation: 0,
            generation: 0,
        }
    }

    fn params(&self) -> &ControllerParams {
        &self.start.params
    }

    /// Wall clock with `realtime.take_states_on_event_loop`: RustDDS's event loop runs the
    /// intake ([`intake::listen`]); the I/O loop does not read the states.
    fn takes_states_on_event_loop(&self) -> bool {
        let p = self.params();
        p.realtime_take_states_on_event_loop && !p.use_sim_time
    }

    /// A joint state taken by the I/O thread ([`StateIntake::on_state`]); once accepted, the
    /// loop is stepped (lockstep) or woken if a cycle waits for it.
    fn on_state(&mut self, msg: &JointState) {
        if !lock(&self.intake).on_state(msg, now_ns()) {
            return;
        }
        match (self.inline.as_mut(), self.running.as_ref()) {
            (Some(l), _) => l.step_now(),
            (None, Some(r)) => r.shared.state_arrived(),
            (None, None) => {}
        }
    }

    /// A refusal: counted, logged (throttled), kept for `/diagnostics`.
    fn reject(&self, what: String) {
        lock(&self.rejections).push(what);
    }

    /// A setpoint: validated, then handed to the loop — only while active: an inactive
    /// controller drops it (counted), it does not queue it.
    fn on_trajectory(&mut self, msg: &JointTrajectory) {
        let Some(shared) = self.running.as_ref().map(|r| r.shared.clone()) else {
            return;
        };
        if !shared.active.load(std::sync::atomic::Ordering::SeqCst) {
            lock(&self.rejections).dropped_inactive += 1;
            return self.reject("joint_trajectory: dropped: the controller is inactive (lifecycle)".into());
        }
        match trajectory_from_msg(msg, &self.start.params.joint_names, &self.start.params.model.limits()) {
            Ok(Some(t)) => {
                // during an action goal the goal is judged against this trajectory now
                shared.setpoint.write(match self.judge {
                    Some(j) => SetpointCmd::Follow(t, j),
                    None => SetpointCmd::Run(t),
                });
                info!("setpoint accepted: {} point(s)", msg.points.len());
            }
            Ok(None) => {
                shared.setpoint.write(SetpointCmd::Hold);
                info!("empty setpoint: holding");
            }
            Err(e) => self.reject(e),
        }
    }

    /// The action server's part of the service tick: the loop's verdict, the requests, the
    /// feedback at `action_monitor_rate`, and what happened, logged and counted.
    fn action_tick(&mut self) {
        let Some(mut action) = self.action.take() else {
            return;
        };
        let now = GoalSink::now_ns(self);
        if let Some((seq, (token, v))) = self
            .running
            .as_ref()
            .and_then(|r| r.shared.verdict.try_read_newer(self.seen_verdict))
        {
            self.seen_verdict = seq;
            if self.judge.is_some_and(|j| j.token == token) {
                self.judge = None;
            }
            action.finish(token, outcome_of(v), now);
        }
        action.poll(self);
        if action.executing().is_some() && now_ns() >= self.next_feedback_ns {
            self.next_feedback_ns = now_ns() + (1e9 / self.params().action_monitor_rate_hz) as i64;
            if let Some(f) = self.feedback(now) {
                action.publish_feedback(f);
            }
        }
        for e in action.take_events() {
            match e {
                Event::Accepted(id) => {
                    self.goal_counts.accepted += 1;
                    info!("goal {} accepted", short_id(&id))
                }
                Event::Rejected(reason) => {
                    self.goal_counts.rejected += 1;
                    warn!("goal rejected: {reason}");
                    self.reject(format!("follow_joint_trajectory: goal rejected: {reason}"));
                }
                Event::Finished(id, o) => {
                    match o.status {
                        status::SUCCEEDED => self.goal_counts.succeeded += 1,
                        status::CANCELED => self.goal_counts.canceled += 1,
                        _ => self.goal_counts.aborted += 1,
                    }
                    info!(
                        "goal {} ended: status {}, error_code {}, \"{}\"",
                        short_id(&id),
                        o.status,
                        o.error_code,
                        o.error_string
                    )
                }
            }
        }
        self.action = Some(action);
    }

    /// The executing goal's feedback from the loop's last cycle: every joint's desired,
    /// actual and error positions and velocities (JTC's layout).
    fn feedback(&mut self, now: i64) -> Option<Feedback> {
        let (_, g): (u64, GoalSample) = self.running.as_ref()?.shared.goal_sample.read()?;
        if self.judge.map(|j| j.token) != Some(g.token) {
            return None;
        }
        let point = |p: nalgebra::Vector3<f64>, v: nalgebra::Vector3<f64>, t: f64| JointTrajectoryPoint {
            positions: p.iter().copied().collect(),
            velocities: v.iter().copied().collect(),
            time_from_start: RosDuration::from_secs_f64(t),
            ..Default::default()
        };
        let mut desired = point(g.reference.position, g.reference.velocity, g.t_s);
        desired.accelerations = g.reference.acceleration.iter().copied().collect();
        Some(Feedback {
            header: Header {
                stamp: Time::from_nanos(now),
                frame_id: String::new(),
            },
            joint_names: self.params().joint_names.to_vec(),
            desired,
            actual: point(g.state.position, g.state.velocity, g.t_s),
            error: point(
                g.reference.position - g.state.position,
                g.reference.velocity - g.state.velocity,
                0.0,
            ),
            ..Default::default()
        })
    }

    /// SIGHUP: set `gains_file` again, which reloads it through the parameter protocol.
    fn reload_gains(&mut self, node: &Node) {
        match self.node_params.get("gains_file") {
            Some(ParamValue::String(path)) if !path.is_empty() => {
                match node.set_parameter("gains_file", ParameterValue::String(path.clone())) {
                    Ok(()) => info!("SIGHUP: reloaded gains from {path}"),
                    Err(e) => self.reject(format!("reload of {path}: {e}")),
                }
            }
            _ => self.reject("SIGHUP: no gains_file parameter set, nothing to reload".into()),
        }
    }

    /// A fresh validated view: to the loop (controller and state timeout) and the I/O side.
    fn apply(&mut self, p: ControllerParams) {
        info!("parameters changed: mode {}, saturate {}", p.mode(), p.saturate);
        if let Some(r) = &self.running {
            if let Ok(mut g) = r.threads.mode.lock() {
                *g = p.mode().to_string();
            }
            r.shared.config.write((p.controller, p.state_timeout_s));
        }
        lock(&self.intake).apply(&p);
        self.start.params = p;
    }
}

/// One input of the controller's I/O loop.
pub(super) enum Input {
    State(ros2_client::ReadResult<(JointState, ros2_client::MessageInfo)>),
    Trajectory(ros2_client::ReadResult<(JointTrajectory, ros2_client::MessageInfo)>),
}

/// The subscriptions of a configuration the I/O loop reads: the joint states unless the
/// event loop takes them.
pub(super) type Subscriptions = (
    Option<Arc<ros2_client::Subscription<JointState>>>,
    std::rc::Rc<ros2_client::Subscription<JointTrajectory>>,
);

/// The I/O loop (the shell's, [`shell::run`]) over joint states and setpoints.
impl ManagedNode for Io {
    type Params = ControllerParams;
    type Subscriptions = Subscriptions;
    type Input = Input;

    fn fqn(&self) -> &str {
        &self.start.fqn
    }

    fn autostart(&self) -> bool {
        self.params().autostart
    }

    fn diagnostics_period(&self) -> Duration {
        Duration::from_secs_f64(self.params().diagnostics_period_s)
    }

    fn generation(&self) -> u64 {
        self.generation
    }

    fn subscriptions(&self) -> Option<Subscriptions> {
        let own_states = !self.takes_states_on_event_loop();
        self.running.as_ref().map(|r| {
            (
                own_states.then(|| r.topics.states.clone()),
                r.topics.trajectories.clone(),
            )
        })
    }

    fn inputs((states, trajectories): &Subscriptions) -> LocalBoxStream<'_, Input> {
        let trajectories = trajectories.async_stream().map(Input::Trajectory);
        match states {
            Some(states) => {
                futures::stream::select(states.async_stream().map(Input::State), trajectories).boxed_local()
            }
            None => trajectories.boxed_local(),
        }
    }

    fn on_input(&mut self, _node: &Node, input: Input) {
        match input {
            Input::State(Ok((msg, _))) => self.on_state(&msg),
            Input::State(Err(e)) => lock(&self.intake).undecodable(e),
            Input::Trajectory(Ok((msg, _))) => self.on_trajectory(&msg),
            Input::Trajectory(Err(e)) => self.reject(format!("joint_trajectory: undecodable message: {e:?}")),
        }
    }

    fn node_params(&self) -> &NodeParams<ControllerParams> {
        &self.node_params
    }

    fn on_param_event(&mut self, _node: &Node, event: ParamEvent<ControllerParams>) {
        match event {
            ParamEvent::Refused(r) => self.reject(r),
            ParamEvent::Applied(a) => self.apply(a.view),
        }
    }

    /// The loop's activations (for the IAE monitor) and its warnings, logged here; the
    /// action server.
    fn on_service_tick(&mut self, _node: &Node) {
        self.action_tick();
        if let Some(r) = &self.running {
            if let Some((s, a)) = r.shared.activation.read().filter(|(s, _)| *s > self.seen_activation) {
                self.seen_activation = s;
                lock(&self.intake).on_activation(a);
            }
            let warnings = r.threads.rt_warnings.lock().map(|mut g| std::mem::take(&mut *g));
            for w in warnings.unwrap_or_default() {
                warn!("{w}");
            }
        }
    }

    fn set_service_wake(&mut self, wake: &DataListener) {
        if let Some(a) = &self.action {
            a.set_wake(wake);
        }
    }

    /// A goal executing or judged, or action requests kept back: feedback at
    /// `action_monitor_rate` and the loop's verdict need the short period.
    fn service_busy(&self) -> bool {
        self.judge.is_some() || self.action.as_ref().is_some_and(ActionServer::busy)
    }

    fn on_hangup(&mut self, node: &Node) {
        self.reload_gains(node);
    }

    /// `/diagnostics` (configured only: an unconfigured node has no topics).
    fn publish_diagnostics(&self) {
        let Some(r) = &self.running else {
            return;
        };
        let md = r.threads.mode.lock().map(|g| g.clone()).unwrap_or_default();
        let _ = r.topics.diagnostics.publish(diagnostics(
            &r.shared,
            &self.start.fqn,
            &self.start.params,
            &lock(&self.rejections),
            &self.goal_counts,
            &md,
        ));
    }
}

impl Managed for Io {
    /// The whole parameter set read again (the gain file and the model file too), then the
    /// topics and the threads, in the inactive state (no command).
    fn configure(&mut self, node: &mut Node) -> std::result::Result<(), String> {
        let p = self.node_params.revalidate("gains_file")?;
        if let Some(ParamValue::String(path)) = self
            .node_params
            .get("gains_file")
            .filter(|v| v != &ParamValue::String(String::new()))
        {
            // the file's values into the parameters too (as SIGHUP), so `ros2 param get` shows them
            node.set_parameter("gains_file", ros2_client::ParameterValue::String(path.clone()))
                .map_err(|e| format!("gains_file {path}: {e}"))?;
        }
        self.start.params = p;
        let (topics, pubs) = create_topics(node, &self.start).map_err(|e| format!("creating the topics: {e}"))?;
        let shared = Arc::new(Shared::new());
        let mut threads =
            start_threads(&shared, &self.start.params, pubs).map_err(|e| format!("starting the loop: {e}"))?;
        self.inline = threads.inline.take();
        lock(&self.intake).reset(&self.start.params, Some(shared.clone()));
        if self.takes_states_on_event_loop() {
            intake::listen(&topics.states, self.intake.clone());
        }
        self.seen_activation = 0;
        self.running = Some(Running {
            shared,
            topics,
            threads,
        });
        self.generation += 1;
        Ok(())
    }

    /// Commands from the next cycle, holding the measured position.
    fn activate(&mut self) -> std::result::Result<(), String> {
        let r = self.running.as_ref().ok_or("not configured")?;
        r.shared.active.store(true, std::sync::atomic::Ordering::SeqCst);
        self.publish_diagnostics();
        Ok(())
    }

    /// No command from the next cycle.
    fn deactivate(&mut self) -> std::result::Result<(), String> {
        let r = self.running.as_ref().ok_or("not configured")?;
        r.shared.active.store(false, std::sync::atomic::Ordering::SeqCst);
        // the executing goal ends, as JTC's on_deactivate
        let now = GoalSink::now_ns(self);
        self.judge = None;
        if let Some(a) = self.action.as_mut() {
            a.abort_for_deactivation(now);
        }
        self.publish_diagnostics();
        Ok(())
    }

    /// Stop the threads (their figures printed), drop the topics.
    fn cleanup(&mut self) -> std::result::Result<(), String> {
        self.inline = None;
        self.generation += 1;
        if let Some(r) = self.running.as_ref() {
            intake::stop_listening(&r.topics.states);
        }
        lock(&self.intake).reset(&self.start.params, None);
        if let Some(r) = self.running.take() {
            shut_down(&r.shared, r.threads, &self.start.fqn, self.start.params.rate_hz);
        }
        Ok(())
    }
}

/// The action's goals need the node to be active, its clock and its loop.
impl GoalSink for Io {
    fn active(&self) -> bool {
        self.running
            .as_ref()
            .is_some_and(|r| r.shared.active.load(std::sync::atomic::Ordering::SeqCst))
    }

    /// ROS time: the last joint state's stamp in simulated time, else the wall clock.
    fn now_ns(&self) -> i64 {
        if self.start.params.use_sim_time {
            return lock(&self.intake).last_stamp().unwrap_or(0);
        }
        let (sec, nsec) = crate::rt::clock::wall_time();
        sec as i64 * 1_000_000_000 + nsec as i64
    }

    fn start(&mut self, goal: &Goal, token: u64) -> Result<(), String> {
        let p = &self.start.params;
        let trajectory = goal_trajectory_from_msg(&goal.trajectory, &p.joint_names, &p.model.limits(), self.now_ns())?;
        let (path, goal_tol) = (tolerances_of(&goal.path_tolerance), tolerances_of(&goal.goal_tolerance));
        let tol = match p
            .tolerances
            .for_goal(&p.joint_names, &path, &goal_tol, goal.goal_time_tolerance.to_secs_f64())
        {
            Ok(t) => t,
            Err(why) => {
                warn!("goal: {why}");
                p.tolerances
            }
        };
        let shared = &self.running.as_ref().ok_or("not configured")?.shared;
        let judge = GoalJudge { token, tol };
        shared.setpoint.write(SetpointCmd::Follow(trajectory, judge));
        self.judge = Some(judge);
        info!("goal trajectory: {} point(s)", goal.trajectory.points.len());
        Ok(())
    }

    fn cancel(&mut self) {
        self.judge = None;
        if let Some(r) = &self.running {
            r.shared.setpoint.write(SetpointCmd::Cancel);
        }
    }
}

/// A goal's `JointTolerance`s as the tolerance rules take them.
fn tolerances_of(list: &[crate::ros::msgs::JointTolerance]) -> Vec<(&str, crate::action::tolerance::JointTol)> {
    list.iter()
        .map(|t| {
            (
                t.name.as_str(),
                crate::action::tolerance::JointTol {
                    position: t.position,
                    velocity: t.velocity,
                    acceleration: t.acceleration,
                },
            )
        })
        .collect()
}

/// The result of the loop's verdict, with JTC's codes and texts.
fn outcome_of(v: Verdict) -> Outcome {
    match v {
        Verdict::Succeeded => Outcome {
            status: status::SUCCEEDED,
            error_code: error_code::SUCCESSFUL,
            error_string: text::SUCCEEDED.into(),
        },
        Verdict::PathViolated { .. } => Outcome {
            status: status::ABORTED,
            error_code: error_code::PATH_TOLERANCE_VIOLATED,
            error_string: text::PATH_VIOLATED.into(),
        },
        Verdict::GoalTimeViolated { late_s } => Outcome {
            status: status::ABORTED,
            error_code: error_code::GOAL_TOLERANCE_VIOLATED,
            error_string: text::goal_time_violated(late_s),
        },
    }
}

/// A goal id's first bytes, for logs.
fn short_id(id: &[u8; 16]) -> String {
    id[..4].iter().map(|b| format!("{b:02x}")).collect()
}
