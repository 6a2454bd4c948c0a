//! The six control laws, one module each, with what they share written once.
//!
//! Sign convention throughout: e = q − q_d, ė = q̇ − q̇_d, and the project's outer loop
//! a_q = q̈_d − K_P e − K_D ė. Efforts are in N·m (θ1), N (d2), N (d3).
//!
//! | mode | module | law |
//! |---|---|---|
//! | `pd` | [`pd`] | u = D̂ a_q + Ĉ q̇ + Ĝ, fixed K_P, K_D (paper eqs. 10–15) |
//! | `fuzzy_pd` | [`fuzzy_pd`] | the same with K̂_P, K̂_D scheduled by ΔW1, ΔW2 (eqs. 16–17) |
//! | `fuzzy_pid` | [`fuzzy_pid`] | fuzzy PD plus −K_I ∫e dt in a, with anti-windup |
//! | `robust` | [`robust`] | fuzzy PD plus a boundary-layer robust term τ_r |
//! | `adaptive` | [`adaptive`] | Slotine–Li: u = Y θ̂ − K_D s, θ̂̇ = −Γ Yᵀ s projected |
//! | `fuzzy_direct` | [`fuzzy_direct`] | u = −K̂_P e − K̂_D ė + Ĝ, no inverse dynamics |
//!
//! Each law is a `step` function: the shared [`Context`] (the controller's model, the fuzzy
//! [`schedule::Scheduler`], the actuator limits), the mode's gains from [`super::gains`],
//! the mode's own state by `&mut` (the integral z, the estimates θ̂, the bumpless
//! transfer), and one [`Step`] of inputs; it returns the [`Command`]. No allocation, no
//! hidden state, fixed-size nalgebra types only. Shared: the computed-torque primitives
//! and the saturation with its non-finite guard ([`common`]), the fuzzy gain schedule
//! ([`schedule`]) and the decaying bumpless offset ([`common::Bumpless`]). Which law runs,
//! and how its state is carried across configuration changes, is
//! [`super::controller::Controller`]'s business.

pub mod adaptive;
pub mod common;
pub mod fuzzy_direct;
pub mod fuzzy_pd;
pub mod fuzzy_pid;
pub mod pd;
pub mod robust;
pub mod schedule;

use nalgebra::Vector3;

use self::schedule::{Scheduled, Scheduler};
use crate::model::{Dynamics, JointState};

/// Desired motion: q_d, q̇_d, q̈_d.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Reference {
    pub position: Vector3<f64>,
    pub velocity: Vector3<f64>,
    pub acceleration: Vector3<f64>,
}

impl Reference {
    /// A constant setpoint (a step when it changes).
    pub fn hold(position: Vector3<f64>) -> Self {
        Self {
            position,
            velocity: Vector3::zeros(),
            acceleration: Vector3::zeros(),
        }
    }
}

/// One step's output and everything worth publishing about it.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Command {
    /// Force/torque sent to the actuators (after saturation): N·m, N, N.
    pub effort: Vector3<f64>,
    /// The law's output before saturation.
    pub effort_unsaturated: Vector3<f64>,
    /// Which joints hit their actuator limit this step.
    pub saturated: [bool; 3],
    /// Scheduled gains K̂_P, K̂_D actually used.
    pub kp: Vector3<f64>,
    pub kd: Vector3<f64>,
    /// Fuzzy outputs ΔW1, ΔW2 (zero in PD mode).
    pub dw1: Vector3<f64>,
    pub dw2: Vector3<f64>,
    /// e = q − q_d and ė = q̇ − q̇_d.
    pub error: Vector3<f64>,
    pub error_rate: Vector3<f64>,
    /// `fuzzy_pid`: the integral z = ∫ e dt used this step (rad·s, m·s); zero otherwise.
    pub integral: Vector3<f64>,
    /// `robust`: σ = ė + Λ e; `adaptive`: s = ė + Λ e; zero otherwise.
    pub sliding: Vector3<f64>,
    /// `robust`: the robust term τ_r (N·m, N, N); zero otherwise.
    pub robust_effort: Vector3<f64>,
}

impl Command {
    /// The fields every law fills: the gains used, u before and after [`Context::limit`],
    /// e and ė; the mode-specific ones (`integral`, `sliding`, `robust_effort`) zero.
    #[inline]
    pub fn of(s: &Step, k: &Scheduled, u: Vector3<f64>, limited: (Vector3<f64>, [bool; 3])) -> Self {
        let (effort, saturated) = limited;
        Command {
            effort,
            effort_unsaturated: u,
            saturated,
            kp: k.kp,
            kd: k.kd,
            dw1: k.dw1,
            dw2: k.dw2,
            error: s.e,
            error_rate: s.ed,
            ..Command::default()
        }
    }
}

