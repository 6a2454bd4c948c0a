//! `rpp_tune`: offline PSO tuning of the controller gains (every mode), evaluation of gain
//! files under model errors, disturbances and noise, a scenario-matrix comparison, and the
//! report with the paper's figures. No bus.
//!
//! rpp_tune --preset paper --out out/paper          # reproduce the paper's set-up (PD, fuzzy PD)
//! rpp_tune --out out/tune                           # the project's robust default (every mode)
//! rpp_tune --controllers fuzzy_pid,adaptive         # only these modes
//! rpp_tune evaluate --gains FILE [--trace CSV] [--payload KG] [--mass-scale X]
//!          [--disturbance F1,F2,F3 --disturbance-start S] [--noise POS,VEL --noise-seed N] [--path]
//!          [--friction-viscous FV1,FV2,FV3] [--friction-coulomb FC1,FC2,FC3] [--plant-model M]
//! rpp_tune compare --out DIR [--gains A.yaml,B.yaml] [--threads N]   # scenario matrix
//! rpp_tune excite --out FILE [--fundamental HZ --harmonics H --duration S]  # excitation
//! rpp_tune identify --bag BAG | --trace CSV [--out model.yaml]          # identification

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::{Args, Parser, Subcommand, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use rpp_control::control::{Controller, ControllerConfig, Gains, MODE_NAMES};
use rpp_control::gains::GainSet;
use rpp_control::model::ModelParams;
use rpp_control::report;
use rpp_control::sim::{run_episode, EpisodeMetrics, Plant, Scenario, Trace};
use rpp_control::tune::eval::{compare_matrix, evaluate_gain_set_on, ScenarioSpec};
use rpp_control::tune::job::{run_stage, StageResult};
use rpp_control::tune::objective::{episode_cost, ObjectiveConfig, Stage};
use rpp_control::tune::presets::TuneSettings;
use rpp_control::tune::pso::{IterationRecord, Observer};
use serde_json::json;

#[derive(Parser)]
#[command(
    name = "rpp_tune",
    about = "PSO tuning of PD and fuzzy-PD gains for the RPP arm",
    args_conflicts_with_subcommands = true
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Cmd>,
    #[command(flatten)]
    tune: TuneArgs,
}

#[path = "rpp_tune/ident_cli.rs"]
mod ident_cli;

#[derive(Subcommand)]
enum Cmd {
    /// Write an excitation trajectory for identification (a finite Fourier series with a
    /// minimal regressor condition number, inside the limits).
    Excite(ident_cli::ExciteArgs),
    /// Identify the arm's dynamic parameters and friction from a bag (or a trace) and write
    /// a model file.
    Identify(ident_cli::IdentifyArgs),
    /// Run one closed-loop episode with a gain file and print its metrics as JSON.
    Evaluate(Box<EvalArgs>),
    /// Run every gain file through a matrix of scenarios; write compare.md, compare.json, PNGs.
    Compare(CompareArgs),
}

#[derive(Clone, Copy, ValueEnum)]
enum Preset {
    /// The paper's set-up (paper model, NP 10, MI 100, C1 = C2 = 2, w = 1, clamped).
    Paper,
    /// Physical model, actuator limits, robust over mass mismatch, SPSO-2011.
    Default,
}

#[derive(Clone, Copy, ValueEnum)]
enum InertiaArg {
    /// The preset's own inertia.
    Preset,
    /// Linearly decreasing 0.9 → 0.4 with C1 = C2 = 2.
    Decreasing,
}

#[derive(Args, Clone)]
struct Common {
    /// Tuning/evaluation set-up.
    #[arg(long, value_enum, default_value = "default")]
    preset: Preset,
    /// Parameter set of the model (preset name or YAML file); default: the preset's.
    #[arg(long)]
    model: Option<String>,
    /// Apply actuator limits (saturation) in the closed loop.
    #[arg(long, overrides_with = "no_saturate")]
    saturate: bool,
    /// Run without actuator limits.
    #[arg(long)]
    no_saturate: bool,
    /// Horizon T (s).
    #[arg(long)]
    duration: Option<f64>,
    /// Controller sample period (s).
    #[arg(long)]
    dt: Option<f64>,
    /// RK4 substeps per sample.
    #[arg(long)]
    substeps: Option<u32>,
}

#[derive(Args)]
struct TuneArgs {
    #[command(flatten)]
    common: Common,
    /// Output directory.
    #[arg(long, default_value = "out/tune")]
    out: PathBuf,
    /// PSO seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    #[arg(long)]
    particles: Option<usize>,
    #[arg(long)]
    iterations: Option<usize>,
    /// Inertia schedule.
    #[arg(long, value_enum, default_value = "preset")]
    inertia: InertiaArg,
    /// Tune robustly over nominal, +20 % m3 payload and ±20 % masses.
    #[arg(long)]
    robust: bool,
    /// Tune on the nominal scenario only.
    #[arg(long, conflicts_with = "robust")]
    nominal_only: bool,
    /// Weight of Σ RMS(u_i)/u_max,i in the objective.
    #[arg(long)]
    effort_weight: Option<f64>,
    /// Stop a stage after this many iterations without improvement.
    #[arg(long)]
    stall: Option<usize>,
    /// Worker threads for the swarm evaluation (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Skip the PNG figures.
    #[arg(long)]
    no_plots: bool,
    /// Modes to tune, comma separated (pd, fuzzy_pd, fuzzy_pid, robust, adaptive,
    /// fuzzy_direct); default: the preset's (paper: pd,fuzzy_pd; default: all six).
    #[arg(long, value_delimiter = ',', value_name = "LIST")]
    controllers: Vec<String>,
}

