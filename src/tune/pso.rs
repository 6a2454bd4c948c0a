//! Global-best particle swarm optimisation (PSO) over a box-bounded search space.
//!
//! The optimiser is *pure*: no I/O, no clocks, no threads other than rayon's pool,
//! which is used only to evaluate the swarm's costs in parallel.
//!
//! # Algorithm
//!
//! For particle `i`, variable `d` and update iteration `t = 1 ..= max_iterations`:
//!
//! ```text
//! v[i][d] ← w(t)·v[i][d] + c1·r1·(pbest[i][d] − x[i][d]) + c2·r2·(gbest[d] − x[i][d])
//! v[i][d] ← clamp(v[i][d], −vmax[d], +vmax[d])          (only if velocity_clamp_frac is set,
//!                                                        vmax[d] = frac·(upper[d] − lower[d]))
//! x[i][d] ← x[i][d] + v[i][d]
//! if x[i][d] < lower[d] { x[i][d] = lower[d]; v[i][d] = 0 }   ("absorbing wall")
//! if x[i][d] > upper[d] { x[i][d] = upper[d]; v[i][d] = 0 }
//! ```
//!
//! with `r1, r2 ~ U[0, 1)` drawn independently per particle *and* per variable.
//! Zeroing the velocity component that hit a bound (the "absorbing wall" / "Absorb-Z"
//! strategy) keeps a particle from repeatedly pushing against the wall with a
//! velocity that would otherwise only grow when `w ≥ 1` (as in the paper's preset).
//!
//! The update is *synchronous*: `gbest` is held fixed while all particles move, then the
//! whole swarm is evaluated, and only afterwards are `pbest` and `gbest` refreshed.
//!
//! * **Initialisation** (iteration 0): `x[i][d] = lower[d] + U[0,1)·(upper[d] − lower[d])`,
//!   `v[i][d] = (U[0,1) − ½)·(upper[d] − lower[d])`, i.e. uniform in `±(upper − lower)/2`
//!   (then clamped to `±vmax` if a velocity clamp is configured). The initial swarm is
//!   evaluated and recorded as history record 0; then `max_iterations` updates follow.
//! * **Inertia** `w(t)`: [`Inertia::Constant`] gives `w`; [`Inertia::LinearDecreasing`] gives
//!   `w(t) = start + (end − start)·(t − 1)/(T − 1)` for `T = max_iterations > 1`
//!   (first update uses `start`, last uses `end`; `start` if `T ≤ 1`).
//! * **Costs**: a non-finite cost (NaN, ±∞) is an infeasible point and is treated as `+∞`.
//! * **pbest / gbest**: `pbest[i]` is replaced when the new cost is strictly `<` the old one;
//!   `gbest` is the first particle, in index order, whose pbest cost is strictly `<` the
//!   current gbest cost (deterministic ties).
//!
//! # Determinism
//!
//! All random numbers come from a single [`ChaCha8Rng::seed_from_u64`]`(seed)` on the calling
//! thread, in a fixed order: at initialisation for each particle `i`, for each variable `d`:
//! the position draw then the velocity draw; at each update, for each particle `i`, for each
//! variable `d`: `r1` then `r2`. Only the cost evaluations run in parallel (rayon), and they
//! are collected in particle order, so results are bit-identical for any rayon thread count
//! (provided [`Problem::cost`] is itself deterministic).
//!
//! # Stopping
//!
//! After each iteration (including iteration 0) the run stops with
//! [`StopReason::TargetReached`] if `best_cost ≤ target_cost`; otherwise (update iterations
//! only) an iteration counts as *stalled* when the gbest improvement is small relative to the
//! previous best, `prev − new ≤ stall_tolerance·|prev|` (with `prev = new = +∞` stalled and
//! `prev = +∞ > new` not stalled), and the run stops with [`StopReason::Stalled`] after
//! `stall_iterations` consecutive stalled iterations. Otherwise it ends with
//! [`StopReason::MaxIterations`].

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// A cost function over a box-bounded search space (like argmin's `CostFunction`).
///
/// Implementations must be side-effect free: [`Problem::cost`] is called concurrently from
/// rayon worker threads, in no particular order.
pub trait Problem: Sync {
    /// Number of decision variables.
    fn dim(&self) -> usize;
    /// Lower bounds, length [`Problem::dim`].
    fn lower(&self) -> &[f64];
    /// Upper bounds, length [`Problem::dim`].
    fn upper(&self) -> &[f64];
    /// Cost of `x` (length [`Problem::dim`]). A non-finite cost means infeasible and is
    /// treated as `+∞`.
    fn cost(&self, x: &[f64]) -> f64;
}

