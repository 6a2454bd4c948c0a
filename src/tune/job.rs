//! One tuning stage from settings to gains: builds the problem, runs the solver, and
//! re-evaluates the winner. Pure (no I/O); observers do the reporting.

use serde::Serialize;

use super::objective::{Stage, TuneProblem};
use super::presets::TuneSettings;
use super::pso::{minimize, Observer, PsoError, PsoResult};
use crate::control::{ControllerConfig, Gains, PdGains};
use crate::model::ModelParams;
use crate::sim::EpisodeMetrics;
use nalgebra::Vector3;

/// The outcome of one stage.
#[derive(Clone, Debug, Serialize)]
pub struct StageResult {
    pub stage: Stage,
    pub gains: Gains,
    pub cost: f64,
    /// Metrics of the winner in each scenario of the objective.
    pub metrics: Vec<EpisodeMetrics>,
    pub pso: PsoResult,
}

/// The tuning problem of `stage` under `settings` for the arm `params`.
pub fn build_problem(settings: &TuneSettings, params: &ModelParams, stage: Stage) -> TuneProblem {
    let b = settings.bounds(stage);
    let placeholder = Gains::Pd(PdGains {
        kp: Vector3::repeat(1.0),
        kd: Vector3::repeat(1.0),
    });
    TuneProblem {
        stage,
        fixed: settings.stage_fixed(&params.dynamics()),
        lower: b.lower.clone(),
        upper: b.upper.clone(),
        base: ControllerConfig {
            model: params.dynamics(),
            gains: placeholder,
            scheduler: settings.scheduler,
            effort_limit: None,
        },
        plant_nominal: params.dynamics(),
        limits: params.limits(),
        substeps_override: None,
        names: params.joint_names(),
        objective: settings.objective_for(stage),
    }
}

/// Run one stage.
pub fn run_stage<O: Observer>(
    settings: &TuneSettings,
    params: &ModelParams,
    stage: Stage,
    observer: &mut O,
) -> Result<StageResult, PsoError> {
    let problem = build_problem(settings, params, stage);
    let pso = minimize(&problem, &settings.pso, observer)?;
    let (cost, metrics) = problem.evaluate(&pso.best_x);
    Ok(StageResult {
        stage,
        gains: stage.decode(&pso.best_x, &problem.fixed),
        cost,
        metrics,
        pso,
    })
}
