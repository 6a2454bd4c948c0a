//! Tuning set-ups: the paper's (one command reproduces it) and the project's default.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::objective::{Aggregate, ObjectiveConfig, Stage, StageFixed};
use super::pso::{Inertia, PsoConfig};
use crate::control::SchedulerConfig;
use crate::control::ThetaBounds;
use crate::model::Dynamics;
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
            _ => &[kp, kp, kd, kd],
        };
        Self::groups(groups)
    }

    /// One (lower, upper) range per group of three variables (one per joint).
    pub fn groups(groups: &[(f64, f64)]) -> Self {
        let lower = groups.iter().flat_map(|g| [g.0; 3]).collect();
        let upper = groups.iter().flat_map(|g| [g.1; 3]).collect();
        Self { lower, upper }
    }

    /// Per-joint ranges: one ([lo; 3], [hi; 3]) per group of three.
    pub fn per_joint(groups: &[([f64; 3], [f64; 3])]) -> Self {
        Self {
            lower: groups.iter().flat_map(|g| g.0).collect(),
            upper: groups.iter().flat_map(|g| g.1).collect(),
        }
    }

    /// Append a range for `n` more variables.
    pub fn then(mut self, n: usize, lo: f64, hi: f64) -> Self {
        self.lower.extend(std::iter::repeat_n(lo, n));
        self.upper.extend(std::iter::repeat_n(hi, n));
        self
    }
}

/// A θ box stated relative to the controller's model (resolved by
/// [`ThetaBounds::around`]): J_a, h and the masses within ±`rel`, the masses' upper bounds
/// raised by `payload_kg`, the constant efforts within ±`bias` (N·m, N, N).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ThetaBox {
    pub rel: f64,
    pub payload_kg: f64,
    pub bias: [f64; 3],
}

impl ThetaBox {
    pub fn resolve(&self, model: &Dynamics) -> ThetaBounds {
        ThetaBounds::around(model, self.rel, self.payload_kg, Vector3::from(self.bias))
    }
}

/// Search spaces and fixed parts of the four modes for a wrong model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModeSettings {
    /// `fuzzy_pid`: fuzzy-PD parts as for fuzzy PD but wider (the integral's overshoot area
    /// shrinks with fast PD), K_I, and the integral limits (rad·s, m·s).
    pub fuzzy_pid_bounds: Bounds,
    /// `robust`: fuzzy-PD parts, Λ, φ, η.
    pub robust_bounds: Bounds,
    /// `adaptive`: Λ, K_D, log10 Γ.
    pub adaptive_bounds: Bounds,
    /// `fuzzy_direct`: gains in effort units, per joint (scaled to the actuator limits).
    pub fuzzy_direct_bounds: Bounds,
    /// The stages of these modes add the two mismatch experiments to the objective's
    /// scenarios (an unknown 5 kg payload; a constant disturbance of (5 N·m, 20 N, 10 N) from
    /// 1 s, both on the first scenario) and count the error left at T with this weight
    /// ([`ObjectiveConfig::terminal_weight`], 1/s); 0 = the objective as it is for PD.
    pub terminal_weight: f64,
    pub mismatch_scenarios: bool,
    /// The model-error box the robust term is sized from.
    pub robust_theta_box: ThetaBox,
    /// The adaptive mode's projection box.
    pub adaptive_theta_box: ThetaBox,
}