/// Inertia weight schedule `w(t)`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub enum Inertia {
    /// `w(t) = w`.
    Constant(f64),
    /// `w(t) = start + (end − start)·(t − 1)/(T − 1)`, `t = 1..=T`, `T = max_iterations`.
    LinearDecreasing { start: f64, end: f64 },
}

impl Inertia {
    /// Inertia weight for update iteration `t` (1-based) of `total` updates.
    pub fn weight(&self, t: usize, total: usize) -> f64 {
        match *self {
            Inertia::Constant(w) => w,
            Inertia::LinearDecreasing { start, end } => {
                if total <= 1 {
                    start
                } else {
                    let frac = (t.saturating_sub(1)) as f64 / (total - 1) as f64;
                    start + (end - start) * frac
                }
            }
        }
    }
}

/// PSO settings. See the module documentation for the exact update rule.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct PsoConfig {
    /// Swarm size `NP` (≥ 1).
    pub particles: usize,
    /// Number of swarm updates `MI` after the initial evaluation (0 = evaluate only).
    pub max_iterations: usize,
    /// Inertia weight schedule.
    pub inertia: Inertia,
    /// Cognitive (personal-best) acceleration coefficient, finite and ≥ 0.
    pub c1: f64,
    /// Social (global-best) acceleration coefficient, finite and ≥ 0.
    pub c2: f64,
    /// Optional velocity clamp as a fraction of `(upper − lower)` per variable:
    /// `|v[d]| ≤ frac·(upper[d] − lower[d])`. Must be finite and > 0 when set.
    pub velocity_clamp_frac: Option<f64>,
    /// Seed of the single `ChaCha8Rng` stream.
    pub seed: u64,
    /// Stop when gbest improves by no more than `stall_tolerance` (relative) for
    /// `stall_iterations` consecutive iterations (`None` = off; `Some(0)` is invalid).
    pub stall_iterations: Option<usize>,
    /// Relative improvement tolerance for stall detection, finite and ≥ 0.
    pub stall_tolerance: f64,
    /// Stop when best cost ≤ target (`None` = off). Must be finite when set.
    pub target_cost: Option<f64>,
}

impl PsoConfig {
    /// The paper's settings (Mahmoodabadi & Ziaei 2019): `NP = 10`, `MI = 100`,
    /// `C1 = C2 = 2`, `w = 1`, positions clamped to the bounds (absorbing walls), no velocity
    /// clamp, no stall or target stopping.
    pub fn paper(seed: u64) -> Self {
        PsoConfig {
            particles: 10,
            max_iterations: 100,
            inertia: Inertia::Constant(1.0),
            c1: 2.0,
            c2: 2.0,
            velocity_clamp_frac: None,
            seed,
            stall_iterations: None,
            stall_tolerance: 0.0,
            target_cost: None,
        }
    }