/// One step's inputs, as every law sees them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Step {
    /// Measured q (rad, m, m).
    pub q: Vector3<f64>,
    /// Measured q̇ (rad/s, m/s, m/s).
    pub qd: Vector3<f64>,
    /// q_d, q̇_d, q̈_d.
    pub reference: Reference,
    /// e = q − q_d.
    pub e: Vector3<f64>,
    /// ė = q̇ − q̇_d.
    pub ed: Vector3<f64>,
    /// Sample period (s); the static laws ignore it.
    pub dt: f64,
}

impl Step {
    #[inline]
    pub fn new(state: &JointState, reference: &Reference, dt: f64) -> Self {
        Self {
            q: state.position,
            qd: state.velocity,
            reference: *reference,
            e: state.position - reference.position,
            ed: state.velocity - reference.velocity,
            dt,
        }
    }
}

/// What every law shares: the controller's model of the arm, the fuzzy schedule and the
/// actuator limits.
#[derive(Clone, Copy, Debug)]
pub struct Context<'a> {
    /// The controller's model D̂, Ĉ, Ĝ (may differ from the plant).
    pub model: &'a Dynamics,
    pub scheduler: &'a Scheduler,
    /// Actuator limits (N·m, N, N); `None` = no saturation.
    pub effort_limit: Option<&'a Vector3<f64>>,
}

impl Context<'_> {
    /// The effort sent and which joints bound: see [`common::limit`].
    #[inline]
    pub fn limit(&self, u: &Vector3<f64>) -> (Vector3<f64>, [bool; 3]) {
        common::limit(u, self.effort_limit)
    }
}

#[cfg(test)]
pub(crate) mod test_support {
    //! A context over the `physical` model and a state off the axes, for the laws' tests.
    use nalgebra::Vector3;

    use super::schedule::{Scheduler, SchedulerConfig};
    use super::{Reference, Step};
    use crate::model::{Dynamics, JointState, ModelParams};

    pub fn model() -> Dynamics {
        ModelParams::preset("physical").unwrap().dynamics()
    }

    pub fn scheduler() -> Scheduler {
        Scheduler::new(&SchedulerConfig::default()).unwrap()
    }

    /// q = (0.3, 0.5, 0.7), q̇ = (0.4, −0.2, 0.3) against the reference `r`, dt = 1 ms.
    pub fn at(r: Reference) -> Step {
        let x = JointState::new(Vector3::new(0.3, 0.5, 0.7), Vector3::new(0.4, -0.2, 0.3));
        Step::new(&x, &r, 1e-3)
    }

    /// The reference q_d = q + (−0.01, 0.02, −0.03), q̇_d = q̇ + (0.05, −0.04, 0.02),
    /// q̈_d = (1, −2, 0.5): e = (0.01, −0.02, 0.03), ė = (−0.05, 0.04, −0.02).
    pub fn off_reference() -> Reference {
        Reference {
            position: Vector3::new(0.29, 0.52, 0.67),
            velocity: Vector3::new(0.45, -0.24, 0.32),
            acceleration: Vector3::new(1.0, -2.0, 0.5),
        }
    }

    /// Computed torque written out from the model's coefficients (r = d3 + c3):
    /// D = diag(J0 + μ r², m_lift, m_rad), C q̇ = (2 μ r ḋ3 θ̇1, 0, −μ r θ̇1²), G = (0, m_lift g, 0),
    /// τ_f,i = F_v,i q̇_i + F_c,i tanh(q̇_i / ε_i).
    pub fn inverse_dynamics(d: &Dynamics, q: &Vector3<f64>, qd: &Vector3<f64>, a: &Vector3<f64>) -> Vector3<f64> {
        let r = q[2] + d.c3;
        let f = &d.friction;
        let fr = |i: usize| f.viscous[i] * qd[i] + f.coulomb[i] * (qd[i] / f.epsilon[i]).tanh();
        Vector3::new(
            (d.j0 + d.mu * r * r) * a[0] + 2.0 * d.mu * r * qd[2] * qd[0] + fr(0),
            d.m_lift * a[1] + d.m_lift * d.g + fr(1),
            d.m_rad * a[2] - d.mu * r * qd[0] * qd[0] + fr(2),
        )
    }

    /// The physical preset with friction (viscous 0.5 / 20 / 10, Coulomb 0.3 / 8 / 4, ε 0.01).
    pub fn model_with_friction() -> Dynamics {
        model().with_friction(crate::model::Friction {
            viscous: [0.5, 20.0, 10.0],
            coulomb: [0.3, 8.0, 4.0],
            epsilon: [0.01; 3],
        })
    }

    pub fn close(a: &Vector3<f64>, b: &Vector3<f64>) -> bool {
        (a - b).amax() <= 1e-9 * (1.0 + b.amax())
    }
}
