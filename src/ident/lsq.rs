//! Linear least squares Y θ = τ over many 3-row samples, with lower bounds θ_k ≥ 0 on the
//! physical entries (masses, inertias, friction), weighted per joint.
//!
//! The rows are not stored: per joint j the normal equations A_j = Σ Y_jᵀ Y_j, b_j = Σ Y_jᵀ τ_j
//! and c_j = Σ τ_j² are accumulated ([`NormalEquations::add`]), so residual sums of squares
//! are r_jᵀ r_j = θᵀ A_j θ − 2 b_jᵀ θ + c_j. The fit is two-pass: ordinary least squares gives
//! each joint's residual variance σ_j², then the weighted problem (weights 1/σ_j², so the
//! N·m of θ1 and the N of d2, d3 count by their noise, not their units) is solved with the
//! bounds solved exactly (every set of entries held at their bound is tried; the best feasible
//! optimum is the convex problem's).
//!
//! Reported: θ̂; standard errors from the inverse weighted normal matrix (free entries, times
//! the residual scale and the `correlation` factor for filtered, hence correlated, rows);
//! the condition number of the column-scaled regressor √(λ_max/λ_min) of S A S,
//! S = diag(A)^−½; per joint the residual RMS and R² = 1 − SS_res/SS_tot.

use nalgebra::{DMatrix, DVector, SymmetricEigen};

use super::IdentError;

/// Accumulated normal equations of a 3-row-per-sample regression with `p` parameters.
#[derive(Clone, Debug)]
pub struct NormalEquations {
    pub p: usize,
    a: [DMatrix<f64>; 3],
    b: [DVector<f64>; 3],
    c: [f64; 3],
    sum_tau: [f64; 3],
    pub samples: usize,
}

/// The outcome of [`NormalEquations::solve`].
#[derive(Clone, Debug, PartialEq)]
pub struct Fit {
    pub theta: Vec<f64>,
    /// Standard errors (0 for an entry held at its bound).
    pub std_err: Vec<f64>,
    /// Entries the bounds hold at 0.
    pub at_bound: Vec<bool>,
    /// Condition number of the column-scaled (weighted) regressor.
    pub condition: f64,
    /// Parameters in the least excited direction (largest components of the eigenvector of
    /// the smallest eigenvalue), for messages.
    pub weakest: Vec<usize>,
    /// Per joint: residual RMS (N·m, N, N), R², and the residual std used as the weight.
    pub rms: [f64; 3],
    pub r2: [f64; 3],
    pub sigma: [f64; 3],
    pub samples: usize,
}

impl NormalEquations {
    pub fn new(p: usize) -> Self {
        Self {
            p,
            a: std::array::from_fn(|_| DMatrix::zeros(p, p)),
            b: std::array::from_fn(|_| DVector::zeros(p)),
            c: [0.0; 3],
            sum_tau: [0.0; 3],
            samples: 0,
        }
    }

    /// One sample: rows `y[j]` (length p) and efforts `tau[j]`.
    pub fn add(&mut self, y: &[[f64; 16]; 3], tau: &[f64; 3]) {
        let p = self.p;
        for j in 0..3 {
            let row = &y[j][..p];
            let a = &mut self.a[j];
            for r in 0..p {
                if row[r] == 0.0 {
                    continue;
                }
                for c in 0..p {
                    a[(r, c)] += row[r] * row[c];
                }
                self.b[j][r] += row[r] * tau[j];
            }
            self.c[j] += tau[j] * tau[j];
            self.sum_tau[j] += tau[j];
        }
        self.samples += 1;
    }

    /// Copy the unit-weight normal matrix Σ_j A_j into `m` (p × p).
    pub fn normal_matrix_into(&self, m: &mut DMatrix<f64>) {
        m.fill(0.0);
        for j in 0..3 {
            *m += &self.a[j];
        }
    }