    /// SPSO-2011 constants: `w = 1/(2 ln 2) ≈ 0.721`, `c1 = c2 = 0.5 + ln 2 ≈ 1.193`,
    /// velocity clamp `0.5·(upper − lower)` per variable, `NP = 20`, `MI = 100`.
    ///
    /// Only the constants are taken from SPSO-2011 (Clerc 2011); the topology is still the
    /// global best and the update is the classic per-dimension one described in the module
    /// documentation (not SPSO-2011's adaptive random topology / hypersphere sampling).
    /// The 0.5 velocity clamp matches the half-range spread of the initial velocities.
    pub fn spso2011(seed: u64) -> Self {
        let ln2 = std::f64::consts::LN_2;
        PsoConfig {
            particles: 20,
            max_iterations: 100,
            inertia: Inertia::Constant(1.0 / (2.0 * ln2)),
            c1: 0.5 + ln2,
            c2: 0.5 + ln2,
            velocity_clamp_frac: Some(0.5),
            seed,
            stall_iterations: None,
            stall_tolerance: 0.0,
            target_cost: None,
        }
    }

    /// Checks every field; the error names the offending field.
    pub fn validate(&self) -> Result<(), PsoError> {
        fn finite(field: &'static str, value: f64) -> Result<(), PsoError> {
            if value.is_finite() {
                Ok(())
            } else {
                Err(PsoError::InvalidConfig {
                    field,
                    reason: format!("must be finite, got {value}"),
                })
            }
        }
        fn non_negative(field: &'static str, value: f64) -> Result<(), PsoError> {
            finite(field, value)?;
            if value >= 0.0 {
                Ok(())
            } else {
                Err(PsoError::InvalidConfig {
                    field,
                    reason: format!("must be >= 0, got {value}"),
                })
            }
        }

        if self.particles == 0 {
            return Err(PsoError::InvalidConfig {
                field: "particles",
                reason: "must be >= 1, got 0".into(),
            });
        }
        match self.inertia {
            Inertia::Constant(w) => finite("inertia", w)?,
            Inertia::LinearDecreasing { start, end } => {
                finite("inertia.start", start)?;
                finite("inertia.end", end)?;
            }
        }
        non_negative("c1", self.c1)?;
        non_negative("c2", self.c2)?;
        if let Some(frac) = self.velocity_clamp_frac {
            finite("velocity_clamp_frac", frac)?;
            if frac <= 0.0 {
                return Err(PsoError::InvalidConfig {
                    field: "velocity_clamp_frac",
                    reason: format!("must be > 0, got {frac}"),
                });
            }
        }
        if self.stall_iterations == Some(0) {
            return Err(PsoError::InvalidConfig {
                field: "stall_iterations",
                reason: "must be >= 1 when set, got 0".into(),
            });
        }
        non_negative("stall_tolerance", self.stall_tolerance)?;
        if let Some(target) = self.target_cost {
            finite("target_cost", target)?;
        }
        Ok(())
    }
}

/// Bad configuration or bad problem bounds. Every message names the field / index.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum PsoError {
    /// A [`PsoConfig`] field is out of range.
    #[error("invalid PSO config: `{field}` {reason}")]
    InvalidConfig { field: &'static str, reason: String },
    /// The problem has no decision variables.
    #[error("invalid problem: `dim` must be >= 1, got 0")]
    ZeroDimension,
    /// `lower()` / `upper()` length differs from `dim()`.
    #[error("invalid problem: `{bound}` has length {got}, expected dim = {expected}")]
    BoundsLength {
        bound: &'static str,
        expected: usize,
        got: usize,
    },
    /// A bound is NaN or infinite.
    #[error("invalid problem: `{bound}[{index}]` must be finite, got {value}")]
    NonFiniteBound {
        bound: &'static str,
        index: usize,
        value: f64,
    },
    /// `lower[index] > upper[index]`.
    #[error("invalid problem: `lower[{index}]` = {lower} > `upper[{index}]` = {upper}")]
    InvertedBounds { index: usize, lower: f64, upper: f64 },
    /// `upper[index] − lower[index]` overflows to infinity.
    #[error("invalid problem: range `upper[{index}] - lower[{index}]` overflows")]
    RangeOverflow { index: usize },
}

