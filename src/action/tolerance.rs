//! Tolerances of a `FollowJointTrajectory` goal and the judging of the executing goal,
//! as joint_trajectory_controller's `tolerances.hpp` (Jazzy): a tolerance of 0 is not
//! checked; a violation is `tol > 0 && |error| > tol`. Units per joint: rad or m, rad/s or
//! m/s, rad/s² or m/s²; times in s. Pure; allocation-free where the loop uses it.

use nalgebra::Vector3;

/// The tolerances of one joint (0 = not checked).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct JointTol {
    pub position: f64,
    pub velocity: f64,
    pub acceleration: f64,
}

/// The tolerances a goal is judged by (model joint order).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Tolerances {
    /// Checked while the trajectory runs (before its last point).
    pub path: [JointTol; 3],
    /// Checked from the last point on: the goal succeeds once every joint is within.
    pub goal: [JointTol; 3],
    /// How long after the last point's time the goal may take to be within the goal
    /// tolerance (s); 0 = for ever.
    pub goal_time_s: f64,
}

/// JTC's `resolve_tolerance_source`: a goal value `> 0` overrides, `-1` removes the check
/// (0), `0` keeps the default; another negative value is illegal.
fn resolve(default: f64, goal: f64) -> Result<f64, ()> {
    if goal > 0.0 {
        Ok(goal)
    } else if (goal + 1.0).abs() < f32::EPSILON as f64 {
        Ok(0.0)
    } else if goal < 0.0 || goal.is_nan() {
        Err(())
    } else {
        Ok(default)
    }
}

impl Tolerances {
    /// The defaults from the parameters: `constraints.<joint>.trajectory` (path position),
    /// `constraints.<joint>.goal` (goal position), `constraints.stopped_velocity_tolerance`
    /// (goal velocity), `constraints.goal_time`.
    pub fn defaults(trajectory: [f64; 3], goal: [f64; 3], stopped_velocity: f64, goal_time_s: f64) -> Self {
        let mut t = Tolerances {
            goal_time_s,
            ..Default::default()
        };
        for i in 0..3 {
            t.path[i].position = trajectory[i];
            t.goal[i].position = goal[i];
            t.goal[i].velocity = stopped_velocity;
        }
        t
    }

    /// These defaults with a goal's `path_tolerance`, `goal_tolerance` and
    /// `goal_time_tolerance` (s) applied, as JTC's `get_segment_tolerances`. An illegal
    /// value or a joint that is not one of `joints` makes the *whole* goal use the
    /// defaults: `Err` says why (JTC logs it and goes on).
    pub fn for_goal(
        &self,
        joints: &[String; 3],
        path: &[(&str, JointTol)],
        goal: &[(&str, JointTol)],
        goal_time_s: f64,
    ) -> Result<Self, String> {
        let mut t = *self;
        t.goal_time_s = resolve(self.goal_time_s, goal_time_s).map_err(|_| {
            format!("Specified illegal goal_time_tolerance: {goal_time_s:.6}. Using default tolerances")
        })?;
        for (list, what, into) in [
            (path, "path_tolerance", &mut t.path),
            (goal, "goal_tolerance", &mut t.goal),
        ] {
            for (name, jt) in list {
                let Some(i) = joints.iter().position(|j| j == name) else {
                    return Err(format!(
                        "joint '{name}' specified in goal.{what} does not exist. Using default tolerances."
                    ));
                };
                let base = into[i];
                let field = |d: f64, g: f64, kind: &str| {
                    resolve(d, g).map_err(|_| {
                        format!(
                            "joint '{name}' specified in goal.{what} has a invalid {kind} tolerance. Using default tolerances."
                        )
                    })
                };
                into[i] = JointTol {
                    position: field(base.position, jt.position, "position")?,
                    velocity: field(base.velocity, jt.velocity, "velocity")?,
                    acceleration: field(base.acceleration, jt.acceleration, "acceleration")?,
                };
            }
        }
        Ok(t)
    }
}

/// The errors of one cycle: reference − measured (position, velocity; acceleration
/// against a measured 0, as JTC counts a missing state acceleration).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Errors {
    pub position: Vector3<f64>,
    pub velocity: Vector3<f64>,
    pub acceleration: Vector3<f64>,
}

/// The first joint outside `tol` (`tol > 0 && |error| > tol` for position, velocity or
/// acceleration), if any.
pub fn violated(tol: &[JointTol; 3], e: &Errors) -> Option<usize> {
    let out = |t: f64, x: f64| t > 0.0 && x.abs() > t;
    (0..3).find(|&i| {
        out(tol[i].position, e.position[i])
            || out(tol[i].velocity, e.velocity[i])
            || out(tol[i].acceleration, e.acceleration[i])
    })
}

/// How the executing goal ended.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Verdict {
    /// Within the goal tolerance after the last point.
    Succeeded,
    /// Outside the path tolerance (model joint index) before the last point.
    PathViolated { joint: usize },
    /// Not within the goal tolerance `late_s` after the last point, more than `goal_time`.
    GoalTimeViolated { late_s: f64 },
}

/// The executing goal, as the loop judges it every cycle: `token` names it to the I/O
/// side (which maps it to the goal id).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GoalJudge {
    pub token: u64,
    pub tol: Tolerances,
}

