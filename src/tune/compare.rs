//! `rpp_tune compare`: every gain file through a matrix of scenarios (see
//! [`super::eval::compare_matrix`]), in parallel, deterministic (each episode is
//! independent and results are collected in input order). Pure apart from rayon's threads;
//! the binary writes the files and [`crate::report::compare_figures`] the PNGs.

use std::fmt::Write;
use std::path::PathBuf;

use rayon::prelude::*;
use serde_json::json;

use super::eval::{evaluate_gain_set, EstimateReport, EstimateSample, ScenarioSpec};
use crate::control::ControllerError;
use crate::gains::GainSet;
use crate::model::ModelParams;
use crate::sim::{EpisodeMetrics, Scenario, Trace};

/// The scenario whose d2 traces are kept for the figure (every mode on one plot).
pub const TRACE_SCENARIO: &str = "payload_5kg";
/// The scenario whose adaptive estimates are kept over time for the figure.
pub const ESTIMATE_SCENARIO: &str = "path_payload_5kg";
/// Estimates are kept every this many steps.
pub const ESTIMATE_EVERY: usize = 10;

/// One gain file's run in one scenario.
#[derive(Clone, Debug)]
pub struct Cell {
    pub label: String,
    pub mode: String,
    pub file: PathBuf,
    pub scenario: String,
    pub metrics: EpisodeMetrics,
    pub estimates: Option<EstimateReport>,
}

/// A scenario of the matrix.
#[derive(Clone, Debug)]
pub struct ScenarioEntry {
    pub name: String,
    pub description: String,
    pub spec: ScenarioSpec,
    pub scenario: Scenario,
}

/// The whole matrix.
#[derive(Clone, Debug)]
pub struct CompareResult {
    pub scenarios: Vec<ScenarioEntry>,
    /// Row-major: gain file by gain file, scenario by scenario.
    pub cells: Vec<Cell>,
    pub saturate: bool,
    /// (label, trace) in [`TRACE_SCENARIO`] for every gain file.
    pub traces: Vec<(String, Trace)>,
    /// (label, estimates over time, truth) in [`ESTIMATE_SCENARIO`] for adaptive gain files.
    pub estimate_histories: Vec<(String, Vec<EstimateSample>, Vec<f64>)>,
    pub joint_names: [String; 3],
}

/// The label of a gain file: its stem without `tuned_` (`tuned_adaptive.yaml` → `adaptive`).
pub fn label_of(file: &std::path::Path) -> String {
    let stem = file
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_default();
    stem.strip_prefix("tuned_").unwrap_or(&stem).to_string()
}

/// Run the matrix on `threads` worker threads.
pub fn run(
    params: &ModelParams,
    sets: &[(PathBuf, GainSet)],
    base: &Scenario,
    matrix: &[(String, ScenarioSpec)],
    saturate: bool,
    threads: usize,
) -> Result<CompareResult, anyhow::Error> {
    let jobs: Vec<(usize, usize)> = (0..sets.len())
        .flat_map(|g| (0..matrix.len()).map(move |s| (g, s)))
        .collect();
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads.max(1)).build()?;
    let outs: Vec<Result<CellOut, ControllerError>> = pool.install(|| {
        jobs.par_iter()
            .map(|&(g, k)| {
                let (file, set) = &sets[g];
                let (name, spec) = &matrix[k];
                run_cell(params, file, set, base, name, spec, saturate)
            })
            .collect()
    });
    let mut cells = Vec::new();
    let mut traces = Vec::new();
    let mut estimate_histories = Vec::new();
    for o in outs {
        let (cell, trace, est) = o?;
        if let Some(t) = trace {
            traces.push((cell.label.clone(), t));
        }
        if let Some((h, truth)) = est {
            estimate_histories.push((cell.label.clone(), h, truth));
        }
        cells.push(cell);
    }
    let scenarios = matrix
        .iter()
        .map(|(name, spec)| ScenarioEntry {
            name: name.clone(),
            description: spec.describe(base),
            spec: spec.clone(),
            scenario: spec.apply(base),
        })
        .collect();
    Ok(CompareResult {
        scenarios,
        cells,
        saturate,
        traces,
        estimate_histories,
        joint_names: params.joint_names(),
    })
}

/// One cell's result: the cell, the trace (of [`TRACE_SCENARIO`] only) and the estimate
/// history with the true parameters (of [`ESTIMATE_SCENARIO`], adaptive sets only).
type CellOut = (Cell, Option<Trace>, Option<(Vec<EstimateSample>, Vec<f64>)>);

/// Evaluate gain set `set` (from `file`) on scenario `name` (`spec` over `base`).
fn run_cell(
    params: &ModelParams,
    file: &std::path::Path,
    set: &GainSet,
    base: &Scenario,
    name: &str,
    spec: &ScenarioSpec,
    saturate: bool,
) -> Result<CellOut, ControllerError> {
    let keep_trace = name == TRACE_SCENARIO;
    let keep_est = name == ESTIMATE_SCENARIO;
    let mut trace = Trace::default();
    let ev = if keep_trace {
        evaluate_gain_set(params, set, base, spec, saturate, &mut trace, 0)?
    } else {
        let every = if keep_est { ESTIMATE_EVERY } else { 0 };
        evaluate_gain_set(params, set, base, spec, saturate, &mut (), every)?
    };
    let est = (keep_est && ev.estimates.is_some()).then(|| {
        let truth = ev.estimates.as_ref().map(|e| e.truth.clone()).unwrap_or_default();
        (ev.estimate_history.clone(), truth)
    });
    let cell = Cell {
        label: label_of(file),
        mode: set.gains.mode_name().to_string(),
        file: file.to_path_buf(),
        scenario: name.to_string(),
        metrics: ev.metrics,
        estimates: ev.estimates,
    };
    Ok((cell, keep_trace.then_some(trace), est))
}