    fn weighted(&self, w: &[f64; 3]) -> (DMatrix<f64>, DVector<f64>) {
        let mut a = DMatrix::zeros(self.p, self.p);
        let mut b = DVector::zeros(self.p);
        for (j, wj) in w.iter().enumerate() {
            a += &self.a[j] * *wj;
            b += &self.b[j] * *wj;
        }
        (a, b)
    }

    fn residual_ss(&self, j: usize, x: &DVector<f64>) -> f64 {
        ((x.transpose() * &self.a[j] * x)[(0, 0)] - 2.0 * self.b[j].dot(x) + self.c[j]).max(0.0)
    }

    /// Condition number of the column-scaled matrix with normal matrix `a`, and the entries of
    /// its weakest direction.
    pub fn condition(a: &DMatrix<f64>) -> (f64, Vec<usize>) {
        let p = a.nrows();
        let d: Vec<f64> = (0..p).map(|k| a[(k, k)]).collect();
        if let Some(k) = d.iter().position(|v| v.is_nan() || *v <= 0.0) {
            return (f64::INFINITY, vec![k]);
        }
        let s = DMatrix::from_fn(p, p, |r, c| a[(r, c)] / (d[r] * d[c]).sqrt());
        let e = SymmetricEigen::new(s);
        let (mut lo, mut hi) = (0, 0);
        for k in 0..p {
            if e.eigenvalues[k] < e.eigenvalues[lo] {
                lo = k;
            }
            if e.eigenvalues[k] > e.eigenvalues[hi] {
                hi = k;
            }
        }
        let cond = if e.eigenvalues[lo] > 0.0 {
            (e.eigenvalues[hi] / e.eigenvalues[lo]).sqrt()
        } else {
            f64::INFINITY
        };
        let v = e.eigenvectors.column(lo);
        let mut weak: Vec<usize> = (0..p).filter(|&k| v[k].abs() > 0.3).collect();
        weak.sort_by(|x, y| v[*y].abs().total_cmp(&v[*x].abs()));
        (cond, weak)
    }

    /// The bounded weighted fit (see the module doc). `nonneg[k]`: θ_k ≥ 0. Refuses when the
    /// column-scaled condition number exceeds `max_condition` (names of θ in `names`).
    pub fn solve(
        &self,
        nonneg: &[bool],
        max_condition: f64,
        correlation: f64,
        names: &[&str],
    ) -> Result<Fit, IdentError> {
        let p = self.p;
        if self.samples * 3 <= p {
            return Err(IdentError::TooLittleData(format!(
                "{} samples for {p} parameters",
                self.samples
            )));
        }
        let (a0, _) = self.weighted(&[1.0; 3]);
        let (cond0, weak0) = Self::condition(&a0);
        if cond0.is_nan() || cond0 > max_condition {
            return Err(IdentError::TooLittleExcitation {
                condition: cond0,
                limit: max_condition,
                weak: weak0.iter().map(|k| names[*k]).collect::<Vec<_>>().join(", "),
            });
        }
        // pass 1: ordinary least squares (bounded) for the per-joint noise levels
        let x1 = self.bounded(&[1.0; 3], nonneg)?;
        let n = self.samples as f64;
        let dof = (n - p as f64 / 3.0).max(1.0);
        let mut sigma = [0.0; 3];
        for (j, s) in sigma.iter_mut().enumerate() {
            *s = (self.residual_ss(j, &x1.0) / dof).sqrt();
        }
        // joints the model fits exactly (noise-free data) keep unit weight relative to the rest
        let top = sigma.iter().cloned().fold(0.0, f64::max);
        let w = if top > 0.0 {
            let floor = top * 1e-6;
            sigma.map(|s| 1.0 / (s.max(floor) * s.max(floor)))
        } else {
            [1.0; 3]
        };
        let (x, pinned) = self.bounded(&w, nonneg)?;
        let (aw, _) = self.weighted(&w);
        let (condition, weakest) = Self::condition(&aw);
        // standard errors of the free entries
        let free: Vec<usize> = (0..p).filter(|k| !pinned[*k]).collect();
        let mut std_err = vec![0.0; p];
        let wrss: f64 = (0..3).map(|j| w[j] * self.residual_ss(j, &x)).sum();
        let scale = wrss / (3.0 * n - free.len() as f64).max(1.0);
        let sub = DMatrix::from_fn(free.len(), free.len(), |r, c| aw[(free[r], free[c])]);
        if let Some(inv) = sub.try_inverse() {
            for (r, k) in free.iter().enumerate() {
                std_err[*k] = (inv[(r, r)] * scale).max(0.0).sqrt() * correlation;
            }
        }
        let mut rms = [0.0; 3];
        let mut r2 = [0.0; 3];
        for j in 0..3 {
            let ss = self.residual_ss(j, &x);
            rms[j] = (ss / n).sqrt();
            let tot = self.c[j] - self.sum_tau[j] * self.sum_tau[j] / n;
            r2[j] = if tot > 0.0 { 1.0 - ss / tot } else { f64::NAN };
        }
        Ok(Fit {
            theta: x.iter().copied().collect(),
            std_err,
            at_bound: pinned,
            condition,
            weakest,
            rms,
            r2,
            sigma,
            samples: self.samples,
        })
    }