fn parse_floats<const N: usize>(text: &str, what: &str) -> Result<[f64; N], String> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    if parts.len() != N {
        return Err(format!(
            "needs {N} comma-separated numbers ({what}), got {}",
            parts.len()
        ));
    }
    let mut out = [0.0; N];
    for (i, p) in parts.iter().enumerate() {
        let v: f64 = p.parse().map_err(|_| format!("`{p}` is not a number"))?;
        if !v.is_finite() {
            return Err(format!("`{p}` is not finite"));
        }
        out[i] = v;
    }
    Ok(out)
}

fn parse_disturbance(text: &str) -> Result<[f64; 3], String> {
    parse_floats::<3>(text, "F1,F2,F3 in N·m, N, N")
}

fn parse_friction(text: &str) -> Result<[f64; 3], String> {
    let v = parse_floats::<3>(text, "three friction coefficients F1,F2,F3")?;
    match v.iter().position(|f| *f < 0.0) {
        Some(i) => Err(format!(
            "component {} = {} is negative (friction dissipates)",
            i + 1,
            v[i]
        )),
        None => Ok(v),
    }
}

fn parse_noise(text: &str) -> Result<[f64; 2], String> {
    let v = parse_floats::<2>(text, "POS_STD,VEL_STD")?;
    if v.iter().any(|x| *x < 0.0) {
        return Err("standard deviations must be >= 0".into());
    }
    Ok(v)
}

fn parse_finite(text: &str) -> Result<f64, String> {
    let v: f64 = text.trim().parse().map_err(|_| format!("`{text}` is not a number"))?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(format!("`{text}` is not finite"))
    }
}

/// The scenario options of `evaluate` (see [`ScenarioSpec`]).
#[derive(Args, Clone)]
struct ScenarioArgs {
    /// Plant payload the controller does not know (kg).
    #[arg(long, default_value_t = 0.0, value_parser = parse_finite, allow_hyphen_values = true)]
    payload: f64,
    /// Plant masses (and J0) scaled by X; the controller's model is unchanged.
    #[arg(long, value_name = "X", value_parser = parse_finite, allow_hyphen_values = true)]
    mass_scale: Option<f64>,
    /// Constant generalized force on the plant (N·m, N, N), from --disturbance-start on.
    #[arg(long, value_name = "F1,F2,F3", value_parser = parse_disturbance, allow_hyphen_values = true)]
    disturbance: Option<[f64; 3]>,
    /// When the disturbance starts (s, default 0).
    #[arg(long, value_name = "S", requires = "disturbance", value_parser = parse_finite, allow_hyphen_values = true)]
    disturbance_start: Option<f64>,
    /// White measurement noise: std on every position (rad, m) and every velocity (rad/s, m/s).
    #[arg(long, value_name = "POS_STD,VEL_STD", value_parser = parse_noise, allow_hyphen_values = true)]
    noise: Option<[f64; 2]>,
    /// Seed of the noise generator (default 0).
    #[arg(long, value_name = "N", requires = "noise", allow_hyphen_values = true)]
    noise_seed: Option<u64>,
    /// Follow the path (min-jerk moves back and forth between Table 4's start and target,
    /// then hold) instead of the Table 4 step.
    #[arg(long)]
    path: bool,
    /// The plant's viscous friction per joint (N·m·s/rad, N·s/m, N·s/m), unknown to the
    /// controller unless its model has it.
    #[arg(long, value_name = "FV1,FV2,FV3", value_parser = parse_friction)]
    friction_viscous: Option<[f64; 3]>,
    /// The plant's Coulomb friction per joint (N·m, N, N), smooth sign tanh(q̇/0.01).
    #[arg(long, value_name = "FC1,FC2,FC3", value_parser = parse_friction)]
    friction_coulomb: Option<[f64; 3]>,
}

impl ScenarioArgs {
    fn spec(&self) -> Result<ScenarioSpec> {
        let s = ScenarioSpec {
            payload_kg: self.payload,
            mass_scale: self.mass_scale.unwrap_or(1.0),
            disturbance: self.disturbance.unwrap_or([0.0; 3]),
            disturbance_start_s: self.disturbance_start.unwrap_or(0.0),
            noise_position_std: self.noise.map_or(0.0, |n| n[0]),
            noise_velocity_std: self.noise.map_or(0.0, |n| n[1]),
            noise_seed: self.noise_seed.unwrap_or(0),
            path: self.path,
            friction_viscous: self.friction_viscous.unwrap_or([0.0; 3]),
            friction_coulomb: self.friction_coulomb.unwrap_or([0.0; 3]),
        };
        s.validate().map_err(anyhow::Error::msg)?;
        Ok(s)
    }
}