/// One history entry: iteration 0 is the initial swarm, then one per update.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct IterationRecord {
    /// 0 = initial swarm, `t ≥ 1` = after the `t`-th update.
    pub iteration: usize,
    /// gbest cost after this iteration (`+∞` if nothing feasible yet).
    pub best_cost: f64,
    /// Mean of the current swarm's finite costs (`+∞` if none is finite).
    pub mean_cost: f64,
    /// Cumulative number of cost evaluations.
    pub evaluations: usize,
}

/// Why [`minimize`] stopped.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, Eq)]
pub enum StopReason {
    /// Ran all `max_iterations` updates.
    MaxIterations,
    /// `stall_iterations` consecutive iterations without sufficient relative improvement.
    Stalled,
    /// `best_cost ≤ target_cost`.
    TargetReached,
}

/// Outcome of [`minimize`].
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct PsoResult {
    /// Best position found (always inside the bounds).
    pub best_x: Vec<f64>,
    /// Its cost (`+∞` if no feasible point was found).
    pub best_cost: f64,
    /// One record per iteration, starting with iteration 0.
    pub history: Vec<IterationRecord>,
    /// Total cost evaluations (`particles × history.len()`).
    pub evaluations: usize,
    /// Why the run stopped.
    pub stop: StopReason,
}

/// Observer called after every iteration (including iteration 0) with the record and the
/// current gbest position. Progress bars, CSV writers etc. live outside this module.
pub trait Observer {
    fn observe(&mut self, record: &IterationRecord, best_x: &[f64]);
}

/// No-op observer.
impl Observer for () {
    fn observe(&mut self, _record: &IterationRecord, _best_x: &[f64]) {}
}

impl<O: Observer + ?Sized> Observer for &mut O {
    fn observe(&mut self, record: &IterationRecord, best_x: &[f64]) {
        (**self).observe(record, best_x)
    }
}

/// Adapter turning a closure `FnMut(&IterationRecord, &[f64])` into an [`Observer`].
pub struct FnObserver<F>(pub F);

impl<F: FnMut(&IterationRecord, &[f64])> Observer for FnObserver<F> {
    fn observe(&mut self, record: &IterationRecord, best_x: &[f64]) {
        (self.0)(record, best_x)
    }
}

/// Checks the problem's dimension and bounds.
pub fn validate_problem<P: Problem + ?Sized>(problem: &P) -> Result<(), PsoError> {
    let dim = problem.dim();
    if dim == 0 {
        return Err(PsoError::ZeroDimension);
    }
    let (lower, upper) = (problem.lower(), problem.upper());
    for (bound, b) in [("lower", lower), ("upper", upper)] {
        if b.len() != dim {
            return Err(PsoError::BoundsLength {
                bound,
                expected: dim,
                got: b.len(),
            });
        }
        if let Some((index, &value)) = b.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(PsoError::NonFiniteBound { bound, index, value });
        }
    }
    for (index, (&l, &u)) in lower.iter().zip(upper).enumerate() {
        if l > u {
            return Err(PsoError::InvertedBounds {
                index,
                lower: l,
                upper: u,
            });
        }
        if !(u - l).is_finite() {
            return Err(PsoError::RangeOverflow { index });
        }
    }
    Ok(())
}

/// Non-finite cost ⇒ infeasible ⇒ `+∞`.
#[inline]
fn sanitize(c: f64) -> f64 {
    if c.is_finite() {
        c
    } else {
        f64::INFINITY
    }
}

/// Evaluates all particles in parallel; `costs[i]` is the cost of particle `i`.
fn evaluate<P: Problem + ?Sized>(problem: &P, x: &[f64], dim: usize, costs: &mut Vec<f64>) {
    x.par_chunks(dim)
        .map(|xi| sanitize(problem.cost(xi)))
        .collect_into_vec(costs);
}

/// Mean of the finite costs, `+∞` if none.
fn mean_finite(costs: &[f64]) -> f64 {
    let (sum, n) = costs
        .iter()
        .filter(|c| c.is_finite())
        .fold((0.0, 0usize), |(s, n), &c| (s + c, n + 1));
    if n == 0 {
        f64::INFINITY
    } else {
        sum / n as f64
    }
}

