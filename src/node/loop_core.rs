//! One cycle of the controller daemon's loop, as a plain state machine (no threads, no
//! clocks: time comes in): take the newest inputs, check staleness, pick the
//! reference, run the core controller step. Allocates nothing.

use crate::action::tolerance::{Errors, GoalJudge, Verdict};
use crate::control::trajectory::Trajectory;
use crate::control::{Command, Controller, ControllerConfig, Reference};
use crate::model::JointState;
use crate::ros::setpoint::StateSample;

/// A setpoint handed to the loop. Large on purpose: it is `Copy` and moves through a
/// hand-off slot by value, so the loop never allocates or frees it.
#[derive(Clone, Copy, Debug, PartialEq)]
#[allow(clippy::large_enum_variant)]
pub enum SetpointCmd {
    /// Stop and hold the current reference position.
    Hold,
    /// Run this trajectory from the current reference (a goal being judged stays judged,
    /// against this trajectory now).
    Run(Trajectory),
    /// Run this trajectory as the action goal `GoalJudge::token`, judged every cycle.
    Follow(Trajectory, GoalJudge),
    /// The goal was canceled: stop judging it and hold the measured position.
    Cancel,
}

/// What one cycle produced.
#[derive(Clone, Copy, Debug, PartialEq)]
#[allow(clippy::large_enum_variant)]
pub enum CycleOutput {
    /// A command to send, with what it was computed from.
    Command {
        state: StateSample,
        reference: Reference,
        command: Command,
    },
    /// No fresh state: nothing is commanded.
    Stale,
    /// The node is not active (lifecycle): no law runs, nothing is commanded.
    Inactive,
}

/// Events worth reporting (counted by the caller).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CycleEvents {
    /// The state went stale this cycle.
    pub became_stale: bool,
    /// Fresh states returned this cycle (the loop now holds the current position).
    pub resumed: bool,
    /// A state older than (or as old as) the last one was discarded.
    pub older_state: bool,
    /// The goal being judged ended this cycle: `(token, verdict)`.
    pub verdict: Option<(u64, Verdict)>,
}

/// The loop's state between cycles.
#[derive(Clone, Debug)]
pub struct LoopCore {
    controller: Controller,
    state: Option<StateSample>,
    trajectory: Trajectory,
    trajectory_t0_ns: i64,
    pending: Option<SetpointCmd>,
    hold_pending: bool,
    stale: bool,
    state_timeout_ns: i64,
    /// In simulated-time mode the cycle is driven by states: no staleness by wall time.
    sim_time: bool,
    /// The last setpoint the loop applied (for the IAE monitor on the I/O side).
    activation: Option<Activation>,
    /// Lifecycle: the law runs only while active.
    active: bool,
    /// The action goal being judged, and its time into the trajectory at the last cycle (s).
    judge: Option<GoalJudge>,
    goal_t_s: f64,
}

/// A setpoint the loop applied: on the state stamped `stamp_ns`, towards `target`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Activation {
    pub seq: u64,
    pub stamp_ns: i64,
    pub target: nalgebra::Vector3<f64>,
}

impl LoopCore {
    pub fn new(controller: Controller, state_timeout_s: f64, sim_time: bool) -> Self {
        Self {
            controller,
            state: None,
            trajectory: Trajectory::hold(nalgebra::Vector3::zeros()),
            trajectory_t0_ns: 0,
            pending: None,
            hold_pending: true,
            stale: true,
            state_timeout_ns: (state_timeout_s * 1e9) as i64,
            sim_time,
            activation: None,
            active: true,
            judge: None,
            goal_t_s: 0.0,
        }
    }

    /// Lifecycle activation. While inactive no law runs and setpoints are dropped; on
    /// activation the loop holds the *measured* position of the next fresh state (no jump,
    /// as ros2_control's joint_trajectory_controller does) with the modes' state fresh.
    pub fn set_active(&mut self, active: bool) {
        if active && !self.active {
            self.hold_pending = true;
            self.pending = None;
            self.controller.reset();
        }
        if !active {
            self.judge = None;
        }
        self.active = active;
    }

    pub fn is_active(&self) -> bool {
        self.active
    }

    /// The last setpoint applied (not the automatic holds on resume).
    pub fn activation(&self) -> Option<Activation> {
        self.activation
    }

    pub fn controller(&self) -> &Controller {
        &self.controller
    }

    /// The goal being judged: `(token, s into its trajectory at the last cycle)`.
    pub fn goal_progress(&self) -> Option<(u64, f64)> {
        self.judge.map(|j| (j.token, self.goal_t_s))
    }

    /// Whether the loop is waiting for fresh states.
    pub fn is_stale(&self) -> bool {
        self.stale
    }

    /// Apply an already validated configuration (no allocation).
    pub fn apply_config(&mut self, cfg: ControllerConfig) -> bool {
        self.controller.update_config(cfg).is_ok()
    }