#[derive(Args)]
struct CompareArgs {
    #[command(flatten)]
    common: Common,
    /// Output directory.
    #[arg(long, default_value = "out/compare")]
    out: PathBuf,
    /// Gain files, comma separated (default: every launch_scripts/config/tuned_*.yaml).
    #[arg(long, value_delimiter = ',', value_name = "LIST")]
    gains: Vec<PathBuf>,
    /// Worker threads for the episodes (default 1); results do not depend on it.
    #[arg(long)]
    threads: Option<usize>,
    /// Skip the PNG figures.
    #[arg(long)]
    no_plots: bool,
    /// Node name whose section of the gain files is read.
    #[arg(long, default_value = "/rpp_controller")]
    node: String,
}

#[derive(Args)]
struct EvalArgs {
    #[command(flatten)]
    common: Common,
    /// Gain file (ROS 2 parameter YAML as rpp_tune writes it).
    #[arg(long)]
    gains: PathBuf,
    /// Write every sample to this CSV file.
    #[arg(long)]
    trace: Option<PathBuf>,
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// The plant's nominal model (preset or file) before --payload, --mass-scale and
    /// friction; default: the controller's (--model).
    #[arg(long)]
    plant_model: Option<String>,
    /// Follow this trajectory (a trajectory_msgs/JointTrajectory as YAML, e.g. from
    /// `rpp_tune excite`) from Table 4's start instead of the step; the horizon covers it.
    #[arg(long, conflicts_with = "path")]
    reference: Option<PathBuf>,
    /// Node name whose section of the gain file is read.
    #[arg(long, default_value = "/rpp_controller")]
    node: String,
}

fn settings_for(common: &Common, seed: u64) -> Result<(TuneSettings, ModelParams)> {
    let mut s = match common.preset {
        Preset::Paper => TuneSettings::paper(seed),
        Preset::Default => {
            let p = ModelParams::preset("physical")?;
            TuneSettings::default_robust(seed, p.links[2].mass_kg)
        }
    };
    if let Some(m) = &common.model {
        s.model = m.clone();
    }
    let params = ModelParams::load(&s.model)?;
    if common.saturate {
        s.objective.saturate = true;
    }
    if common.no_saturate {
        s.objective.saturate = false;
    }
    for sc in &mut s.objective.scenarios {
        if let Some(d) = common.duration {
            sc.duration_s = d;
        }
        if let Some(d) = common.dt {
            sc.dt_s = d;
        }
        if let Some(n) = common.substeps {
            sc.substeps = n;
        }
        sc.validate().map_err(anyhow::Error::msg)?;
    }
    Ok((s, params))
}

struct Progress {
    bar: ProgressBar,
    csv_rows: Vec<IterationRecord>,
}

impl Observer for Progress {
    fn observe(&mut self, record: &IterationRecord, _best_x: &[f64]) {
        self.bar.set_position(record.iteration as u64);
        self.bar.set_message(format!("best {:.6}", record.best_cost));
        self.csv_rows.push(record.clone());
    }
}

fn nominal_trace(settings: &TuneSettings, params: &ModelParams, gains: Gains) -> Result<(Trace, EpisodeMetrics)> {
    let s = &settings.objective.scenarios[0];
    let cfg = ControllerConfig {
        model: params.dynamics(),
        gains,
        scheduler: settings.scheduler,
        effort_limit: settings.objective.saturate.then(|| params.limits().effort_max),
    };
    let mut c = Controller::new(cfg)?;
    let plant = Plant::new(s.plant_dynamics(&params.dynamics()), params.limits(), s.substeps);
    let mut trace = Trace::default();
    let m = run_episode(&mut c, &plant, s, &params.joint_names(), &mut trace);
    Ok((trace, m))
}

fn write(path: &Path, text: &str) -> Result<()> {
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
}

fn provenance(settings: &TuneSettings, r: &StageResult, elapsed_s: f64) -> BTreeMap<String, String> {
    let mut p = BTreeMap::new();
    p.insert("tool".into(), format!("rpp_tune {}", env!("CARGO_PKG_VERSION")));
    p.insert("preset".into(), settings.preset.clone());
    p.insert("model".into(), settings.model.clone());
    p.insert("stage".into(), format!("{:?}", r.stage).to_lowercase());
    p.insert("seed".into(), settings.pso.seed.to_string());
    p.insert("objective".into(), format!("{:?}", r.cost));
    p.insert(
        "objective_kind".into(),
        describe_objective(&settings.objective_for(r.stage)),
    );
    p.insert("pso".into(), serde_json::to_string(&settings.pso).unwrap_or_default());
    p.insert("evaluations".into(), r.pso.evaluations.to_string());
    p.insert("iterations".into(), (r.pso.history.len().saturating_sub(1)).to_string());
    p.insert("stop".into(), format!("{:?}", r.pso.stop));
    p.insert("tuning_wall_s".into(), format!("{elapsed_s:.3}"));
    p
}

fn describe_objective(o: &ObjectiveConfig) -> String {
    format!(
        "sum_i w_i IAE_i{} + {} * sum_i RMS(u_i)/u_max_i{}; {} over {} scenario(s) [{}]; saturation {}",
        if o.theta1_in_degrees {
            " (theta1 in deg*s)"
        } else {
            " (SI)"
        },
        o.effort_weight,
        if o.terminal_weight != 0.0 {
            format!(" + {} * sum_i |e_i(T)| (SI)", o.terminal_weight)
        } else {
            String::new()
        },
        format!("{:?}", o.aggregate).to_lowercase(),
        o.scenarios.len(),
        o.scenarios
            .iter()
            .map(|s| s.name.as_str())
            .collect::<Vec<_>>()
            .join(", "),
        if o.saturate { "on" } else { "off" }
    )
}

