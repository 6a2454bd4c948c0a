//! The goals of an action server, as rcl_action and rclcpp_action keep them: one executing
//! goal at a time (a new one preempts it), each goal's status and, once it is terminal,
//! its result, kept [`RESULT_RETENTION_NS`] so that a late or repeated `get_result` is
//! answered; cancel requests answered with rcl_action's rules. Pure: time (ns of the
//! controller's clock) is passed in.

/// `action_msgs/GoalStatus` values.
pub mod status {
    pub const UNKNOWN: i8 = 0;
    pub const ACCEPTED: i8 = 1;
    pub const EXECUTING: i8 = 2;
    pub const CANCELING: i8 = 3;
    pub const SUCCEEDED: i8 = 4;
    pub const CANCELED: i8 = 5;
    pub const ABORTED: i8 = 6;
}

/// `action_msgs/CancelGoal` return codes.
pub mod cancel_code {
    pub const ERROR_NONE: i8 = 0;
    pub const ERROR_REJECTED: i8 = 1;
    pub const ERROR_UNKNOWN_GOAL_ID: i8 = 2;
    pub const ERROR_GOAL_TERMINATED: i8 = 3;
}

/// How long a terminal goal's result is kept (ns): 60 s (rcl_action's default is 10 s;
/// a script that fetches the result late still gets it).
pub const RESULT_RETENTION_NS: i64 = 60_000_000_000;

/// At most this many goals are remembered; the oldest terminal ones go first.
pub const MAX_GOALS: usize = 256;

/// A goal id (`unique_identifier_msgs/UUID`).
pub type GoalId = [u8; 16];

/// A terminal goal's result (`FollowJointTrajectory_Result`).
#[derive(Clone, Debug, PartialEq)]
pub struct Outcome {
    pub status: i8,
    pub error_code: i32,
    pub error_string: String,
}

/// One goal.
#[derive(Clone, Debug, PartialEq)]
pub struct Goal {
    pub id: GoalId,
    /// When it was accepted (ns): its `GoalInfo.stamp`.
    pub accepted_ns: i64,
    pub status: i8,
    /// Set once terminal.
    pub outcome: Option<Outcome>,
    /// When it became terminal (ns).
    pub finished_ns: i64,
}

impl Goal {
    pub fn is_terminal(&self) -> bool {
        matches!(self.status, status::SUCCEEDED | status::CANCELED | status::ABORTED)
    }
}

/// What `get_result` gets for a goal id.
#[derive(Clone, Debug, PartialEq)]
pub enum ResultQuery {
    /// Not a goal of this server (or its result expired): `STATUS_UNKNOWN` and an empty
    /// result, at once (as rclcpp_action).
    Unknown,
    /// Still running: the answer waits for its end.
    Pending,
    Done(Outcome),
}

/// The answer to a cancel request, and the goals it ends (CANCELED, empty result).
#[derive(Clone, Debug, PartialEq)]
pub struct CancelAnswer {
    pub return_code: i8,
    /// `(id, accepted_ns)` of each goal now canceling (`goals_canceling`).
    pub canceling: Vec<(GoalId, i64)>,
}

/// The server's goals.
#[derive(Clone, Debug, Default)]
pub struct Goals {
    goals: Vec<Goal>,
    executing: Option<GoalId>,
}

impl Goals {
    pub fn new() -> Self {
        Self::default()
    }

    /// The executing goal, if any.
    pub fn executing(&self) -> Option<GoalId> {
        self.executing
    }

    pub fn get(&self, id: &GoalId) -> Option<&Goal> {
        self.goals.iter().find(|g| g.id == *id)
    }

    /// Every goal still remembered, in acceptance order (the `_action/status` list).
    pub fn all(&self) -> &[Goal] {
        &self.goals
    }

    /// Whether `id` is already a goal here (a repeated goal id is rejected).
    pub fn knows(&self, id: &GoalId) -> bool {
        self.get(id).is_some()
    }