    /// min ½ θᵀAθ − bᵀθ subject to θ_k ≥ 0 where `nonneg`, exactly: the optimum of this
    /// convex problem is the unconstrained optimum over the entries not held at 0 for some set
    /// S of held entries, so every S is tried (2^|bounded| ≤ 65 536 small solves) and the best
    /// feasible solution kept. Returns θ and which entries are held at 0.
    fn bounded(&self, w: &[f64; 3], nonneg: &[bool]) -> Result<(DVector<f64>, Vec<bool>), IdentError> {
        let p = self.p;
        let (a, b) = self.weighted(w);
        let bounded: Vec<usize> = (0..p).filter(|k| nonneg[*k]).collect();
        if bounded.len() > 16 {
            return Err(IdentError::BadSamples(format!(
                "{} bounded parameters (at most 16)",
                bounded.len()
            )));
        }
        let solve = |held: &[bool]| -> Option<DVector<f64>> {
            let free: Vec<usize> = (0..p).filter(|k| !held[*k]).collect();
            let mut z = DVector::zeros(p);
            if free.is_empty() {
                return Some(z);
            }
            let sub = DMatrix::from_fn(free.len(), free.len(), |r, c| a[(free[r], free[c])]);
            let rhs = DVector::from_fn(free.len(), |r, _| b[free[r]]);
            let sol = sub.cholesky()?.solve(&rhs);
            for (r, k) in free.iter().enumerate() {
                z[*k] = sol[r];
            }
            Some(z)
        };
        let objective = |x: &DVector<f64>| 0.5 * (x.transpose() * &a * x)[(0, 0)] - b.dot(x);
        let mut best: Option<(f64, DVector<f64>, Vec<bool>)> = None;
        for mask in 0u32..(1u32 << bounded.len()) {
            let mut held = vec![false; p];
            for (i, k) in bounded.iter().enumerate() {
                held[*k] = mask & (1 << i) != 0;
            }
            let Some(x) = solve(&held) else { continue };
            if bounded.iter().any(|k| !held[*k] && x[*k] < 0.0) {
                continue;
            }
            let f = objective(&x);
            if best.as_ref().is_none_or(|(bf, _, _)| f < *bf) {
                best = Some((f, x, held));
            }
            if mask == 0 {
                // the unconstrained optimum is feasible: it is the answer
                break;
            }
        }
        match best {
            Some((_, x, held)) => Ok((x, held)),
            None => Err(IdentError::TooLittleExcitation {
                condition: f64::INFINITY,
                limit: f64::INFINITY,
                weak: "a singular normal matrix".into(),
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rows(t: f64) -> [[f64; 16]; 3] {
        let mut y = [[0.0; 16]; 3];
        y[0][0] = t.sin();
        y[0][1] = 1.0;
        y[1][1] = t.cos();
        y[1][2] = t;
        y[2][0] = (2.0 * t).cos();
        y[2][2] = 1.0;
        y
    }

    /// 500 samples of τ = `rows` · `truth` (all three columns), regressed on the first `p`.
    fn exact(p: usize, truth: [f64; 3]) -> NormalEquations {
        let mut ne = NormalEquations::new(p);
        for k in 0..500 {
            let y = rows(k as f64 * 0.01);
            let tau = std::array::from_fn(|j| (0..3).map(|c| y[j][c] * truth[c]).sum());
            ne.add(&y, &tau);
        }
        ne
    }

    #[test]
    fn exact_data_gives_the_parameters_back_and_bounds_hold_what_goes_negative() {
        let truth = [1.5, -0.7, 2.0];
        let ne = exact(3, truth);
        let f = ne.solve(&[true, false, true], 1e6, 1.0, &["a", "b", "c"]).unwrap();
        for (k, t) in truth.iter().enumerate() {
            assert!((f.theta[k] - t).abs() < 1e-9, "{:?}", f.theta);
        }
        assert!(f.r2.iter().all(|r| (r - 1.0).abs() < 1e-9) && f.rms.iter().all(|r| *r < 1e-9));
        // a truth with c < 0 under c >= 0: c is held at 0 and the rest is the constrained optimum
        let truth = [1.5, -0.7, -0.4];
        let f = exact(3, truth)
            .solve(&[true, false, true], 1e6, 1.0, &["a", "b", "c"])
            .unwrap();
        assert_eq!(f.theta[2], 0.0);
        assert_eq!(f.at_bound, vec![false, false, true]);
        // KKT: the unbounded gradient is zero on the free entries (checked against the
        // unconstrained 2-parameter fit with c = 0)
        let f2 = exact(2, truth).solve(&[false, false], 1e6, 1.0, &["a", "b"]).unwrap();
        assert!((f.theta[0] - f2.theta[0]).abs() < 1e-9 && (f.theta[1] - f2.theta[1]).abs() < 1e-9);
    }

    #[test]
    fn a_column_never_excited_is_refused_by_name() {
        let mut ne = NormalEquations::new(3);
        for k in 0..100 {
            let mut y = rows(k as f64 * 0.01);
            for r in &mut y {
                r[2] = 0.0;
            }
            ne.add(&y, &[1.0, 2.0, 3.0]);
        }
        match ne.solve(&[false; 3], 1e4, 1.0, &["a", "b", "c"]) {
            Err(IdentError::TooLittleExcitation { weak, .. }) => assert_eq!(weak, "c"),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn standard_errors_match_the_scatter_of_repeated_noisy_fits() {
        use rand::{Rng, SeedableRng};
        use rand_distr::StandardNormal;
        let truth = [1.5, -0.7, 2.0];
        let mut fits = Vec::new();
        let mut se = 0.0;
        for seed in 0..200 {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let mut ne = NormalEquations::new(3);
            for k in 0..300 {
                let y = rows(k as f64 * 0.02);
                let tau = std::array::from_fn(|j| {
                    (0..3).map(|c| y[j][c] * truth[c]).sum::<f64>() + 0.1 * rng.sample::<f64, _>(StandardNormal)
                });
                ne.add(&y, &tau);
            }
            let f = ne.solve(&[false; 3], 1e6, 1.0, &["a", "b", "c"]).unwrap();
            se += f.std_err[0] / 200.0;
            fits.push(f.theta[0]);
        }
        let mean = fits.iter().sum::<f64>() / 200.0;
        let sd = (fits.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / 199.0).sqrt();
        assert!(
            (mean - truth[0]).abs() < 3.0 * sd / 200f64.sqrt() + 1e-12,
            "bias {}",
            mean - truth[0]
        );
        assert!((se / sd - 1.0).abs() < 0.2, "standard error {se} vs scatter {sd}");
    }
}