fn tune(a: TuneArgs) -> Result<()> {
    let (mut settings, params) = settings_for(&a.common, a.seed)?;
    apply_tune_args(&mut settings, &params, &a)?;
    let stages = stages_of(&a.controllers, &settings)?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let (results, timings) = run_stages(&settings, &params, &stages)?;
    write_gain_files(&a.out, &settings, &results, &timings)?;
    let histories: Vec<(&str, &[IterationRecord])> = results
        .iter()
        .map(|r| (r.stage.mode_name(), r.pso.history.as_slice()))
        .collect();
    write(&a.out.join("convergence.csv"), &report::convergence_csv(&histories))?;
    let nominal = write_nominal_traces(&a.out, &settings, &params, &results)?;
    // the paper's own gains on the same set-up
    let paper_pd = GainSet::from_yaml_str(PAPER_T3, "paper_table3_pd.yaml", "/rpp_controller")?;
    let paper_fz = GainSet::from_yaml_str(PAPER_T5, "paper_table5_fuzzy_pd.yaml", "/rpp_controller")?;
    let (_, t3_m) = nominal_trace(&settings, &params, paper_pd.gains)?;
    let (_, t5_m) = nominal_trace(&settings, &params, paper_fz.gains)?;
    let pos = |st: Stage| results.iter().position(|r| r.stage == st);
    let (ipd, ifz) = (pos(Stage::Pd), pos(Stage::FuzzyPd));
    // figures: PD and fuzzy PD as in the paper (else the first two stages)
    let shown: Vec<usize> = match (ipd, ifz) {
        (Some(p), Some(f)) => vec![p, f],
        _ => (0..results.len().min(2)).collect(),
    };
    let (figures, plot_s) = if !a.no_plots && !shown.is_empty() {
        write_tune_figures(&a.out, &params.joint_names(), &results, &nominal, &shown)?
    } else {
        (Vec::new(), 0.0)
    };
    let mut md = match (ipd, ifz) {
        (Some(p), Some(f)) => markdown(
            &settings,
            &results[p],
            &results[f],
            &nominal[p].1,
            &nominal[f].1,
            &t3_m,
            &t5_m,
            &[timings[p], timings[f]],
            plot_s,
            &figures,
        ),
        _ => format!(
            "# rpp_tune report — preset `{}`\n\nModel `{}`; objective: {}.\n\n",
            settings.preset,
            settings.model,
            describe_objective(&settings.objective)
        ),
    };
    md.push_str(&modes_markdown(&settings, &results, &nominal, &timings));
    write(&a.out.join("report.md"), &md)?;
    let js = report_json(&settings, &results, &nominal, &timings, (&t3_m, &t5_m), plot_s);
    write(&a.out.join("report.json"), &serde_json::to_string_pretty(&js)?)?;
    eprintln!(
        "tuning {:.3} s ({}), plots {:.3} s; wrote {}",
        timings.iter().sum::<f64>(),
        results
            .iter()
            .zip(&timings)
            .map(|(r, t)| format!("{} {t:.3} s", r.stage.mode_name()))
            .collect::<Vec<_>>()
            .join(" + "),
        plot_s,
        a.out.display()
    );
    println!("{}", md);
    Ok(())
}

/// `rpp_tune`'s options over the preset's settings: swarm size, iterations, inertia,
/// robust or nominal-only scenarios, effort weight, stall rule, threads.
fn apply_tune_args(settings: &mut TuneSettings, params: &ModelParams, a: &TuneArgs) -> Result<()> {
    if let Some(n) = a.particles {
        settings.pso.particles = n;
    }
    if let Some(n) = a.iterations {
        settings.pso.max_iterations = n;
    }
    if let InertiaArg::Decreasing = a.inertia {
        *settings = settings.clone().with_decreasing_inertia();
    }
    if a.robust {
        let base = settings.objective.scenarios[0].clone();
        settings.objective.scenarios = ObjectiveConfig::robust_scenarios(&base, params.links[2].mass_kg);
    }
    if a.nominal_only {
        settings.objective.scenarios.truncate(1);
        settings.modes.mismatch_scenarios = false;
    }
    if let Some(w) = a.effort_weight {
        if !w.is_finite() || w < 0.0 {
            bail!("--effort-weight must be finite and >= 0, got {w}");
        }
        settings.objective.effort_weight = w;
    }
    if a.stall.is_some() {
        settings.pso.stall_iterations = a.stall;
        settings.pso.stall_tolerance = 1e-9;
    }
    settings.pso.validate()?;
    if let Some(t) = a.threads {
        rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build_global()
            .context("--threads")?;
    }
    Ok(())
}

/// The stages `--controllers` names (each once), else the preset's.
fn stages_of(controllers: &[String], settings: &TuneSettings) -> Result<Vec<Stage>> {
    if controllers.is_empty() {
        return Ok(settings.default_stages());
    }
    let mut v = Vec::new();
    for name in controllers {
        let st = Stage::from_mode_name(name.trim()).with_context(|| {
            format!(
                "--controllers: unknown mode `{name}` (one of {})",
                MODE_NAMES.join(", ")
            )
        })?;
        if v.contains(&st) {
            bail!("--controllers: `{name}` is listed twice");
        }
        v.push(st);
    }
    Ok(v)
}