impl GoalJudge {
    /// The verdict at `t` s into a trajectory of `duration_s`, with this cycle's errors:
    /// before the last point the path tolerance (a violation aborts); from it on the goal
    /// tolerance (within: success; still outside more than `goal_time` after it: abort).
    pub fn judge(&self, t: f64, duration_s: f64, e: &Errors) -> Option<Verdict> {
        if t < duration_s {
            return violated(&self.tol.path, e).map(|joint| Verdict::PathViolated { joint });
        }
        if violated(&self.tol.goal, e).is_none() {
            return Some(Verdict::Succeeded);
        }
        let late = t - duration_s;
        (self.tol.goal_time_s > 0.0 && late > self.tol.goal_time_s)
            .then_some(Verdict::GoalTimeViolated { late_s: late })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn jt(name: &str, p: f64, v: f64, a: f64) -> (&str, JointTol) {
        (
            name,
            JointTol {
                position: p,
                velocity: v,
                acceleration: a,
            },
        )
    }

    fn joints() -> [String; 3] {
        ["theta1".into(), "d2".into(), "d3".into()]
    }

    #[test]
    fn goal_values_override_keep_or_remove_as_jtc() {
        let d = Tolerances::defaults([0.1, 0.2, 0.3], [0.01, 0.02, 0.03], 0.05, 2.0);
        let t = d
            .for_goal(&joints(), &[jt("d2", 0.5, 0.0, -1.0)], &[jt("d3", -1.0, 0.7, 0.0)], 0.0)
            .unwrap();
        assert_eq!(
            t.path[1],
            JointTol {
                position: 0.5,
                velocity: 0.0,
                acceleration: 0.0
            }
        );
        assert_eq!(t.path[0], d.path[0]);
        assert_eq!(
            t.goal[2],
            JointTol {
                position: 0.0,
                velocity: 0.7,
                acceleration: 0.0
            }
        );
        assert_eq!(
            t.goal[0].velocity, 0.05,
            "stopped_velocity_tolerance is the goal velocity"
        );
        assert_eq!(t.goal_time_s, 2.0, "0 keeps the default goal time");
        assert_eq!(d.for_goal(&joints(), &[], &[], -1.0).unwrap().goal_time_s, 0.0);
        assert_eq!(d.for_goal(&joints(), &[], &[], 3.5).unwrap().goal_time_s, 3.5);
        // illegal values and unknown joints: the whole goal falls back to the defaults
        let e = d
            .for_goal(&joints(), &[jt("d2", -0.5, 0.0, 0.0)], &[], 0.0)
            .unwrap_err();
        assert!(e.contains("'d2'") && e.contains("invalid position"), "{e}");
        let e = d
            .for_goal(&joints(), &[], &[jt("elbow", 0.1, 0.0, 0.0)], 0.0)
            .unwrap_err();
        assert!(e.contains("'elbow'") && e.contains("does not exist"), "{e}");
        let e = d.for_goal(&joints(), &[], &[], -2.0).unwrap_err();
        assert!(e.contains("illegal goal_time_tolerance: -2.000000"), "{e}");
    }

    fn errs(p: [f64; 3], v: [f64; 3]) -> Errors {
        Errors {
            position: Vector3::from(p),
            velocity: Vector3::from(v),
            acceleration: Vector3::zeros(),
        }
    }

    #[test]
    fn the_judge_checks_the_path_then_the_goal_then_the_goal_time() {
        let j = GoalJudge {
            token: 7,
            tol: Tolerances::defaults([0.1, 0.0, 0.1], [0.01, 0.01, 0.01], 0.02, 0.5),
        };
        // running: within the path tolerance (d2 unchecked: 0) → no verdict; outside → abort
        assert_eq!(j.judge(0.5, 1.0, &errs([0.05, 5.0, -0.099], [0.0; 3])), None);
        assert_eq!(
            j.judge(0.5, 1.0, &errs([0.0, 0.0, -0.11], [0.0; 3])),
            Some(Verdict::PathViolated { joint: 2 })
        );
        // after the last point: the goal tolerance, positions and the stopped velocity
        assert_eq!(
            j.judge(1.0, 1.0, &errs([0.009, -0.01, 0.0], [0.0, 0.0, 0.019])),
            Some(Verdict::Succeeded)
        );
        assert_eq!(j.judge(1.2, 1.0, &errs([0.0, 0.0, 0.0], [0.0, 0.03, 0.0])), None);
        assert_eq!(
            j.judge(1.6, 1.0, &errs([0.02, 0.0, 0.0], [0.0; 3])),
            Some(Verdict::GoalTimeViolated { late_s: 1.6 - 1.0 })
        );
        // goal_time 0: waits for ever
        let mut forever = j;
        forever.tol.goal_time_s = 0.0;
        assert_eq!(forever.judge(100.0, 1.0, &errs([0.02, 0.0, 0.0], [0.0; 3])), None);
        assert_eq!(
            super::super::text::goal_time_violated(0.123_456_7),
            "Aborted due to goal_time_tolerance exceeding by 0.123457 seconds"
        );
    }
}