impl Default for ModeSettings {
    /// * fuzzy_pid: K_P parts in [1, 1200] 1/s², K_D parts in [1, 80] 1/s, K_I in
    ///   [0, 20000] 1/s³, integral limits in [1e-3, 2e-2] rad·s, m·s (a limit z_max lets the
    ///   integral supply D̂_ii K_I,i z_max of effort: the lower end holds a 5 kg payload on d2,
    ///   49 N, for K_I ≥ 9800 1/s³ with the physical m_lift = 5 kg);
    /// * robust: the same PD ranges, Λ in [1, 60] 1/s, φ in [1e-3, 0.2] (rad/s, m/s),
    ///   η in [0, 5]; θ box ±30 %, +6 kg, biases ±(10 N·m, 30 N, 20 N);
    /// * adaptive: Λ in [1, 40] 1/s, K_D in [1, 600], log10 Γ in [−2, 4]; projection box
    ///   ±50 %, +10 kg, biases ±(20 N·m, 50 N, 30 N);
    /// * objective: the preset's plus the 5 kg payload and the (5, 20, 10) disturbance, and
    ///   1000 × Σ |e(T)| (a residual of 1e-4 costs as much as 0.1 of IAE);
    /// * fuzzy_direct: K_P parts up to (400 N·m/rad, 3000 N/m, 1500 N/m), K_D parts up to
    ///   (80 N·m·s/rad, 400 N·s/m, 200 N·s/m).
    fn default() -> Self {
        let (p, d) = ((1.0, 1200.0), (1.0, 80.0));
        Self {
            fuzzy_pid_bounds: Bounds::groups(&[p, p, d, d, (0.0, 20000.0), (1e-3, 2e-2)]),
            robust_bounds: Bounds::groups(&[p, p, d, d, (1.0, 60.0), (1e-3, 0.2), (0.0, 5.0)]),
            adaptive_bounds: Bounds::groups(&[(1.0, 40.0), (1.0, 600.0)]).then(8, -2.0, 4.0),
            fuzzy_direct_bounds: Bounds::per_joint(&[
                ([1.0; 3], [400.0, 3000.0, 1500.0]),
                ([1.0; 3], [400.0, 3000.0, 1500.0]),
                ([1.0; 3], [80.0, 400.0, 200.0]),
                ([1.0; 3], [80.0, 400.0, 200.0]),
            ]),
            terminal_weight: 1000.0,
            mismatch_scenarios: true,
            robust_theta_box: ThetaBox {
                rel: 0.3,
                payload_kg: 6.0,
                bias: [10.0, 30.0, 20.0],
            },
            adaptive_theta_box: ThetaBox {
                rel: 0.5,
                payload_kg: 10.0,
                bias: [20.0, 50.0, 30.0],
            },
        }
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
    /// The stages of the modes for a wrong model.
    pub modes: ModeSettings,
}

impl TuneSettings {
    /// The paper's set-up: `paper` model (eqs. 7–9), Table 4's step (T = 5 s, dt = 1 ms),
    /// OF = ∫(|e_θ1| \[deg\] + |e_d2| + |e_d3|) dt, no actuator limits, PSO with NP = 10,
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
            modes: ModeSettings {
                terminal_weight: 0.0,
                mismatch_scenarios: false,
                ..ModeSettings::default()
            },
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
                terminal_weight: 0.0,
                scenarios: ObjectiveConfig::robust_scenarios(&base, m3_kg),
            },
            pso,
            pd_bounds: Bounds::uniform(Stage::Pd, (1.0, 150.0), (1.0, 40.0)),
            fuzzy_bounds: Bounds::uniform(Stage::FuzzyPd, (1.0, 150.0), (1.0, 40.0)),
            modes: ModeSettings::default(),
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
            Stage::FuzzyPid => &self.modes.fuzzy_pid_bounds,
            Stage::Robust => &self.modes.robust_bounds,
            Stage::Adaptive => &self.modes.adaptive_bounds,
            Stage::FuzzyDirect => &self.modes.fuzzy_direct_bounds,
        }
    }

    /// The objective of `stage`: the settings' objective, and for the modes for a wrong
    /// model the extras of [`ModeSettings`].
    pub fn objective_for(&self, stage: Stage) -> ObjectiveConfig {
        let mut o = self.objective.clone();
        if matches!(stage, Stage::Pd | Stage::FuzzyPd) {
            return o;
        }
        o.terminal_weight = self.modes.terminal_weight;
        if self.modes.mismatch_scenarios {
            if let Some(base) = o.scenarios.first().cloned() {
                let mut p = base.clone();
                p.name = format!("{}_payload5kg", base.name);
                p.plant_payload_kg = 5.0;
                let mut d = base.clone();
                d.name = format!("{}_disturbance", base.name);
                d.disturbance = [5.0, 20.0, 10.0];
                d.disturbance_start_s = 1.0;
                o.scenarios.push(p);
                o.scenarios.push(d);
            }
        }
        o
    }

    /// The θ boxes resolved against the controller's model.
    pub fn stage_fixed(&self, model: &Dynamics) -> StageFixed {
        StageFixed {
            robust_bounds: self.modes.robust_theta_box.resolve(model),
            adaptive_bounds: self.modes.adaptive_theta_box.resolve(model),
        }
    }

    /// The modes the preset tunes: `paper` PD and fuzzy PD, `default` every mode.
    pub fn default_stages(&self) -> Vec<Stage> {
        if self.preset == "paper" {
            vec![Stage::Pd, Stage::FuzzyPd]
        } else {
            Stage::ALL.to_vec()
        }
    }
}