    /// Accept `id` at `now_ns` and make it the executing goal. The goal it preempts, if
    /// any, is aborted first (`INVALID_GOAL`, JTC's "preempted" text) and returned.
    pub fn accept(&mut self, id: GoalId, now_ns: i64) -> Option<GoalId> {
        let preempted = self.executing.take();
        if let Some(old) = preempted {
            self.finish(
                &old,
                Outcome {
                    status: status::ABORTED,
                    error_code: super::error_code::INVALID_GOAL,
                    error_string: super::text::PREEMPTED.into(),
                },
                now_ns,
            );
        }
        self.make_room();
        self.goals.push(Goal {
            id,
            accepted_ns: now_ns,
            status: status::EXECUTING,
            outcome: None,
            finished_ns: 0,
        });
        self.executing = Some(id);
        preempted
    }

    /// End goal `id` with `outcome` (ignored for an unknown or terminal goal). Returns
    /// whether it ended now.
    pub fn finish(&mut self, id: &GoalId, outcome: Outcome, now_ns: i64) -> bool {
        let Some(g) = self.goals.iter_mut().find(|g| g.id == *id && !g.is_terminal()) else {
            return false;
        };
        g.status = outcome.status;
        g.outcome = Some(outcome);
        g.finished_ns = now_ns;
        if self.executing == Some(*id) {
            self.executing = None;
        }
        true
    }

    /// What `get_result` for `id` gets now.
    pub fn result(&self, id: &GoalId) -> ResultQuery {
        match self.get(id) {
            None => ResultQuery::Unknown,
            Some(g) => match &g.outcome {
                Some(o) => ResultQuery::Done(o.clone()),
                None => ResultQuery::Pending,
            },
        }
    }

    /// A cancel request (`GoalInfo`: `id`, `stamp_ns`), as rcl_action's
    /// `rcl_action_process_cancel_request`: an id with a zero stamp cancels that goal
    /// (`ERROR_UNKNOWN_GOAL_ID` if it is not one, `ERROR_GOAL_TERMINATED` if it has ended);
    /// a zero id and zero stamp cancel every goal; a stamp cancels every goal accepted at or
    /// before it, and the id's goal too. The goals canceled end CANCELED with an empty result
    /// (JTC accepts every cancel); an empty list is `ERROR_NONE`.
    pub fn cancel(&mut self, id: GoalId, stamp_ns: i64, now_ns: i64) -> CancelAnswer {
        let zero_id = id == [0; 16];
        if !zero_id && stamp_ns == 0 {
            match self.get(&id) {
                None => return answer(cancel_code::ERROR_UNKNOWN_GOAL_ID, Vec::new()),
                Some(g) if g.is_terminal() => return answer(cancel_code::ERROR_GOAL_TERMINATED, Vec::new()),
                Some(_) => {}
            }
        }
        let chosen: Vec<(GoalId, i64)> = self
            .goals
            .iter()
            .filter(|g| !g.is_terminal())
            .filter(|g| (zero_id && stamp_ns == 0) || g.id == id || (stamp_ns != 0 && g.accepted_ns <= stamp_ns))
            .map(|g| (g.id, g.accepted_ns))
            .collect();
        for (g, _) in &chosen {
            self.finish(
                g,
                Outcome {
                    status: status::CANCELED,
                    error_code: 0,
                    error_string: String::new(),
                },
                now_ns,
            );
        }
        answer(cancel_code::ERROR_NONE, chosen)
    }

    /// Forget terminal goals whose result is older than [`RESULT_RETENTION_NS`]; returns
    /// whether any went (the status list changed).
    pub fn expire(&mut self, now_ns: i64) -> bool {
        let before = self.goals.len();
        self.goals
            .retain(|g| !g.is_terminal() || now_ns - g.finished_ns < RESULT_RETENTION_NS);
        self.goals.len() != before
    }

