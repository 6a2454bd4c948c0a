//! Rigid-body dynamics D(q) q̈ + C(q, q̇) q̇ + G(q) = τ of the RPP arm (paper eqs. 4–9 with
//! the Lagrangian L = K − U; eq. 4 prints K + U).
//!
//! With r = d3 + c3 (see [`Dynamics`]):
//! * D = diag(J0 + μ r², m_lift, m_rad)
//! * C = [[μ r ḋ3, 0, μ r θ̇1], [0, 0, 0], [−μ r θ̇1, 0, 0]] (Christoffel form), so
//!   C q̇ = (2 μ r ḋ3 θ̇1, 0, −μ r θ̇1²) and Ḋ − 2C is skew-symmetric
//! * G = (0, m_lift g, 0)
//!
//! Units: τ1 in N·m, f2 and f3 in N.

use nalgebra::{Matrix3, Vector3};

pub use super::params::Dynamics;

impl Dynamics {
    /// Radius of the swinging mass r = d3 + c3 (m).
    #[inline]
    pub fn radius(&self, q: &Vector3<f64>) -> f64 {
        q[2] + self.c3
    }

    /// Inertia matrix D(q) (diagonal for this arm).
    #[inline]
    pub fn mass_matrix(&self, q: &Vector3<f64>) -> Matrix3<f64> {
        let d = self.mass_diagonal(q);
        Matrix3::from_diagonal(&d)
    }

    /// Diagonal of D(q): (J0 + μ r², m_lift, m_rad).
    #[inline]
    pub fn mass_diagonal(&self, q: &Vector3<f64>) -> Vector3<f64> {
        let r = self.radius(q);
        Vector3::new(self.j0 + self.mu * r * r, self.m_lift, self.m_rad)
    }

    /// Coriolis/centrifugal matrix C(q, q̇) in Christoffel form.
    #[inline]
    pub fn coriolis_matrix(&self, q: &Vector3<f64>, qd: &Vector3<f64>) -> Matrix3<f64> {
        let mr = self.mu * self.radius(q);
        Matrix3::new(
            mr * qd[2],
            0.0,
            mr * qd[0], //
            0.0,
            0.0,
            0.0, //
            -mr * qd[0],
            0.0,
            0.0,
        )
    }

    /// C(q, q̇) q̇ = (2 μ r ḋ3 θ̇1, 0, −μ r θ̇1²).
    #[inline]
    pub fn coriolis_vector(&self, q: &Vector3<f64>, qd: &Vector3<f64>) -> Vector3<f64> {
        let mr = self.mu * self.radius(q);
        Vector3::new(2.0 * mr * qd[2] * qd[0], 0.0, -mr * qd[0] * qd[0])
    }

    /// Gravity vector G(q) = (0, m_lift g, 0).
    #[inline]
    pub fn gravity(&self, _q: &Vector3<f64>) -> Vector3<f64> {
        Vector3::new(0.0, self.m_lift * self.g, 0.0)
    }

    /// Inverse dynamics τ = D(q) q̈ + C(q, q̇) q̇ + G(q) + τ_f(q̇) (τ_f: [`Self::friction`]).
    #[inline]
    pub fn inverse(&self, q: &Vector3<f64>, qd: &Vector3<f64>, qdd: &Vector3<f64>) -> Vector3<f64> {
        self.mass_diagonal(q).component_mul(qdd)
            + self.coriolis_vector(q, qd)
            + self.gravity(q)
            + self.friction.force(qd)
    }

    /// Forward dynamics q̈ = D(q)⁻¹ (τ − C(q, q̇) q̇ − G(q) − τ_f(q̇)); D is diagonal and
    /// positive, so componentwise (with τ' = τ − τ_f): θ̈1 = (τ'1 − 2 μ r ḋ3 θ̇1) / (J0 + μ r²),
    /// d̈2 = f'2 / m_lift − g, d̈3 = (f'3 + μ r θ̇1²) / m_rad.
    #[inline]
    pub fn forward(&self, q: &Vector3<f64>, qd: &Vector3<f64>, tau: &Vector3<f64>) -> Vector3<f64> {
        let tau = &(tau - self.friction.force(qd));
        let r = q[2] + self.c3;
        let mr = self.mu * r;
        Vector3::new(
            (tau[0] - 2.0 * mr * qd[2] * qd[0]) / (self.j0 + mr * r),
            (tau[1] - self.m_lift * self.g) / self.m_lift,
            (tau[2] + mr * qd[0] * qd[0]) / self.m_rad,
        )
    }

    /// Kinetic energy K = ½ q̇ᵀ D(q) q̇ (J).
    pub fn kinetic_energy(&self, q: &Vector3<f64>, qd: &Vector3<f64>) -> f64 {
        0.5 * qd.dot(&self.mass_diagonal(q).component_mul(qd))
    }

    /// Potential energy U = m_lift g d2 (J, zero at d2 = 0).
    pub fn potential_energy(&self, q: &Vector3<f64>) -> f64 {
        self.m_lift * self.g * q[1]
    }

    /// Ḋ(q, q̇) = diag(2 μ r ḋ3, 0, 0).
    pub fn mass_matrix_derivative(&self, q: &Vector3<f64>, qd: &Vector3<f64>) -> Matrix3<f64> {
        let mut m = Matrix3::zeros();
        m[(0, 0)] = 2.0 * self.mu * self.radius(q) * qd[2];
        m
    }
}