/// Tune every stage in turn, with a progress bar each; their results and wall times (s).
fn run_stages(settings: &TuneSettings, params: &ModelParams, stages: &[Stage]) -> Result<(Vec<StageResult>, Vec<f64>)> {
    let style = ProgressStyle::with_template("{prefix:>12} [{bar:40}] {pos}/{len} {msg} ({elapsed})")
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> ");
    let mut results = Vec::new();
    let mut timings = Vec::new();
    for &stage in stages {
        let bar = ProgressBar::new(settings.pso.max_iterations as u64);
        bar.set_style(style.clone());
        bar.set_prefix(stage.mode_name());
        let mut obs = Progress {
            bar,
            csv_rows: Vec::new(),
        };
        let t0 = Instant::now();
        let r = run_stage(settings, params, stage, &mut obs)?;
        let dt = t0.elapsed().as_secs_f64();
        obs.bar.finish();
        eprintln!(
            "stage {:?}: objective {:.6} after {} evaluations in {:.3} s ({:.1} µs/episode·scenario)",
            stage,
            r.cost,
            r.pso.evaluations,
            dt,
            1e6 * dt / (r.pso.evaluations * settings.objective_for(stage).scenarios.len()) as f64
        );
        timings.push(dt);
        results.push(r);
    }
    Ok((results, timings))
}

/// `tuned_<mode>.yaml` for every stage (and the old names `pd_gains.yaml`,
/// `fuzzy_pd_gains.yaml`), with their provenance.
fn write_gain_files(out: &Path, settings: &TuneSettings, results: &[StageResult], timings: &[f64]) -> Result<()> {
    for (r, dt) in results.iter().zip(timings) {
        let set = GainSet {
            gains: r.gains,
            scheduler: settings.scheduler,
            provenance: provenance(settings, r, *dt),
        };
        let mode = r.stage.mode_name();
        let mut files = vec![format!("tuned_{mode}.yaml")];
        if matches!(r.stage, Stage::Pd | Stage::FuzzyPd) {
            files.push(format!("{mode}_gains.yaml"));
        }
        for file in files {
            let header = format!(
                "Gains tuned by rpp_tune (preset `{}`, seed {}), stage {:?}.\nLoad with: rpp_controller --ros-args --params-file {file}",
                settings.preset, settings.pso.seed, r.stage
            );
            write(&out.join(&file), &set.to_yaml("rpp_controller", &header))?;
        }
    }
    Ok(())
}

/// `report.json`: the settings, every stage's gains, cost and metrics, the nominal metrics
/// of the winners and of the paper's Tables 3 and 5 (`paper`), and the timings.
fn report_json(
    settings: &TuneSettings,
    results: &[StageResult],
    nominal: &[(Trace, EpisodeMetrics)],
    timings: &[f64],
    paper: (&EpisodeMetrics, &EpisodeMetrics),
    plot_s: f64,
) -> serde_json::Value {
    let mut stages_js = serde_json::Map::new();
    let mut nominal_js = serde_json::Map::new();
    let mut timing_js = serde_json::Map::new();
    for ((r, (_, m)), dt) in results.iter().zip(nominal).zip(timings) {
        let mode = r.stage.mode_name();
        stages_js.insert(
            mode.into(),
            json!({ "gains": r.gains, "cost": r.cost, "x": r.pso.best_x, "variables": r.stage.variable_names(), "evaluations": r.pso.evaluations, "stop": r.pso.stop, "scenario_metrics": r.metrics }),
        );
        nominal_js.insert(mode.into(), json!(m));
        timing_js.insert(format!("{mode}_stage"), json!(dt));
    }
    nominal_js.insert("paper_table3_pd".into(), json!(paper.0));
    nominal_js.insert("paper_table5_fuzzy_pd".into(), json!(paper.1));
    timing_js.insert("tuning_total".into(), json!(timings.iter().sum::<f64>()));
    timing_js.insert("plots".into(), json!(plot_s));
    json!({
        "settings": settings,
        "objective": describe_objective(&settings.objective),
        "controllers": results.iter().map(|r| r.stage.mode_name()).collect::<Vec<_>>(),
        "stages": stages_js,
        "nominal_metrics": nominal_js,
        "paper_table5": { "iae_theta1": 43.89, "iae_d2": 0.11, "iae_d3": 1.25 },
        "timing_s": timing_js,
    })
}

/// Every tuned mode's nominal metrics and objective.
fn modes_markdown(
    s: &TuneSettings,
    results: &[StageResult],
    nominal: &[(Trace, EpisodeMetrics)],
    timings: &[f64],
) -> String {
    use std::fmt::Write;
    let mut m = String::new();
    let _ = writeln!(
        m,
        "\n## Every tuned mode\n\nObjective of PD / fuzzy PD: {}.\n\nObjective of the modes for a wrong model: {}.\n\n| mode | variables | objective | nominal Σ IAE (SI) | wall (s) | gain file |\n|---|---|---|---|---|---|",
        describe_objective(&s.objective),
        describe_objective(&s.objective_for(Stage::FuzzyPid))
    );
    for ((r, (_, nm)), t) in results.iter().zip(nominal).zip(timings) {
        let _ = writeln!(
            m,
            "| {} | {} | {:.6} | {:.5} | {:.2} | tuned_{}.yaml |",
            r.stage.mode_name(),
            r.stage.dim(),
            r.cost,
            nm.iae_sum_si,
            t,
            r.stage.mode_name()
        );
    }
    let labelled: Vec<(&str, &EpisodeMetrics)> = results
        .iter()
        .zip(nominal)
        .map(|(r, (_, nm))| (r.stage.mode_name(), nm))
        .collect();
    let _ = writeln!(m, "\n### Nominal run of every winner (Table 4's step)\n");
    m.push_str(&report::metrics_table(&labelled));
    m
}