    pub fn set_state_timeout(&mut self, s: f64) {
        self.state_timeout_ns = (s * 1e9) as i64;
    }

    /// One cycle at time `now_ns` (monotonic ns in wall-clock mode; the state's stamp in
    /// simulated time), with whatever arrived since the last cycle.
    pub fn cycle(
        &mut self,
        now_ns: i64,
        dt_s: f64,
        new_state: Option<StateSample>,
        new_setpoint: Option<SetpointCmd>,
        events: &mut CycleEvents,
    ) -> CycleOutput {
        *events = CycleEvents::default();
        if let Some(s) = new_state {
            self.take_state(s, events);
        }
        if !self.active {
            return CycleOutput::Inactive;
        }
        if let Some(sp) = new_setpoint {
            self.pending = Some(sp);
        }
        let fresh = match &self.state {
            None => false,
            Some(s) => self.sim_time || now_ns - s.recv_ns <= self.state_timeout_ns,
        };
        let Some(state) = self.state.filter(|_| fresh) else {
            if !self.stale {
                self.stale = true;
                events.became_stale = true;
            }
            self.hold_pending = true;
            return CycleOutput::Stale;
        };
        let now = if self.sim_time { state.stamp_ns } else { now_ns };
        if self.stale {
            self.stale = false;
            events.resumed = true;
            // starting over (holding where the arm is): the modes' state starts fresh too
            // (integral 0, estimates = the model's), as after a start-up
            self.controller.reset();
        }
        if self.hold_pending {
            self.trajectory = Trajectory::hold(state.position);
            self.trajectory_t0_ns = now;
            self.hold_pending = false;
        }
        if let Some(sp) = self.pending.take() {
            self.start_setpoint(sp, now, state.stamp_ns);
        }
        let t = (now - self.trajectory_t0_ns) as f64 * 1e-9;
        let reference = self.trajectory.sample(t);
        let js = JointState::new(state.position, state.velocity);
        let command = self.controller.update(&js, &reference, dt_s);
        if let Some(j) = self.judge {
            self.judge_goal(j, t, &reference, &state, events);
        }
        CycleOutput::Command {
            state,
            reference,
            command,
        }
    }

    /// Judge the executing goal at `t` s into its trajectory; an abort holds the measured
    /// position from the next cycle (as JTC holds after a violation).
    fn judge_goal(&mut self, j: GoalJudge, t: f64, r: &Reference, s: &StateSample, events: &mut CycleEvents) {
        self.goal_t_s = t;
        let e = Errors {
            position: r.position - s.position,
            velocity: r.velocity - s.velocity,
            acceleration: r.acceleration,
        };
        if let Some(v) = j.judge(t, self.trajectory.duration_s(), &e) {
            events.verdict = Some((j.token, v));
            self.judge = None;
            if v != Verdict::Succeeded {
                self.hold_pending = true;
            }
        }
    }

    /// A new state: kept unless its stamp is not newer than the last one's.
    fn take_state(&mut self, s: StateSample, events: &mut CycleEvents) {
        match &self.state {
            // an older (or repeated) stamp is never used — unless, in simulated time, the
            // states had stopped for longer than the timeout: then the plant was restarted
            // (its clock starts again at 0) and the loop starts over by holding
            Some(last)
                if s.stamp_ns <= last.stamp_ns
                    && !(self.sim_time && s.recv_ns - last.recv_ns > self.state_timeout_ns) =>
            {
                events.older_state = true
            }
            Some(last) if s.stamp_ns <= last.stamp_ns => {
                self.state = Some(s);
                self.hold_pending = true;
                self.controller.reset();
            }
            _ => self.state = Some(s),
        }
    }

    /// Start the setpoint `sp` from where the reference is at `now` (ns).
    fn start_setpoint(&mut self, sp: SetpointCmd, now: i64, stamp_ns: i64) {
        let here = self
            .trajectory
            .sample((now - self.trajectory_t0_ns) as f64 * 1e-9)
            .position;
        self.trajectory = match sp {
            SetpointCmd::Hold => Trajectory::hold(here),
            SetpointCmd::Cancel => {
                // hold where the arm is, from the next cycle (as after an abort)
                self.judge = None;
                self.hold_pending = true;
                Trajectory::hold(here)
            }
            SetpointCmd::Run(mut t) => {
                t.activate(&here);
                t
            }
            SetpointCmd::Follow(mut t, judge) => {
                self.judge = Some(judge);
                self.goal_t_s = 0.0;
                t.activate(&here);
                t
            }
        };
        self.trajectory_t0_ns = now;
        self.activation = Some(Activation {
            seq: self.activation.map(|a| a.seq + 1).unwrap_or(1),
            stamp_ns,
            target: self.trajectory.final_position(),
        });
    }
}
