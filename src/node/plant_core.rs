//! The sim node's plant rules as pure code, beside [`super::loop_core`]: which commands
//! are valid (`joint_commands` as `JointState` or `Float64MultiArray`), when a command is
//! fresh, what the plant feels when none is (`timeout_action`), the actuators' limits and
//! the disturbance. No threads, no clocks: times come in (monotonic and wall ns). The node
//! (`sim.rs`) counts and logs what these return.

use nalgebra::Vector3;

use crate::model::JointState as PlantState;
use crate::ros::msgs::JointState;
use crate::ros::node_params::{SimParams, TimeoutAction};
use crate::sim::Plant;

/// A validated command (model order).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CommandSample {
    pub effort: Vector3<f64>,
    pub stamp_ns: i64,
    pub recv_ns: i64,
}

/// Validate a `joint_commands` message: efforts for our three joints, matched by name.
pub fn command_from_msg(msg: &JointState, joints: &[String; 3], recv_ns: i64) -> Result<CommandSample, String> {
    if msg.effort.len() != msg.name.len() {
        return Err(format!(
            "joint_commands: effort has {} values for {} names",
            msg.effort.len(),
            msg.name.len()
        ));
    }
    let mut effort = Vector3::zeros();
    for (i, j) in joints.iter().enumerate() {
        let Some(k) = msg.name.iter().position(|n| n == j) else {
            return Err(format!(
                "joint_commands: joint `{j}` missing (got: {})",
                crate::ros::setpoint::name_list(&msg.name)
            ));
        };
        if msg.name.iter().filter(|n| *n == j).count() > 1 {
            return Err(format!("joint_commands: joint `{j}` named more than once"));
        }
        let e = msg.effort[k];
        if !e.is_finite() {
            return Err(format!("joint_commands: effort of `{j}` = {e} is not finite"));
        }
        effort[i] = e;
    }
    let st = &msg.header.stamp;
    Ok(CommandSample {
        effort,
        stamp_ns: st.sec as i64 * 1_000_000_000 + st.nanosec as i64,
        recv_ns,
    })
}

/// Validate a `std_msgs/Float64MultiArray` command (ros2_control's
/// `JointGroupEffortController` layout): `data[k]` is the effort of joint
/// `joints[order[k]]`. It carries no stamp: `stamp_ns` is the wall time it arrived
/// (`wall_ns`), so its age counts from then.
pub fn command_from_array(
    msg: &crate::ros::msgs::Float64MultiArray,
    joints: &[String; 3],
    order: &[usize; 3],
    recv_ns: i64,
    wall_ns: i64,
) -> Result<CommandSample, String> {
    if msg.data.len() != 3 {
        return Err(format!(
            "joint_commands: Float64MultiArray has {} values, needs 3 (joints {:?})",
            msg.data.len(),
            order.map(|i| joints[i].as_str())
        ));
    }
    let mut effort = Vector3::zeros();
    for (k, &i) in order.iter().enumerate() {
        let e = msg.data[k];
        if !e.is_finite() {
            return Err(format!(
                "joint_commands: data[{k}] (effort of `{}`) = {e} is not finite",
                joints[i]
            ));
        }
        effort[i] = e;
    }
    Ok(CommandSample {
        effort,
        stamp_ns: wall_ns,
        recv_ns,
    })
}

/// The disturbance force acting at plant time `t_s` (zero before `disturbance.start`).
pub fn disturbance_at(p: &SimParams, t_s: f64) -> Vector3<f64> {
    if t_s >= p.disturbance_start_s {
        p.disturbance_effort
    } else {
        Vector3::zeros()
    }
}

/// The force the plant feels when commands have timed out.
pub fn timeout_force(plant: &Plant, action: TimeoutAction, brake_rate: f64, x: &PlantState) -> Vector3<f64> {
    match action {
        TimeoutAction::ZeroEffort => Vector3::zeros(),
        // viscous brake holding against gravity: τ = G(q) − D(q) b q̇
        TimeoutAction::Brake => {
            let d = &plant.dynamics;
            d.gravity(&x.position) - d.mass_diagonal(&x.position).component_mul(&x.velocity) * brake_rate
        }
    }
}

