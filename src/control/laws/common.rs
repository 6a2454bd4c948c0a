//! What the laws share: the computed-torque primitives (paper eqs. 10–15), the actuator
//! saturation with its non-finite guard, and the bumpless-transfer offset.
//!
//! The computed-torque (inverse-dynamics) law:
//!
//! u = D(q) a_q + C(q, q̇) q̇ + G(q),  a_q = q̈_d − K_P e − K_D ė,  e = q − q_d.
//!
//! With a perfect model the closed loop obeys ë + K_D ė + K_P e = 0 per joint.
//! (Eq. 13 swaps K0 and K1 against eq. 14; this is the consistent form.)

use nalgebra::Vector3;

use crate::model::Dynamics;

/// Time constant (s) of the decaying offset that makes a switch into `robust` or
/// `fuzzy_direct` bumpless.
pub const BUMPLESS_DECAY_S: f64 = 0.1;

/// Outer-loop acceleration a_q = q̈_d − K_P e − K_D ė (per joint, element-wise gains).
#[inline]
pub fn outer_loop(
    qdd_ref: &Vector3<f64>,
    kp: &Vector3<f64>,
    kd: &Vector3<f64>,
    e: &Vector3<f64>,
    ed: &Vector3<f64>,
) -> Vector3<f64> {
    qdd_ref - kp.component_mul(e) - kd.component_mul(ed)
}

/// u = D(q) a_q + C(q, q̇) q̇ + G(q) with the controller's own model.
#[inline]
pub fn computed_torque(model: &Dynamics, q: &Vector3<f64>, qd: &Vector3<f64>, a_q: &Vector3<f64>) -> Vector3<f64> {
    model.inverse(q, qd, a_q)
}

/// Clamp u element-wise to ±limit; returns the clamped vector and which joints bound.
#[inline]
pub fn saturate(u: &Vector3<f64>, limit: &Vector3<f64>) -> (Vector3<f64>, [bool; 3]) {
    let mut out = *u;
    let mut hit = [false; 3];
    for i in 0..3 {
        if out[i] > limit[i] {
            out[i] = limit[i];
            hit[i] = true;
        } else if out[i] < -limit[i] {
            out[i] = -limit[i];
            hit[i] = true;
        }
    }
    (out, hit)
}

/// The effort sent for the law's output u: [`saturate`]d to ±`limit` when there is one, and
/// a non-finite component (an overflow from an absurd but finite state) replaced by 0 and
/// reported as saturated, so NaN/inf never reaches an actuator.
#[inline]
pub fn limit(u: &Vector3<f64>, limit: Option<&Vector3<f64>>) -> (Vector3<f64>, [bool; 3]) {
    let (mut effort, mut saturated) = match limit {
        Some(l) => saturate(u, l),
        None => (*u, [false; 3]),
    };
    for i in 0..3 {
        if !effort[i].is_finite() {
            effort[i] = 0.0;
            saturated[i] = true;
        }
    }
    (effort, saturated)
}

/// The bumpless transfer into the four modes for a wrong model: after a change of mode or
/// gains the first step's output equals the last effort sent. `fuzzy_pid` and `adaptive`
/// first absorb what they can into their state (from [`Bumpless::pending_from`]); what is
/// left is the offset u_prev − u that [`Bumpless::offset`] adds, decaying with time
/// constant [`BUMPLESS_DECAY_S`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bumpless {
    /// The effort of the last step (N·m, N, N).
    pub last_effort: Option<Vector3<f64>>,
    /// A change of mode or gains waits for the next step's transfer.
    pub pending: bool,
    /// The decaying transfer offset (N·m, N, N).
    pub offset: Vector3<f64>,
}

impl Bumpless {
    /// Nothing sent yet, nothing pending, no offset.
    pub fn fresh() -> Self {
        Self {
            last_effort: None,
            pending: false,
            offset: Vector3::zeros(),
        }
    }

    /// A configuration change: the offset is cleared and a transfer waits for the next
    /// step when `pending`.
    pub fn arm(&mut self, pending: bool) {
        self.offset = Vector3::zeros();
        self.pending = pending;
    }

    /// u_prev while a transfer is pending (for the laws that absorb it into their state).
    #[inline]
    pub fn pending_from(&self) -> Option<Vector3<f64>> {
        if self.pending {
            self.last_effort
        } else {
            None
        }
    }

    /// This step's offset to add to u (set on a pending transfer to u_prev − u, or zero if
    /// that is not finite; then decaying by exp(−dt / [`BUMPLESS_DECAY_S`]) per step and
    /// dropped below 1e-12). Ends the pending transfer.
    #[inline]
    pub fn offset(&mut self, u: &Vector3<f64>, dt: f64) -> Vector3<f64> {
        if self.pending {
            self.pending = false;
            if let Some(prev) = self.last_effort {
                let d = prev - u;
                self.offset = if d.iter().all(|v| v.is_finite()) {
                    d
                } else {
                    Vector3::zeros()
                };
            }
        }
        let now = self.offset;
        if now != Vector3::zeros() {
            self.offset *= (-dt / BUMPLESS_DECAY_S).exp();
            if self.offset.amax() < 1e-12 {
                self.offset = Vector3::zeros();
            }
        }
        now
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn limit_clamps_and_replaces_non_finite_by_zero() {
        let l = Vector3::new(10.0, 20.0, 30.0);
        let (e, s) = limit(&Vector3::new(12.0, -25.0, 5.0), Some(&l));
        assert_eq!(e, Vector3::new(10.0, -20.0, 5.0));
        assert_eq!(s, [true, true, false]);
        let (e, s) = limit(&Vector3::new(f64::NAN, f64::INFINITY, -7.0), None);
        assert_eq!(e, Vector3::new(0.0, 0.0, -7.0));
        assert_eq!(s, [true, true, false]);
    }

    #[test]
    fn bumpless_offset_starts_at_the_jump_and_decays_with_its_time_constant() {
        let mut b = Bumpless::fresh();
        b.last_effort = Some(Vector3::new(5.0, -3.0, 1.0));
        b.arm(true);
        let u = Vector3::new(2.0, 1.0, 1.0);
        assert_eq!(b.pending_from(), b.last_effort);
        // the first step sends exactly u_prev
        assert_eq!(u + b.offset(&u, 1e-3), Vector3::new(5.0, -3.0, 1.0));
        assert_eq!(b.pending_from(), None);
        let d = Vector3::new(3.0, -4.0, 0.0);
        let mut t = 1e-3;
        for _ in 0..99 {
            let o = b.offset(&u, 1e-3);
            assert!((o - d * (-t / BUMPLESS_DECAY_S).exp()).amax() < 1e-12);
            t += 1e-3;
        }
    }
}