/// Is the step `prev → new` of gbest a stalled iteration? (`prev − new ≤ tol·|prev|`)
fn is_stalled(prev: f64, new: f64, tol: f64) -> bool {
    if prev.is_infinite() {
        // +∞ → finite is an improvement; +∞ → +∞ is not.
        return new.is_infinite();
    }
    prev - new <= tol * prev.abs()
}

/// Minimises `problem` with global-best PSO; see the module documentation for the update
/// rule, determinism guarantees and stopping rules.
///
/// `observer` is called after every iteration, including the initial evaluation.
pub fn minimize<P: Problem + ?Sized, O: Observer + ?Sized>(
    problem: &P,
    config: &PsoConfig,
    observer: &mut O,
) -> Result<PsoResult, PsoError> {
    config.validate()?;
    validate_problem(problem)?;
    let total = config.max_iterations;
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed);

    // iteration 0: the initial swarm
    let mut swarm = Swarm::scatter(problem, config, &mut rng);
    swarm.evaluate(problem);
    swarm.init_bests();
    let mut history = Vec::with_capacity(total + 1);
    history.push(swarm.record(0, observer));

    let target_reached = |best: f64| config.target_cost.is_some_and(|t| best <= t);
    let mut stop = StopReason::MaxIterations;
    let mut stalled_for = 0usize;
    if target_reached(swarm.gbest_cost) {
        stop = StopReason::TargetReached;
    } else {
        for t in 1..=total {
            swarm.fly(config.inertia.weight(t, total), config.c1, config.c2, &mut rng);
            swarm.evaluate(problem);
            let prev_best = swarm.gbest_cost;
            swarm.update_bests();
            history.push(swarm.record(t, observer));

            // stopping
            if target_reached(swarm.gbest_cost) {
                stop = StopReason::TargetReached;
                break;
            }
            if let Some(limit) = config.stall_iterations {
                if is_stalled(prev_best, swarm.gbest_cost, config.stall_tolerance) {
                    stalled_for += 1;
                    if stalled_for >= limit {
                        stop = StopReason::Stalled;
                        break;
                    }
                } else {
                    stalled_for = 0;
                }
            }
        }
    }

    Ok(PsoResult {
        best_x: swarm.gbest_x,
        best_cost: swarm.gbest_cost,
        history,
        evaluations: swarm.evaluations,
        stop,
    })
}

/// The swarm between iterations: `n` particles of `dim` coordinates, row-major (particle `i`
/// is `[i·dim, (i+1)·dim)`), their velocities, last costs and personal bests, and the global
/// best. Every random number is drawn in [`Swarm::scatter`] and [`Swarm::fly`], sequentially
/// in particle-then-coordinate order (so a seed gives one run, bit for bit).
struct Swarm<'a> {
    dim: usize,
    lower: &'a [f64],
    upper: &'a [f64],
    /// Per-coordinate velocity bound `velocity_clamp_frac · (upper − lower)`.
    vmax: Option<Vec<f64>>,
    x: Vec<f64>,
    v: Vec<f64>,
    costs: Vec<f64>,
    evaluations: usize,
    pbest_x: Vec<f64>,
    pbest_cost: Vec<f64>,
    gbest_x: Vec<f64>,
    gbest_cost: f64,
}