    /// Keep at most [`MAX_GOALS`] - 1 before adding one: the oldest terminal goals go.
    fn make_room(&mut self) {
        while self.goals.len() >= MAX_GOALS {
            match self.goals.iter().position(Goal::is_terminal) {
                Some(i) => {
                    self.goals.remove(i);
                }
                None => break,
            }
        }
    }
}

fn answer(return_code: i8, canceling: Vec<(GoalId, i64)>) -> CancelAnswer {
    CancelAnswer { return_code, canceling }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn id(n: u8) -> GoalId {
        [n; 16]
    }

    fn done(code: i32) -> Outcome {
        Outcome {
            status: status::SUCCEEDED,
            error_code: code,
            error_string: "ok".into(),
        }
    }

    #[test]
    fn a_new_goal_preempts_the_executing_one_with_jtc_s_result() {
        let mut g = Goals::new();
        assert_eq!(g.accept(id(1), 10), None);
        assert_eq!(g.result(&id(1)), ResultQuery::Pending);
        assert_eq!(g.accept(id(2), 20), Some(id(1)));
        assert_eq!(g.executing(), Some(id(2)));
        let ResultQuery::Done(o) = g.result(&id(1)) else {
            panic!()
        };
        assert_eq!(
            (o.status, o.error_code, o.error_string.as_str()),
            (status::ABORTED, -1, "Current goal preempted by new incoming action.")
        );
        assert!(g.finish(&id(2), done(0), 30));
        assert!(!g.finish(&id(2), done(0), 31), "a terminal goal ends once");
        assert_eq!(g.executing(), None);
        assert_eq!(g.result(&id(9)), ResultQuery::Unknown);
    }

    #[test]
    fn cancel_follows_rcl_action() {
        let mut g = Goals::new();
        g.accept(id(1), 100);
        g.finish(&id(1), done(0), 150);
        g.accept(id(2), 200);
        // one goal by id
        assert_eq!(g.cancel(id(9), 0, 300).return_code, cancel_code::ERROR_UNKNOWN_GOAL_ID);
        assert_eq!(g.cancel(id(1), 0, 300).return_code, cancel_code::ERROR_GOAL_TERMINATED);
        let a = g.cancel(id(2), 0, 300);
        assert_eq!(
            (a.return_code, a.canceling),
            (cancel_code::ERROR_NONE, vec![(id(2), 200)])
        );
        let ResultQuery::Done(o) = g.result(&id(2)) else {
            panic!()
        };
        assert_eq!(
            (o.status, o.error_code, o.error_string.as_str()),
            (status::CANCELED, 0, "")
        );
        // all (zero id, zero stamp), and by stamp (accepted at or before it)
        g.accept(id(3), 400);
        let a = g.cancel([0; 16], 0, 500);
        assert_eq!(a.canceling, vec![(id(3), 400)]);
        g.accept(id(4), 600);
        assert!(g.cancel([0; 16], 599, 700).canceling.is_empty());
        assert_eq!(g.cancel([0; 16], 600, 700).canceling, vec![(id(4), 600)]);
        assert_eq!(
            g.cancel([0; 16], 0, 800),
            CancelAnswer {
                return_code: 0,
                canceling: vec![]
            }
        );
    }

    #[test]
    fn results_are_kept_for_the_retention_then_forgotten() {
        let mut g = Goals::new();
        g.accept(id(1), 0);
        g.finish(&id(1), done(0), 1_000);
        assert!(!g.expire(1_000 + RESULT_RETENTION_NS - 1));
        assert!(matches!(g.result(&id(1)), ResultQuery::Done(_)));
        assert!(g.expire(1_000 + RESULT_RETENTION_NS));
        assert_eq!(g.result(&id(1)), ResultQuery::Unknown);
        // an executing goal is never forgotten, and the table is bounded
        g.accept(id(2), 0);
        for n in 0..(MAX_GOALS as u32 + 10) {
            let mut i = [0u8; 16];
            i[..4].copy_from_slice(&n.to_le_bytes());
            i[15] = 0xff;
            g.accept(i, 1);
        }
        assert!(g.all().len() <= MAX_GOALS);
    }
}