fn triple(m: &EpisodeMetrics, f: impl Fn(&crate::sim::JointMetrics) -> String) -> String {
    m.joints.iter().map(f).collect::<Vec<_>>().join(" / ")
}

impl CompareResult {
    /// The cell of (label, scenario).
    pub fn cell(&self, label: &str, scenario: &str) -> Option<&Cell> {
        self.cells.iter().find(|c| c.label == label && c.scenario == scenario)
    }

    /// compare.json's content (no timings, no absolute paths beyond those given: two runs
    /// of the same command give the same bytes).
    pub fn to_json(&self, model: &str) -> serde_json::Value {
        json!({
            "model": model,
            "saturation": self.saturate,
            "joints": self.joint_names,
            "scenarios": self.scenarios.iter().map(|s| json!({
                "name": s.name,
                "description": s.description,
                "options": s.spec,
                "scenario": s.scenario,
            })).collect::<Vec<_>>(),
            "results": self.cells.iter().map(|c| json!({
                "label": c.label,
                "mode": c.mode,
                "gains_file": c.file.display().to_string(),
                "scenario": c.scenario,
                "iae_sum_si": c.metrics.iae_sum_si,
                "metrics": c.metrics,
                "estimates": c.estimates,
            })).collect::<Vec<_>>(),
        })
    }
}

/// compare.md: one row per gain file × scenario; per-joint values as θ1 / d2 / d3.
pub fn markdown(r: &CompareResult, model: &str) -> String {
    let mut m = String::new();
    let _ = writeln!(m, "# rpp_tune compare\n");
    let _ = writeln!(
        m,
        "Model `{model}` (the controller's; the plant adds each scenario's mismatch), saturation {}. \
Per-joint values are θ1 / d2 / d3 (rad or m; efforts N·m / N / N). IAE in SI (rad·s, m·s); settling: 2 % of \
the step, `—` = not settled by T.\n",
        if r.saturate { "on" } else { "off" }
    );
    let _ = writeln!(m, "## Scenarios\n\n| scenario | what |\n|---|---|");
    for s in &r.scenarios {
        let _ = writeln!(m, "| {} | {} |", s.name, s.description);
    }
    let _ = writeln!(
        m,
        "\n## Results\n\n| mode | scenario | Σ IAE | IAE | final error | settling 2 % (s) | overshoot (%) | peak effort | RMS effort |\n|---|---|---|---|---|---|---|---|---|"
    );
    for c in &r.cells {
        let x = &c.metrics;
        let _ = writeln!(
            m,
            "| {} | {} | {:.4}{} | {} | {} | {} | {} | {} | {} |",
            c.label,
            c.scenario,
            x.iae_sum_si,
            if x.diverged { " (diverged)" } else { "" },
            triple(x, |j| format!("{:.4}", j.iae)),
            triple(x, |j| format!("{:.1e}", j.final_error)),
            triple(x, |j| j
                .settling_time_s
                .map(|t| format!("{t:.3}"))
                .unwrap_or_else(|| "—".into())),
            triple(x, |j| format!("{:.1}", j.overshoot_pct)),
            triple(x, |j| format!("{:.1}", j.peak_effort)),
            triple(x, |j| format!("{:.1}", j.rms_effort)),
        );
    }
    let est: Vec<&Cell> = r.cells.iter().filter(|c| c.estimates.is_some()).collect();
    if !est.is_empty() {
        let _ = writeln!(
            m,
            "\n## Adaptive estimates at the end (payload as the estimates see it: θ̂ − θ_model, kg)\n\n| mode | scenario | μ̂ − μ | m̂_lift − m_lift | m̂_rad − m_rad | truth (μ / m_lift / m_rad) | error m_lift / m_rad (%) | b̂ (N·m, N, N) |\n|---|---|---|---|---|---|---|---|"
        );
        for c in est {
            let e = c.estimates.as_ref().expect("filtered");
            let (p, t) = (&e.payload_estimate_kg, &e.payload_truth_kg);
            let pct = |v: Option<f64>| v.map(|x| format!("{x:.2}")).unwrap_or_else(|| "—".into());
            let _ = writeln!(
                m,
                "| {} | {} | {:.3} | {:.3} | {:.3} | {:.2} / {:.2} / {:.2} | {} / {} | {:.2} / {:.2} / {:.2} |",
                c.label,
                c.scenario,
                p.mu,
                p.m_lift,
                p.m_rad,
                t.mu,
                t.m_lift,
                t.m_rad,
                pct(e.payload_error_pct.m_lift),
                pct(e.payload_error_pct.m_rad),
                e.estimate[5],
                e.estimate[6],
                e.estimate[7],
            );
        }
    }
    m
}