const PAPER_T3: &str = include_str!("../../launch_scripts/config/paper_table3_pd.yaml");
const PAPER_T5: &str = include_str!("../../launch_scripts/config/paper_table5_fuzzy_pd.yaml");

/// The nominal run (Table 4's step) of each winner, its trace written as
/// `trace_<mode>.csv` in `out`.
fn write_nominal_traces(
    out: &Path,
    settings: &TuneSettings,
    params: &ModelParams,
    results: &[StageResult],
) -> Result<Vec<(Trace, EpisodeMetrics)>> {
    let names = params.joint_names();
    let mut nominal = Vec::new();
    for r in results {
        let (trace, m) = nominal_trace(settings, params, r.gains)?;
        write(
            &out.join(format!("trace_{}.csv", r.stage.mode_name())),
            &report::trace_csv(&trace, &names),
        )?;
        nominal.push((trace, m));
    }
    Ok(nominal)
}

/// The figures of the winners `shown` (convergence and nominal runs, labelled "optimal PD",
/// "optimal fuzzy PD", "optimal <mode>") in `out`; their paths and the seconds they took.
fn write_tune_figures(
    out: &Path,
    names: &[String; 3],
    results: &[StageResult],
    nominal: &[(Trace, EpisodeMetrics)],
    shown: &[usize],
) -> Result<(Vec<PathBuf>, f64)> {
    let label = |st: Stage| match st {
        Stage::Pd => "optimal PD".to_string(),
        Stage::FuzzyPd => "optimal fuzzy PD".to_string(),
        other => format!("optimal {}", other.mode_name()),
    };
    let labels: Vec<String> = shown.iter().map(|&i| label(results[i].stage)).collect();
    let t0 = Instant::now();
    let figures = report::write_figures(
        out,
        names,
        &shown
            .iter()
            .zip(&labels)
            .map(|(&i, l)| (l.as_str(), results[i].pso.history.as_slice()))
            .collect::<Vec<_>>(),
        &shown
            .iter()
            .zip(&labels)
            .map(|(&i, l)| (l.as_str(), &nominal[i].0))
            .collect::<Vec<_>>(),
    )?;
    Ok((figures, t0.elapsed().as_secs_f64()))
}

/// The report of a `paper` run: the settings, Table 5 against the winners' gains, the IAE
/// table, why the numbers differ from the paper's, the winners' nominal run, the timings and
/// the figures (one section each, in that order).
#[allow(clippy::too_many_arguments)]
fn markdown(
    s: &TuneSettings,
    pd: &StageResult,
    fz: &StageResult,
    pd_m: &EpisodeMetrics,
    fz_m: &EpisodeMetrics,
    t3_m: &EpisodeMetrics,
    t5_m: &EpisodeMetrics,
    timings: &[f64],
    plot_s: f64,
    figures: &[PathBuf],
) -> String {
    let mut m = String::new();
    md_settings(&mut m, s);
    md_table5(&mut m, s, fz);
    md_iae(&mut m, pd, fz, [fz_m, pd_m, t5_m, t3_m]);
    md_why_not_the_paper(&mut m, s, t3_m);
    md_nominal_and_timing(&mut m, pd, fz, pd_m, fz_m, timings, plot_s);
    md_figures(&mut m, figures);
    m
}

/// The preset, model, objective and PSO settings.
fn md_settings(m: &mut String, s: &TuneSettings) {
    use std::fmt::Write;
    let _ = writeln!(m, "# rpp_tune report — preset `{}`\n", s.preset);
    let _ = writeln!(
        m,
        "Model `{}`; objective: {}.",
        s.model,
        describe_objective(&s.objective)
    );
    let _ = writeln!(
        m,
        "PSO: {} particles × {} iterations, inertia {:?}, C1 = {}, C2 = {}, velocity clamp {:?}, seed {}.\n",
        s.pso.particles, s.pso.max_iterations, s.pso.inertia, s.pso.c1, s.pso.c2, s.pso.velocity_clamp_frac, s.pso.seed
    );
}

/// Table 5 of the paper against the fuzzy PD winner's gains, with the bounds.
fn md_table5(m: &mut String, s: &TuneSettings, fz: &StageResult) {
    use std::fmt::Write;
    let _ = writeln!(m, "## Table 5 of the paper against this run\n");
    let _ = writeln!(
        m,
        "| variable | paper (Table 5) | this run | bounds |\n|---|---|---|---|"
    );
    let paper = [
        50.00,
        27.92,
        35.69,
        50.00,
        27.79,
        35.03,
        10.99,
        10.61,
        12.00,
        f64::NAN,
        10.00,
        12.00,
    ];
    let names = [
        "K_P1^b", "K_P2^b", "K_P3^b", "K_P1^r", "K_P2^r", "K_P3^r", "K_D1^b", "K_D2^b", "K_D3^b", "K_D1^r", "K_D2^r",
        "K_D3^r",
    ];
    for i in 0..12 {
        let pv = if paper[i].is_nan() {
            "(lost in the extracted table)".to_string()
        } else {
            format!("{:.2}", paper[i])
        };
        let _ = writeln!(
            m,
            "| {} | {} | {:.2} | [{}, {}] |",
            names[i], pv, fz.pso.best_x[i], s.fuzzy_bounds.lower[i], s.fuzzy_bounds.upper[i]
        );
    }
}