/// What a command's freshness did this period.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CommandEvent {
    None,
    /// A fresh command after a timeout.
    Resumed,
    /// The last command went stale (the first period of a timeout).
    TimedOut,
}

/// The force of one period and what it did to the timeout latch.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PeriodForce {
    /// Generalized force on the joints (N·m, N, N), before the disturbance.
    pub force: Vector3<f64>,
    /// The actuators' limits cut the command.
    pub clamped: bool,
    /// The latch after this period: commands timed out (or none came yet).
    pub timed_out: bool,
    pub event: CommandEvent,
}

/// The plant (model with payload, limits, end stops, sub-steps) and the rules it runs by.
#[derive(Clone, Debug)]
pub struct PlantRules {
    pub plant: Plant,
    timeout_ns: i64,
    use_sim_time: bool,
    action: TimeoutAction,
    brake_rate: f64,
    disturbance_effort: Vector3<f64>,
    disturbance_start_s: f64,
    /// Plant period (s).
    dt: f64,
}

impl PlantRules {
    pub fn new(p: &SimParams) -> Self {
        let mut plant = Plant::new(
            p.model.dynamics().with_payload(p.payload_kg).with_friction(p.friction),
            p.model.limits(),
            p.substeps,
        );
        plant.end_stops = p.end_stops;
        Self {
            plant,
            timeout_ns: (p.command_timeout_s * 1e9) as i64,
            use_sim_time: p.use_sim_time,
            action: p.timeout_action,
            brake_rate: p.brake_rate,
            disturbance_effort: p.disturbance_effort,
            disturbance_start_s: p.disturbance_start_s,
            dt: 1.0 / p.rate_hz,
        }
    }

    /// `u` within the actuators' limits |u_i| ≤ effort_max_i, and whether that cut it.
    pub fn clamp(&self, u: Vector3<f64>) -> (Vector3<f64>, bool) {
        let limit = self.plant.limits.effort_max;
        let c = u.zip_map(&limit, |v, l| v.clamp(-l, l));
        (c, c != u)
    }

    /// Whether command `c` still acts at monotonic time `now_ns`: read at most the command
    /// timeout ago and (wall clock) stamped — with the state it answers — at most that long
    /// before `wall_ns`, so commands queued during a stall count as old.
    pub fn is_fresh(&self, c: &CommandSample, now_ns: i64, wall_ns: i64) -> bool {
        now_ns - c.recv_ns <= self.timeout_ns && (self.use_sim_time || wall_ns - c.stamp_ns <= self.timeout_ns)
    }

    /// The force while commands are timed out (or the node is inactive): `timeout_action`.
    pub fn timeout_force(&self, x: &PlantState) -> Vector3<f64> {
        timeout_force(&self.plant, self.action, self.brake_rate, x)
    }

    /// The force of this period: the last command while it is fresh (clamped), else
    /// `timeout_action`; `timed_out` is the latch from the period before.
    pub fn command_force(
        &self,
        last: Option<CommandSample>,
        now_ns: i64,
        wall_ns: i64,
        x: &PlantState,
        timed_out: bool,
    ) -> PeriodForce {
        match last {
            Some(c) if self.is_fresh(&c, now_ns, wall_ns) => {
                let (force, clamped) = self.clamp(c.effort);
                let event = if timed_out {
                    CommandEvent::Resumed
                } else {
                    CommandEvent::None
                };
                PeriodForce {
                    force,
                    clamped,
                    timed_out: false,
                    event,
                }
            }
            _ => PeriodForce {
                force: self.timeout_force(x),
                clamped: false,
                timed_out: true,
                event: if last.is_some() && !timed_out {
                    CommandEvent::TimedOut
                } else {
                    CommandEvent::None
                },
            },
        }
    }

