//! Setpoints as trajectories, fixed capacity (no allocation, `Copy`), sampled by time.
//!
//! * one point at t = 0: a step (the paper's case): q_d jumps, q̇_d = q̈_d = 0;
//! * one point at t = T > 0: a smooth move from the position at activation, quintic
//!   (minimum-jerk) q_d(s) = q0 + (q1 − q0)(10 s³ − 15 s⁴ + 6 s⁵), s = t/T, which
//!   starts and ends at rest with zero acceleration;
//! * several points: a path; each segment is a quintic between successive knots with
//!   the knot velocities and accelerations given in the message (zero if absent).
//!
//! Joints a message does not name keep the reference they had (`NaN` marks them until
//! [`Trajectory::activate`] fills them in).

use nalgebra::Vector3;

use super::controller::Reference;

/// Most points one trajectory holds (a 20 s excitation at 0.1 s knots is 201; the
/// trajectory is `Copy`, 256 × 80 B ≈ 20 kB).
pub const MAX_POINTS: usize = 256;

/// A knot: time from start (s), position, velocity and acceleration per joint (NaN = not
/// named; a velocity or acceleration not given is 0).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Knot {
    pub time_s: f64,
    pub position: Vector3<f64>,
    pub velocity: Vector3<f64>,
    pub acceleration: Vector3<f64>,
}

/// A trajectory ready to run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Trajectory {
    knots: [Knot; MAX_POINTS + 1],
    len: usize,
    activated: bool,
}

/// Why a trajectory was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrajectoryError {
    #[error("trajectory has no points")]
    Empty,
    #[error("trajectory has {0} points, more than the {MAX_POINTS} supported")]
    TooManyPoints(usize),
    #[error("point {point}: time_from_start {time} s must be finite, >= 0 and increasing")]
    BadTime { point: usize, time: f64 },
}

impl Trajectory {
    /// Hold `position` from now on.
    pub fn hold(position: Vector3<f64>) -> Self {
        let mut t = Self {
            knots: [Knot::default(); MAX_POINTS + 1],
            len: 1,
            activated: true,
        };
        t.knots[0] = Knot {
            time_s: 0.0,
            position,
            velocity: Vector3::zeros(),
            acceleration: Vector3::zeros(),
        };
        t
    }

    /// Build from knots (times from the start; positions may hold NaN for joints not
    /// named; velocities NaN → 0). Knot 0 of the stored trajectory is the start state,
    /// filled in at activation.
    pub fn from_points(points: &[Knot]) -> Result<Self, TrajectoryError> {
        if points.is_empty() {
            return Err(TrajectoryError::Empty);
        }
        if points.len() > MAX_POINTS {
            return Err(TrajectoryError::TooManyPoints(points.len()));
        }
        let mut prev = -1.0;
        for (i, p) in points.iter().enumerate() {
            let ok = p.time_s.is_finite() && p.time_s >= 0.0 && (p.time_s > prev || (i == 0 && p.time_s == 0.0));
            if !ok {
                return Err(TrajectoryError::BadTime {
                    point: i,
                    time: p.time_s,
                });
            }
            prev = p.time_s;
        }
        let mut t = Self {
            knots: [Knot::default(); MAX_POINTS + 1],
            len: points.len() + 1,
            activated: false,
        };
        for (i, p) in points.iter().enumerate() {
            t.knots[i + 1] = Knot {
                time_s: p.time_s,
                position: p.position,
                velocity: p.velocity.map(|v| if v.is_finite() { v } else { 0.0 }),
                acceleration: p.acceleration.map(|v| if v.is_finite() { v } else { 0.0 }),
            };
        }
        Ok(t)
    }

    /// Start the trajectory from `current` (the reference position the loop has now):
    /// the start knot becomes `current` at rest, and joints a knot does not name follow
    /// the previous knot (so an unnamed joint holds `current`). No allocation.
    pub fn activate(&mut self, current: &Vector3<f64>) {
        self.knots[0] = Knot {
            time_s: 0.0,
            position: *current,
            velocity: Vector3::zeros(),
            acceleration: Vector3::zeros(),
        };
        for k in 1..self.len {
            for j in 0..3 {
                if !self.knots[k].position[j].is_finite() {
                    self.knots[k].position[j] = self.knots[k - 1].position[j];
                    self.knots[k].velocity[j] = 0.0;
                    self.knots[k].acceleration[j] = 0.0;
                }
            }
        }
        self.activated = true;
    }

    pub fn is_activated(&self) -> bool {
        self.activated
    }

    /// Number of knots including the start knot.
    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The final position.
    pub fn final_position(&self) -> Vector3<f64> {
        self.knots[self.len - 1].position
    }

    /// Duration (s) of the whole trajectory.
    pub fn duration_s(&self) -> f64 {
        self.knots[self.len - 1].time_s
    }