/// ∫|e| dt on Table 4's step: the paper's, the winners', the paper's gains on this model
/// (`e`: fuzzy PD, PD, Table 5, Table 3); the winners' objectives.
fn md_iae(m: &mut String, pd: &StageResult, fz: &StageResult, e: [&EpisodeMetrics; 4]) {
    use std::fmt::Write;
    let iae = |e: &EpisodeMetrics| (e.iae_theta1_deg_s, e.joints[1].iae, e.joints[2].iae);
    let _ = writeln!(
        m,
        "\n| ∫\\|e\\| dt on Table 4's step | θ1 (deg·s) | d2 (m·s) | d3 (m·s) |\n|---|---|---|---|"
    );
    let _ = writeln!(m, "| paper, Table 5 | 43.89 | 0.11 | 1.25 |");
    let labels = [
        "this run, optimal fuzzy PD",
        "this run, optimal PD",
        "paper's Table 5 gains on this model",
        "paper's Table 3 PD gains on this model",
    ];
    for (label, e) in labels.into_iter().zip(e) {
        let (a, b, c) = iae(e);
        let _ = writeln!(m, "| {label} | {a:.3} | {b:.4} | {c:.4} |");
    }
    let _ = writeln!(
        m,
        "\nObjective of the winners: PD {:.6}, fuzzy PD {:.6}.\n",
        pd.cost, fz.cost
    );
}

/// Why the IAE cannot match the paper's (the closed form |e(0)| K_D / K_P).
fn md_why_not_the_paper(m: &mut String, s: &TuneSettings, t3_m: &EpisodeMetrics) {
    use std::fmt::Write;
    let _ = writeln!(m, "### Why the numbers differ from the paper's\n");
    let e0 = (20f64.to_radians(), 0.4, 0.5);
    let _ = writeln!(
        m,
        "With a perfect model, computed-torque control makes each joint's error obey ë + K_D ė + K_P e = 0 whatever the \
masses, so the IAE depends only on the gains and the step: for an overdamped joint ∫|e| dt = |e(0)| K_D / K_P. The \
paper's own PD gains (Table 3) give about {:.2} deg·s, {:.3} m·s and {:.3} m·s here (≈ |e0| K_D/K_P = {:.2}, {:.3}, \
{:.3}); Table 5's 43.89 / 0.11 / 1.25 cannot come from its equations with any admissible model, and its d3 value \
(1.25 m·s for a 0.5 m step) would need K_D/K_P ≈ 2.5, far from its gains. The paper also gives no horizon, sample \
time, bounds, units or masses: here T = {} s, dt = {} s, bounds as in the table above, θ1's IAE in deg·s (the only \
unit that makes 43.89 plausible), and the masses of the `{}` parameter set.\n",
        t3_m.iae_theta1_deg_s,
        t3_m.joints[1].iae,
        t3_m.joints[2].iae,
        e0.0.to_degrees() * 14.0 / 50.0,
        e0.1 * 10.0 / 30.0,
        e0.2 * 12.0 / 40.0,
        s.objective.scenarios[0].duration_s,
        s.objective.scenarios[0].dt_s,
        s.model
    );
}

/// The winners' nominal run, the fuzzy-vs-PD objective and the timings.
fn md_nominal_and_timing(
    m: &mut String,
    pd: &StageResult,
    fz: &StageResult,
    pd_m: &EpisodeMetrics,
    fz_m: &EpisodeMetrics,
    timings: &[f64],
    plot_s: f64,
) {
    use std::fmt::Write;
    let _ = writeln!(m, "## Nominal run of the winners (Table 4's step)\n");
    m.push_str(&report::metrics_table(&[
        ("optimal PD", pd_m),
        ("optimal fuzzy PD", fz_m),
    ]));
    let _ = writeln!(
        m,
        "\nFuzzy PD vs PD objective: {:.6} vs {:.6} ({:+.1} %).\n",
        fz.cost,
        pd.cost,
        100.0 * (fz.cost - pd.cost) / pd.cost
    );
    let _ = writeln!(
        m,
        "## Timing\n\nTuning {:.3} s (PD {:.3} s, fuzzy PD {:.3} s); figures {:.3} s.\n",
        timings[0] + timings[1],
        timings[0],
        timings[1],
        plot_s
    );
}

/// Links to the figures (beside the report).
fn md_figures(m: &mut String, figures: &[PathBuf]) {
    use std::fmt::Write;
    if !figures.is_empty() {
        let _ = writeln!(m, "## Figures\n");
        for f in figures {
            let name = f
                .file_name()
                .map(|n| n.to_string_lossy().to_string())
                .unwrap_or_default();
            let _ = writeln!(m, "![{name}]({name})");
        }
    }
}