    /// One plant period from `x` with `force` applied over period `k`, plus the
    /// disturbance from plant time `disturbance_start_s` = k·dt on (RK4, the plant's
    /// sub-steps and end stops).
    pub fn step(&self, x: &PlantState, force: &Vector3<f64>, k: i64) -> PlantState {
        let t = k as f64 * self.dt;
        let d = if t >= self.disturbance_start_s {
            self.disturbance_effort
        } else {
            Vector3::zeros()
        };
        self.plant.step(x, &(force + d), self.dt)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ros::node_params::sim_defaults;

    fn rules() -> (SimParams, PlantRules) {
        let p = SimParams::from_map(&sim_defaults()).expect("defaults");
        let r = PlantRules::new(&p);
        (p, r)
    }

    fn cmd(effort: [f64; 3], recv_ns: i64) -> CommandSample {
        CommandSample {
            effort: Vector3::from(effort),
            stamp_ns: recv_ns,
            recv_ns,
        }
    }

    #[test]
    fn a_fresh_command_is_clamped_to_the_limits_a_stale_one_brakes_against_gravity() {
        let (p, r) = rules();
        let lim = r.plant.limits.effort_max;
        let x = PlantState::new(p.initial_position, Vector3::new(0.2, -0.1, 0.3));
        let c = cmd([2.0 * lim[0], 0.5 * lim[1], -3.0 * lim[2]], 0);
        let f = r.command_force(Some(c), 1_000, 1_000, &x, true);
        assert_eq!(f.force, Vector3::new(lim[0], 0.5 * lim[1], -lim[2]));
        assert!(f.clamped && !f.timed_out);
        assert_eq!(f.event, CommandEvent::Resumed);
        // stale: τ = G(q) − D(q) b q̇, written out
        let late = (p.command_timeout_s * 1e9) as i64 + 1;
        let f = r.command_force(Some(c), late, late, &x, false);
        let d = &r.plant.dynamics;
        let want = d.gravity(&x.position) - d.mass_diagonal(&x.position).component_mul(&x.velocity) * p.brake_rate;
        assert_eq!(f.force, want);
        assert_eq!((f.timed_out, f.event), (true, CommandEvent::TimedOut));
        // still stale: no second event; no command at all: no event either
        assert_eq!(r.command_force(Some(c), late, late, &x, true).event, CommandEvent::None);
        assert_eq!(r.command_force(None, 0, 0, &x, true).event, CommandEvent::None);
    }

    #[test]
    fn a_command_queued_through_a_stall_is_old_on_the_wall_clock() {
        let (p, r) = rules();
        let x = PlantState::new(p.initial_position, Vector3::zeros());
        let t = (p.command_timeout_s * 1e9) as i64;
        // read just now, but it answers a state stamped longer ago than the timeout
        let c = CommandSample {
            effort: Vector3::new(1.0, 1.0, 1.0),
            stamp_ns: 0,
            recv_ns: t + 5,
        };
        assert!(!r.is_fresh(&c, t + 10, t + 10));
        assert!(r.command_force(Some(c), t + 10, t + 10, &x, false).timed_out);
    }

    #[test]
    fn the_disturbance_acts_from_its_start_time_on() {
        let (mut p, _) = rules();
        p.disturbance_effort = Vector3::new(0.0, 0.0, 5.0);
        p.disturbance_start_s = 0.01;
        let r = PlantRules::new(&p);
        let x = PlantState::new(p.initial_position, Vector3::zeros());
        let f = r.timeout_force(&x);
        // before the start: exactly the plant's own step; from k·dt = start on: with +5 N
        assert_eq!(r.step(&x, &f, 9), r.plant.step(&x, &f, r.dt));
        assert_eq!(r.step(&x, &f, 10), r.plant.step(&x, &(f + p.disturbance_effort), r.dt));
        assert_eq!(disturbance_at(&p, 0.0099), Vector3::zeros());
        assert_eq!(disturbance_at(&p, 0.01), p.disturbance_effort);
    }
}