impl<'a> Swarm<'a> {
    /// Uniform positions in the box and velocities uniform in ±range/2 (clamped to `vmax`).
    fn scatter<P: Problem + ?Sized>(problem: &'a P, config: &PsoConfig, rng: &mut ChaCha8Rng) -> Self {
        let dim = problem.dim();
        let (lower, upper) = (problem.lower(), problem.upper());
        let n = config.particles;
        let range: Vec<f64> = lower.iter().zip(upper).map(|(l, u)| u - l).collect();
        let vmax: Option<Vec<f64>> = config
            .velocity_clamp_frac
            .map(|f| range.iter().map(|r| f * r).collect());
        let mut x = vec![0.0; n * dim];
        let mut v = vec![0.0; n * dim];
        for i in 0..n {
            for d in 0..dim {
                let k = i * dim + d;
                let rx: f64 = rng.random();
                let rv: f64 = rng.random();
                x[k] = (lower[d] + rx * range[d]).clamp(lower[d], upper[d]);
                let mut vk = (rv - 0.5) * range[d];
                if let Some(vmax) = &vmax {
                    vk = vk.clamp(-vmax[d], vmax[d]);
                }
                v[k] = vk;
            }
        }
        Self {
            dim,
            lower,
            upper,
            vmax,
            x,
            v,
            costs: Vec::with_capacity(n),
            evaluations: 0,
            pbest_x: Vec::new(),
            pbest_cost: Vec::new(),
            gbest_x: Vec::new(),
            gbest_cost: f64::INFINITY,
        }
    }

    /// Every particle's cost (parallel, order-preserving).
    fn evaluate<P: Problem + ?Sized>(&mut self, problem: &P) {
        evaluate(problem, &self.x, self.dim, &mut self.costs);
        self.evaluations += self.costs.len();
    }

    /// After the first evaluation: the personal bests are the positions, the global best
    /// the first of the lowest cost.
    fn init_bests(&mut self) {
        self.pbest_x = self.x.clone();
        self.pbest_cost = self.costs.clone();
        let mut g = 0usize;
        for i in 1..self.pbest_cost.len() {
            if self.pbest_cost[i] < self.pbest_cost[g] {
                g = i;
            }
        }
        self.gbest_x = self.pbest_x[g * self.dim..(g + 1) * self.dim].to_vec();
        self.gbest_cost = self.pbest_cost[g];
    }

    /// One move: `v ← w·v + c1·r1·(pbest − x) + c2·r2·(gbest − x)` (clamped to `vmax`),
    /// `x ← x + v`; a coordinate leaving the box stops at its bound with zero velocity.
    fn fly(&mut self, w: f64, c1: f64, c2: f64, rng: &mut ChaCha8Rng) {
        let dim = self.dim;
        for k in 0..self.x.len() {
            let d = k % dim;
            let r1: f64 = rng.random();
            let r2: f64 = rng.random();
            let xk = self.x[k];
            let mut vk = w * self.v[k] + c1 * r1 * (self.pbest_x[k] - xk) + c2 * r2 * (self.gbest_x[d] - xk);
            if let Some(vmax) = &self.vmax {
                vk = vk.clamp(-vmax[d], vmax[d]);
            }
            let mut xn = xk + vk;
            if xn < self.lower[d] {
                xn = self.lower[d];
                vk = 0.0;
            } else if xn > self.upper[d] {
                xn = self.upper[d];
                vk = 0.0;
            }
            self.x[k] = xn;
            self.v[k] = vk;
        }
    }

    /// Personal and global bests from the last costs (strict `<`, in index order).
    fn update_bests(&mut self) {
        let dim = self.dim;
        let mut new_g = None;
        for i in 0..self.costs.len() {
            if self.costs[i] < self.pbest_cost[i] {
                self.pbest_cost[i] = self.costs[i];
                self.pbest_x[i * dim..(i + 1) * dim].copy_from_slice(&self.x[i * dim..(i + 1) * dim]);
            }
            if self.pbest_cost[i] < self.gbest_cost {
                self.gbest_cost = self.pbest_cost[i];
                new_g = Some(i);
            }
        }
        if let Some(i) = new_g {
            self.gbest_x.copy_from_slice(&self.pbest_x[i * dim..(i + 1) * dim]);
        }
    }

    /// Iteration `t`'s record, shown to the observer with the global best.
    fn record<O: Observer + ?Sized>(&self, t: usize, observer: &mut O) -> IterationRecord {
        let record = IterationRecord {
            iteration: t,
            best_cost: self.gbest_cost,
            mean_cost: mean_finite(&self.costs),
            evaluations: self.evaluations,
        };
        observer.observe(&record, &self.gbest_x);
        record
    }
}
