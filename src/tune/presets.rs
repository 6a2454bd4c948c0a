//! Tuning set-ups: the paper's (one command reproduces it) and the project's default.

use serde::{Deserialize, Serialize};

use super::objective::{Aggregate, ObjectiveConfig, Stage};
use super::pso::{Inertia, PsoConfig};
use crate::control::SchedulerConfig;
use crate::sim::Scenario;

/// Per-variable bounds of the two stages.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Bounds {
    pub lower: Vec<f64>,
    pub upper: Vec<f64>,
}

impl Bounds {
    /// Equal bounds for every gain of a kind: P-type gains in [kp_lo, kp_hi], D-type in
    /// [kd_lo, kd_hi] (for fuzzy PD: K_P^b and K_P^r share the P range, K_D^b and K_D^r the D range).
    pub fn uniform(stage: Stage, kp: (f64, f64), kd: (f64, f64)) -> Self {
        let groups: &[(f64, f64)] = match stage {
            Stage::Pd => &[kp, kd],
            Stage::FuzzyPd => &[kp, kp, kd, kd],
        };
        let lower = groups.iter().flat_map(|g| [g.0; 3]).collect();
        let upper = groups.iter().flat_map(|g| [g.1; 3]).collect();
        Self { lower, upper }
    }
}

/// Everything a tuning run depends on (written into reports and gain-file provenance).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TuneSettings {
    pub preset: String,
    /// Parameter set of the controller's model and the nominal plant (preset or file).
    pub model: String,
    pub scheduler: SchedulerConfig,
    pub objective: ObjectiveConfig,
    pub pso: PsoConfig,
    pub pd_bounds: Bounds,
    pub fuzzy_bounds: Bounds,
}

impl TuneSettings {
    /// The paper's set-up: `paper` model (eqs. 7–9), Table 4's step (T = 5 s, dt = 1 ms),
    /// OF = ∫(|e_θ1| [deg] + |e_d2| + |e_d3|) dt, no actuator limits, PSO with NP = 10,
    /// MI = 100, C1 = C2 = 2, w = 1 and positions clamped to the bounds. The paper gives no
    /// bounds; Table 5's values sit on 50 (P) and 10–12 (D), so P gains get [1, 50] and D
    /// gains [1, 15], the same range for PD and for each part of fuzzy PD.
    pub fn paper(seed: u64) -> Self {
        Self {
            preset: "paper".into(),
            model: "paper".into(),
            scheduler: SchedulerConfig::default(),
            objective: ObjectiveConfig::paper(),
            pso: PsoConfig::paper(seed),
            pd_bounds: Bounds::uniform(Stage::Pd, (1.0, 50.0), (1.0, 15.0)),
            fuzzy_bounds: Bounds::uniform(Stage::FuzzyPd, (1.0, 50.0), (1.0, 15.0)),
        }
    }

    /// The project's default: the `physical` model, actuator limits on, robust over
    /// nominal / +20 % m3 payload / ±20 % masses (mean cost), IAE in SI units plus a small
    /// effort weight (0.05 per unit of RMS effort / limit), SPSO-2011 constants with 20
    /// particles × 100 iterations; P gains in [1, 150], D gains in [1, 40].
    pub fn default_robust(seed: u64, m3_kg: f64) -> Self {
        let base = Scenario::table4();
        let mut pso = PsoConfig::spso2011(seed);
        pso.particles = 20;
        pso.max_iterations = 100;
        Self {
            preset: "default".into(),
            model: "physical".into(),
            scheduler: SchedulerConfig::default(),
            objective: ObjectiveConfig {
                joint_weights: [1.0; 3],
                theta1_in_degrees: false,
                effort_weight: 0.05,
                saturate: true,
                aggregate: Aggregate::Mean,
                scenarios: ObjectiveConfig::robust_scenarios(&base, m3_kg),
            },
            pso,
            pd_bounds: Bounds::uniform(Stage::Pd, (1.0, 150.0), (1.0, 40.0)),
            fuzzy_bounds: Bounds::uniform(Stage::FuzzyPd, (1.0, 150.0), (1.0, 40.0)),
        }
    }

    /// A decreasing-inertia alternative (w from 0.9 to 0.4, C1 = C2 = 2) on the same problem.
    pub fn with_decreasing_inertia(mut self) -> Self {
        self.pso.inertia = Inertia::LinearDecreasing { start: 0.9, end: 0.4 };
        self.pso.c1 = 2.0;
        self.pso.c2 = 2.0;
        self
    }

    pub fn bounds(&self, stage: Stage) -> &Bounds {
        match stage {
            Stage::Pd => &self.pd_bounds,
            Stage::FuzzyPd => &self.fuzzy_bounds,
        }
    }
}
