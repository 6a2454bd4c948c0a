//! `rpp_tune`: offline PSO tuning of the PD and fuzzy-PD gains, evaluation of gain files,
//! and the report with the paper's figures. No bus.
//!
//! rpp_tune --preset paper --out out/paper          # reproduce the paper's set-up
//! rpp_tune --out out/tune                           # the project's robust default
//! rpp_tune evaluate --gains FILE [--trace CSV]     # metrics of one run as JSON

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::{Args, Parser, Subcommand, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use rpp_control::control::{Controller, ControllerConfig, Gains};
use rpp_control::gains::GainSet;
use rpp_control::model::ModelParams;
use rpp_control::report;
use rpp_control::sim::{run_episode, EpisodeMetrics, Plant, Scenario, Trace};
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

#[derive(Subcommand)]
enum Cmd {
    /// Run one closed-loop episode with a gain file and print its metrics as JSON.
    Evaluate(EvalArgs),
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
    /// Plant payload the controller does not know (kg).
    #[arg(long, default_value_t = 0.0)]
    payload: f64,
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
    p.insert("objective_kind".into(), describe_objective(&settings.objective));
    p.insert("pso".into(), serde_json::to_string(&settings.pso).unwrap_or_default());
    p.insert("evaluations".into(), r.pso.evaluations.to_string());
    p.insert("iterations".into(), (r.pso.history.len().saturating_sub(1)).to_string());
    p.insert("stop".into(), format!("{:?}", r.pso.stop));
    p.insert("tuning_wall_s".into(), format!("{elapsed_s:.3}"));
    p
}

fn describe_objective(o: &ObjectiveConfig) -> String {
    format!(
        "sum_i w_i IAE_i{} + {} * sum_i RMS(u_i)/u_max_i; {} over {} scenario(s) [{}]; saturation {}",
        if o.theta1_in_degrees {
            " (theta1 in deg*s)"
        } else {
            " (SI)"
        },
        o.effort_weight,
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
    if let Some(n) = a.particles {
        settings.pso.particles = n;
    }
    if let Some(n) = a.iterations {
        settings.pso.max_iterations = n;
    }
    if let InertiaArg::Decreasing = a.inertia {
        settings = settings.with_decreasing_inertia();
    }
    if a.robust {
        let base = settings.objective.scenarios[0].clone();
        settings.objective.scenarios = ObjectiveConfig::robust_scenarios(&base, params.links[2].mass_kg);
    }
    if a.nominal_only {
        settings.objective.scenarios.truncate(1);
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
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let style = ProgressStyle::with_template("{prefix:>9} [{bar:40}] {pos}/{len} {msg} ({elapsed})")
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> ");
    let mut results = Vec::new();
    let mut timings = Vec::new();
    for stage in [Stage::Pd, Stage::FuzzyPd] {
        let bar = ProgressBar::new(settings.pso.max_iterations as u64);
        bar.set_style(style.clone());
        bar.set_prefix(match stage {
            Stage::Pd => "PD",
            Stage::FuzzyPd => "fuzzy PD",
        });
        let mut obs = Progress {
            bar,
            csv_rows: Vec::new(),
        };
        let t0 = Instant::now();
        let r = run_stage(&settings, &params, stage, &mut obs)?;
        let dt = t0.elapsed().as_secs_f64();
        obs.bar.finish();
        eprintln!(
            "stage {:?}: objective {:.6} after {} evaluations in {:.3} s ({:.1} µs/episode·scenario)",
            stage,
            r.cost,
            r.pso.evaluations,
            dt,
            1e6 * dt / (r.pso.evaluations * settings.objective.scenarios.len()) as f64
        );
        timings.push(dt);
        results.push(r);
    }
    let (pd, fz) = (&results[0], &results[1]);
    // gain files
    for (r, file, dt) in [
        (pd, "pd_gains.yaml", timings[0]),
        (fz, "fuzzy_pd_gains.yaml", timings[1]),
    ] {
        let set = GainSet {
            gains: r.gains,
            scheduler: settings.scheduler,
            provenance: provenance(&settings, r, dt),
        };
        let header = format!(
            "Gains tuned by rpp_tune (preset `{}`, seed {}), stage {:?}.\nLoad with: rpp_controller --ros-args --params-file {file}",
            settings.preset, settings.pso.seed, r.stage
        );
        write(&a.out.join(file), &set.to_yaml("rpp_controller", &header))?;
    }
    write(
        &a.out.join("convergence.csv"),
        &report::convergence_csv(&[("pd", &pd.pso.history), ("fuzzy_pd", &fz.pso.history)]),
    )?;
    // nominal traces of the two winners
    let (pd_trace, pd_m) = nominal_trace(&settings, &params, pd.gains)?;
    let (fz_trace, fz_m) = nominal_trace(&settings, &params, fz.gains)?;
    let names = params.joint_names();
    write(&a.out.join("trace_pd.csv"), &report::trace_csv(&pd_trace, &names))?;
    write(&a.out.join("trace_fuzzy_pd.csv"), &report::trace_csv(&fz_trace, &names))?;
    // the paper's own gains on the same set-up
    let paper_pd = GainSet::from_yaml_str(PAPER_T3, "paper_table3_pd.yaml", "/rpp_controller")?;
    let paper_fz = GainSet::from_yaml_str(PAPER_T5, "paper_table5_fuzzy_pd.yaml", "/rpp_controller")?;
    let (_, t3_m) = nominal_trace(&settings, &params, paper_pd.gains)?;
    let (_, t5_m) = nominal_trace(&settings, &params, paper_fz.gains)?;
    let mut plot_s = 0.0;
    let mut figures = Vec::new();
    if !a.no_plots {
        let t0 = Instant::now();
        figures = report::write_figures(
            &a.out,
            &names,
            &[("optimal PD", &pd.pso.history), ("optimal fuzzy PD", &fz.pso.history)],
            &[("optimal PD", &pd_trace), ("optimal fuzzy PD", &fz_trace)],
        )?;
        plot_s = t0.elapsed().as_secs_f64();
    }
    let md = markdown(
        &settings, pd, fz, &pd_m, &fz_m, &t3_m, &t5_m, &timings, plot_s, &figures,
    );
    write(&a.out.join("report.md"), &md)?;
    let js = json!({
        "settings": settings,
        "objective": describe_objective(&settings.objective),
        "stages": {
            "pd": { "gains": pd.gains, "cost": pd.cost, "x": pd.pso.best_x, "evaluations": pd.pso.evaluations, "stop": pd.pso.stop, "scenario_metrics": pd.metrics },
            "fuzzy_pd": { "gains": fz.gains, "cost": fz.cost, "x": fz.pso.best_x, "evaluations": fz.pso.evaluations, "stop": fz.pso.stop, "scenario_metrics": fz.metrics },
        },
        "nominal_metrics": { "pd": pd_m, "fuzzy_pd": fz_m, "paper_table3_pd": t3_m, "paper_table5_fuzzy_pd": t5_m },
        "paper_table5": { "iae_theta1": 43.89, "iae_d2": 0.11, "iae_d3": 1.25 },
        "timing_s": { "pd_stage": timings[0], "fuzzy_pd_stage": timings[1], "tuning_total": timings[0] + timings[1], "plots": plot_s },
    });
    write(&a.out.join("report.json"), &serde_json::to_string_pretty(&js)?)?;
    eprintln!(
        "tuning {:.3} s (PD {:.3} s + fuzzy PD {:.3} s), plots {:.3} s; wrote {}",
        timings[0] + timings[1],
        timings[0],
        timings[1],
        plot_s,
        a.out.display()
    );
    println!("{}", md);
    Ok(())
}

const PAPER_T3: &str = include_str!("../../launch_scripts/config/paper_table3_pd.yaml");
const PAPER_T5: &str = include_str!("../../launch_scripts/config/paper_table5_fuzzy_pd.yaml");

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
    use std::fmt::Write;
    let mut m = String::new();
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
    let iae = |e: &EpisodeMetrics| (e.iae_theta1_deg_s, e.joints[1].iae, e.joints[2].iae);
    let _ = writeln!(
        m,
        "\n| ∫\\|e\\| dt on Table 4's step | θ1 (deg·s) | d2 (m·s) | d3 (m·s) |\n|---|---|---|---|"
    );
    let _ = writeln!(m, "| paper, Table 5 | 43.89 | 0.11 | 1.25 |");
    for (label, e) in [
        ("this run, optimal fuzzy PD", fz_m),
        ("this run, optimal PD", pd_m),
        ("paper's Table 5 gains on this model", t5_m),
        ("paper's Table 3 PD gains on this model", t3_m),
    ] {
        let (a, b, c) = iae(e);
        let _ = writeln!(m, "| {label} | {a:.3} | {b:.4} | {c:.4} |");
    }
    let _ = writeln!(
        m,
        "\nObjective of the winners: PD {:.6}, fuzzy PD {:.6}.\n",
        pd.cost, fz.cost
    );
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
    m
}

fn evaluate(a: EvalArgs) -> Result<()> {
    let (settings, params) = settings_for(&a.common, 0)?;
    let set = GainSet::from_file(&a.gains, &a.node)?;
    let mut scenario: Scenario = settings.objective.scenarios[0].clone();
    if !(a.payload.is_finite() && a.payload >= 0.0) {
        bail!("--payload must be finite and >= 0 kg, got {}", a.payload);
    }
    scenario.plant_payload_kg = a.payload;
    let cfg = ControllerConfig {
        model: params.dynamics(),
        gains: set.gains,
        scheduler: set.scheduler,
        effort_limit: settings.objective.saturate.then(|| params.limits().effort_max),
    };
    let mut c = Controller::new(cfg).with_context(|| format!("{}", a.gains.display()))?;
    let plant = Plant::new(
        scenario.plant_dynamics(&params.dynamics()),
        params.limits(),
        scenario.substeps,
    );
    let mut trace = Trace::default();
    let m = run_episode(&mut c, &plant, &scenario, &params.joint_names(), &mut trace);
    if let Some(p) = &a.trace {
        write(p, &report::trace_csv(&trace, &params.joint_names()))?;
    }
    let out = json!({
        "gains_file": a.gains.display().to_string(),
        "mode": set.gains.mode_name(),
        "model": settings.model,
        "scenario": scenario,
        "saturation": settings.objective.saturate,
        "objective": episode_cost(&settings.objective, &m, &params.limits()),
        "objective_kind": describe_objective(&settings.objective),
        "metrics": m,
        "iae_si": m.joints.iter().map(|j| j.iae).collect::<Vec<_>>(),
    });
    println!("{}", serde_json::to_string_pretty(&out)?);
    Ok(())
}

fn main() -> Result<()> {
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_env_filter(tracing_subscriber::EnvFilter::from_default_env())
        .init();
    let cli = Cli::parse();
    match cli.command {
        Some(Cmd::Evaluate(a)) => evaluate(a),
        None => tune(cli.tune),
    }
}