fn evaluate(a: EvalArgs) -> Result<()> {
    let (settings, params) = settings_for(&a.common, 0)?;
    let spec = a.scenario.spec()?;
    let set = GainSet::from_file(&a.gains, &a.node)?;
    let base: Scenario = settings.objective.scenarios[0].clone();
    let mut trace = Trace::default();
    let plant = match &a.plant_model {
        Some(m) => ModelParams::load(m).with_context(|| format!("--plant-model {m}"))?,
        None => params.clone(),
    };
    let reference = match &a.reference {
        Some(f) => Some(ident_cli::reference_file(f, &params)?),
        None => None,
    };
    let ev = evaluate_gain_set_on(
        &params,
        &plant,
        &set,
        &base,
        &spec,
        reference.as_ref(),
        settings.objective.saturate,
        &mut trace,
        0,
    )
    .with_context(|| format!("{}", a.gains.display()))?;
    if let Some(p) = &a.trace {
        write(p, &report::trace_csv(&trace, &params.joint_names()))?;
    }
    let m = &ev.metrics;
    // the cost of this episode under the objective the mode is tuned with
    let objective = match Stage::from_mode_name(set.gains.mode_name()) {
        Some(st) => settings.objective_for(st),
        None => settings.objective.clone(),
    };
    let out = json!({
        "gains_file": a.gains.display().to_string(),
        "mode": set.gains.mode_name(),
        "model": settings.model,
        "scenario": ev.scenario,
        "scenario_description": spec.describe(&base),
        "scenario_options": spec,
        "reference": if spec.path { "path" } else { "step" },
        "saturation": settings.objective.saturate,
        "objective": episode_cost(&objective, m, &params.limits()),
        "objective_kind": describe_objective(&objective),
        "metrics": m,
        "iae_si": m.joints.iter().map(|j| j.iae).collect::<Vec<_>>(),
        "final_error": m.joints.iter().map(|j| j.final_error).collect::<Vec<_>>(),
        "settling_time_s": m.joints.iter().map(|j| j.settling_time_s).collect::<Vec<_>>(),
        "estimates": ev.estimates,
    });
    println!("{}", serde_json::to_string_pretty(&out)?);
    Ok(())
}

/// The gain files `compare` runs by default: launch_scripts/config/tuned_*.yaml (from the
/// working directory, else from the source checkout), sorted by name.
fn default_gain_files() -> Result<Vec<PathBuf>> {
    let rel = Path::new("launch_scripts/config");
    let dir = if rel.is_dir() {
        rel.to_path_buf()
    } else {
        Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
    };
    let mut v: Vec<PathBuf> = std::fs::read_dir(&dir)
        .with_context(|| format!("--gains: listing {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("tuned_") && n.ends_with(".yaml"))
        })
        .collect();
    v.sort();
    if v.is_empty() {
        bail!("--gains: no tuned_*.yaml in {}", dir.display());
    }
    Ok(v)
}

fn compare(a: CompareArgs) -> Result<()> {
    let (settings, params) = settings_for(&a.common, 0)?;
    let files = if a.gains.is_empty() {
        default_gain_files()?
    } else {
        a.gains.clone()
    };
    let mut sets = Vec::new();
    for f in &files {
        let set = GainSet::from_file(f, &a.node).with_context(|| "--gains".to_string())?;
        Controller::new(ControllerConfig {
            model: params.dynamics(),
            gains: set.gains,
            scheduler: set.scheduler,
            effort_limit: None,
        })
        .with_context(|| format!("--gains: {}", f.display()))?;
        sets.push((f.clone(), set));
    }
    let threads = a.threads.unwrap_or(1);
    if threads == 0 {
        bail!("--threads must be >= 1");
    }
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let base = settings.objective.scenarios[0].clone();
    let t0 = Instant::now();
    let result = rpp_control::tune::compare::run(
        &params,
        &sets,
        &base,
        &compare_matrix(),
        settings.objective.saturate,
        threads,
    )?;
    let run_s = t0.elapsed().as_secs_f64();
    let md = rpp_control::tune::compare::markdown(&result, &settings.model);
    write(&a.out.join("compare.md"), &md)?;
    write(
        &a.out.join("compare.json"),
        &serde_json::to_string_pretty(&result.to_json(&settings.model))?,
    )?;
    let mut figures = Vec::new();
    if !a.no_plots {
        figures = report::compare_figures(&a.out, &result)?;
    }
    eprintln!(
        "compare: {} gain file(s) x {} scenario(s) in {run_s:.2} s on {threads} thread(s); wrote {}{}",
        sets.len(),
        result.scenarios.len(),
        a.out.display(),
        figures.iter().map(|f| format!(", {}", f.display())).collect::<String>()
    );
    println!("{md}");
    Ok(())
}

fn main() -> Result<()> {
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_env_filter(tracing_subscriber::EnvFilter::from_default_env())
        .init();
    let cli = Cli::parse();
    match cli.command {
        Some(Cmd::Evaluate(a)) => evaluate(*a),
        Some(Cmd::Compare(a)) => compare(a),
        Some(Cmd::Excite(a)) => ident_cli::excite(a),
        Some(Cmd::Identify(a)) => ident_cli::identify_cmd(a),
        None => tune(cli.tune),
    }
}