    /// The reference at `t` seconds after activation.
    pub fn sample(&self, t: f64) -> Reference {
        if self.len == 1 || t >= self.duration_s() {
            return Reference::hold(self.final_position());
        }
        let t = t.max(0.0);
        // the segment [k-1, k] containing t (knot times strictly increase after knot 0,
        // except a first point at t = 0: a step to it, then the path): the first knot
        // k ≥ 1 with t < time_k (binary search, O(log n) per sample), at most the last
        let k = 1 + self.knots[1..self.len - 1].partition_point(|kn| t >= kn.time_s);
        let (a, b) = (&self.knots[k - 1], &self.knots[k]);
        let h = b.time_s - a.time_s;
        if h <= 0.0 {
            return Reference::hold(b.position);
        }
        let mut r = Reference::default();
        for j in 0..3 {
            let (p, v, a2) = quintic(
                [a.position[j], a.velocity[j], a.acceleration[j]],
                [b.position[j], b.velocity[j], b.acceleration[j]],
                h,
                t - a.time_s,
            );
            r.position[j] = p;
            r.velocity[j] = v;
            r.acceleration[j] = a2;
        }
        r
    }
}

/// Quintic Hermite from (p0, v0, a0) to (p1, v1, a1) over h, at τ: (position, velocity,
/// acceleration): p(τ) = Σ c_i τ^i with c0 = p0, c1 = v0, c2 = a0/2 and
/// c3 = [20 Δ − (8 v1 + 12 v0) h − (3 a0 − a1) h²] / (2 h³),
/// c4 = [−30 Δ + (14 v1 + 16 v0) h + (3 a0 − 2 a1) h²] / (2 h⁴),
/// c5 = [12 Δ − 6 (v1 + v0) h + (a1 − a0) h²] / (2 h⁵),  Δ = p1 − p0
/// (zero knot accelerations give the rest-to-rest minimum-jerk segment).
fn quintic(k0: [f64; 3], k1: [f64; 3], h: f64, tau: f64) -> (f64, f64, f64) {
    let ([p0, v0, a0], [p1, v1, a1]) = (k0, k1);
    let d = p1 - p0;
    let h2 = h * h;
    let c0 = p0;
    let c1 = v0;
    let c2 = 0.5 * a0;
    let c3 = (20.0 * d - (8.0 * v1 + 12.0 * v0) * h - (3.0 * a0 - a1) * h2) / (2.0 * h.powi(3));
    let c4 = (-30.0 * d + (14.0 * v1 + 16.0 * v0) * h + (3.0 * a0 - 2.0 * a1) * h2) / (2.0 * h.powi(4));
    let c5 = (12.0 * d - 6.0 * (v1 + v0) * h + (a1 - a0) * h2) / (2.0 * h.powi(5));
    let t = tau;
    let p = c0 + c1 * t + c2 * t * t + c3 * t.powi(3) + c4 * t.powi(4) + c5 * t.powi(5);
    let v = c1 + 2.0 * c2 * t + 3.0 * c3 * t * t + 4.0 * c4 * t.powi(3) + 5.0 * c5 * t.powi(4);
    let a = 2.0 * c2 + 6.0 * c3 * t + 12.0 * c4 * t * t + 20.0 * c5 * t.powi(3);
    (p, v, a)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dense_knots_with_accelerations_reproduce_a_sine_and_its_derivatives() {
        // q = sin(πt) sampled at knots every 0.1 s (value, velocity, acceleration):
        // the quintic Hermite between them is exact to O(h⁶)
        let w = std::f64::consts::PI;
        let knots: Vec<Knot> = (1..=200)
            .map(|k| {
                let t = k as f64 * 0.1;
                Knot {
                    time_s: t,
                    position: Vector3::repeat((w * t).sin()),
                    velocity: Vector3::repeat(w * (w * t).cos()),
                    acceleration: Vector3::repeat(-w * w * (w * t).sin()),
                }
            })
            .collect();
        let mut tr = Trajectory::from_points(&knots).unwrap();
        tr.activate(&Vector3::zeros());
        for k in 0..2000 {
            let t = 0.1137 + k as f64 * 0.01; // after the first knot (the start knot is the state at rest)
            if t >= 20.0 {
                break;
            }
            let r = tr.sample(t);
            assert!((r.position[0] - (w * t).sin()).abs() < 1e-7, "t {t}");
            assert!((r.velocity[1] - w * (w * t).cos()).abs() < 1e-5, "t {t}");
            assert!((r.acceleration[2] + w * w * (w * t).sin()).abs() < 1e-3, "t {t}");
        }
        // every knot is hit exactly, with its velocity and acceleration
        let r = tr.sample(7.0);
        assert!((r.position[0] - (7.0 * w).sin()).abs() < 1e-12);
        assert!((r.acceleration[0] + w * w * (7.0 * w).sin()).abs() < 1e-9);
        assert_eq!(
            Trajectory::from_points(&vec![knots[0]; MAX_POINTS + 1]).unwrap_err(),
            TrajectoryError::TooManyPoints(MAX_POINTS + 1)
        );
    }
}
