//! `rpp_tune excite` and `rpp_tune identify`: the identification workflow's edges (files,
//! bags, printing) around the pure [`rpp_control::ident`].

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::Args;
use nalgebra::Vector3;
use rpp_control::control::regressor::{id_theta_of, ID_NAMES, N_ID};
use rpp_control::ident::excite::{design, Excitation, ExciteConfig};
use rpp_control::ident::identify::{identify, Identification, IdentifyConfig, Segment, DEFAULT_MAX_CONDITION};
use rpp_control::model::params::IdentifiedDynamics;
use rpp_control::model::{Friction, ModelParams};
use rpp_control::ros::msgs::{Duration, Header, JointTrajectory, JointTrajectoryPoint};

#[derive(Args)]
pub struct ExciteArgs {
    /// Output file: a trajectory_msgs/JointTrajectory as YAML (send_setpoint.py --file sends it).
    #[arg(long)]
    out: PathBuf,
    /// Parameter set of the model whose limits and efforts bound the motion (preset or file).
    #[arg(long, default_value = "physical")]
    model: String,
    /// Fundamental frequency f_f (Hz).
    #[arg(long, default_value_t = 0.1)]
    fundamental: f64,
    /// Number of harmonics H (≥ 2).
    #[arg(long, default_value_t = 5)]
    harmonics: usize,
    /// Duration (s), rounded to whole periods of the fundamental.
    #[arg(long, default_value_t = 20.0)]
    duration: f64,
    /// Knot spacing of the written trajectory (s).
    #[arg(long, default_value_t = 0.1)]
    knot_period: f64,
    /// Time (s) to reach the excitation's start at rest from wherever the arm is.
    #[arg(long, default_value_t = 3.0)]
    lead_in: f64,
    /// Largest |model effort| as a fraction of the actuator limit.
    #[arg(long, default_value_t = 0.5)]
    effort_fraction: f64,
    /// Largest |q̇| as a fraction of the velocity limit.
    #[arg(long, default_value_t = 0.8)]
    velocity_fraction: f64,
    /// PSO seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

/// The excitation as a JointTrajectory: a lead-in knot at its start at rest, then knots
/// every `knot_period` with positions, velocities and accelerations.
pub fn trajectory_msg(e: &Excitation, joints: &[String; 3], knot_period: f64, lead_in: f64) -> JointTrajectory {
    let n = (e.duration_s / knot_period).round() as usize;
    let dur = |t: f64| {
        let ns = (t * 1e9).round() as i64;
        Duration {
            sec: (ns.div_euclid(1_000_000_000)) as i32,
            nanosec: ns.rem_euclid(1_000_000_000) as u32,
        }
    };
    let points = (0..=n)
        .map(|k| {
            let t = k as f64 * e.duration_s / n as f64;
            let (q, qd, qdd) = e.sample(t);
            let at_rest = k == 0 || k == n;
            let v = |x: Vector3<f64>| if at_rest { vec![0.0; 3] } else { x.as_slice().to_vec() };
            JointTrajectoryPoint {
                positions: q.as_slice().to_vec(),
                velocities: v(qd),
                accelerations: v(qdd),
                effort: vec![],
                time_from_start: dur(lead_in + t),
            }
        })
        .collect();
    JointTrajectory {
        header: Header::default(),
        joint_names: joints.to_vec(),
        points,
    }
}

pub fn excite(a: ExciteArgs) -> Result<()> {
    let p = ModelParams::load(&a.model).with_context(|| format!("--model {}", a.model))?;
    if !(a.knot_period > 0.0 && a.lead_in > 0.0) {
        bail!("--knot-period and --lead-in must be > 0");
    }
    let cfg = ExciteConfig {
        fundamental_hz: a.fundamental,
        harmonics: a.harmonics,
        duration_s: a.duration,
        velocity_fraction: a.velocity_fraction,
        effort_fraction: a.effort_fraction,
        seed: a.seed,
        ..Default::default()
    };
    let t0 = Instant::now();
    let e = design(&p.dynamics(), &p.limits(), &cfg)?;
    let n = (e.duration_s / a.knot_period).round() as usize + 1;
    let max = rpp_control::control::trajectory::MAX_POINTS;
    if n > max {
        bail!(
            "{n} knots ({} s every {} s): the controller takes at most {max}; raise --knot-period",
            e.duration_s,
            a.knot_period
        );
    }
    let msg = trajectory_msg(&e, &p.joint_names(), a.knot_period, a.lead_in);
    let header = format!(
        "# rpp_tune excite: finite Fourier series, f_f = {} Hz, {} harmonics, {} s after a {} s lead-in, model {}\n\
         # scaled regressor condition number {:.2}; margins (fraction of range / limit): position {:?}, velocity {:?}, effort {:?}\n",
        a.fundamental,
        a.harmonics,
        e.duration_s,
        a.lead_in,
        a.model,
        e.condition,
        round3(e.position_margin),
        round3(e.velocity_margin),
        round3(e.effort_margin)
    );
    let yaml = serde_yaml::to_string(&msg)?;
    std::fs::write(&a.out, header + &yaml).with_context(|| format!("cannot write {}", a.out.display()))?;
    println!(
        "excitation: {} knots, {} s (+{} s lead-in), designed in {:.1} s",
        n,
        e.duration_s,
        a.lead_in,
        t0.elapsed().as_secs_f64()
    );
    println!("condition number (column-scaled Y_id): {:.2}", e.condition);
    for (i, j) in p.joint_names().iter().enumerate() {
        println!(
            "  {j:>7}: margin to position limits {:5.1} % of range, to velocity limit {:5.1} %, to effort limit {:5.1} % (nominal model)",
            100.0 * e.position_margin[i],
            100.0 * e.velocity_margin[i],
            100.0 * e.effort_margin[i]
        );
    }
    println!("wrote {}", a.out.display());
    Ok(())
}

/// A JointTrajectory YAML file (as `rpp_tune excite` writes it) as the controller would take
/// it from the bus (the same validation).
pub fn reference_file(path: &Path, p: &ModelParams) -> Result<rpp_control::control::trajectory::Trajectory> {
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let msg: JointTrajectory =
        serde_yaml::from_str(&text).with_context(|| format!("{}: not a JointTrajectory", path.display()))?;
    rpp_control::ros::setpoint::trajectory_from_msg(&msg, &p.joint_names(), &p.limits())
        .map_err(anyhow::Error::msg)
        .with_context(|| path.display().to_string())?
        .with_context(|| format!("{}: no points", path.display()))
}

fn round3(v: Vector3<f64>) -> [f64; 3] {
    [v[0], v[1], v[2]].map(|x| (x * 1000.0).round() / 1000.0)
}

#[derive(Args)]
pub struct IdentifyArgs {
    /// A rosbag2 (MCAP) with /joint_states and /joint_commands, as rpp_record writes it.
    #[arg(long, conflicts_with = "trace", required_unless_present = "trace")]
    bag: Option<PathBuf>,
    /// Or a trace CSV from `rpp_tune evaluate --trace` (true states, applied efforts).
    #[arg(long)]
    trace: Option<PathBuf>,
    /// The nominal parameter set (geometry, limits, g; printed beside the estimate).
    #[arg(long, default_value = "physical")]
    model: String,
    /// Write the identified model file here (the nominal one with `identified:` and `friction:`).
    #[arg(long)]
    out: Option<PathBuf>,
    /// The plant's step rate (Hz); default: from the state stamps (their median step, which
    /// on the wall clock is a little off the plant's exact period).
    #[arg(long)]
    rate_hz: Option<f64>,
    /// Fit filter cut-off (Hz; default rate / 50; 0 = no filtering).
    #[arg(long)]
    cutoff_hz: Option<f64>,
    /// Refuse above this column-scaled condition number.
    #[arg(long, default_value_t = DEFAULT_MAX_CONDITION)]
    max_condition: f64,
    /// ε of the smooth Coulomb term tanh(q̇/ε) (rad/s, m/s), as the plant and model use it.
    #[arg(long, default_value_t = rpp_control::model::friction::DEFAULT_EPSILON)]
    epsilon: f64,
    /// Also print the result as JSON (to this file).
    #[arg(long)]
    json: Option<PathBuf>,
}

fn trace_segment(path: &Path, joints: &[String; 3]) -> Result<(Segment, f64)> {
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().context("empty trace")?.split(',').collect();
    let col = |name: &str| {
        head.iter()
            .position(|h| *h == name)
            .with_context(|| format!("{}: no column `{name}`", path.display()))
    };
    let t = col("t_s")?;
    let cols = |p: &str| -> Result<[usize; 3]> {
        Ok([
            col(&format!("{p}_{}", joints[0]))?,
            col(&format!("{p}_{}", joints[1]))?,
            col(&format!("{p}_{}", joints[2]))?,
        ])
    };
    let (q, qd, e) = (cols("q")?, cols("qd")?, cols("effort")?);
    let mut seg = Segment::default();
    let mut times = vec![];
    for (n, l) in lines.enumerate() {
        let v: Vec<f64> = l.split(',').map(|x| x.parse::<f64>().unwrap_or(f64::NAN)).collect();
        let get = |c: &[usize; 3]| Vector3::new(v[c[0]], v[c[1]], v[c[2]]);
        if v.len() != head.len() {
            bail!(
                "{}: line {} has {} values for {} columns",
                path.display(),
                n + 2,
                v.len(),
                head.len()
            );
        }
        times.push(v[t]);
        seg.q.push(get(&q));
        seg.qd.push(get(&qd));
        seg.tau.push(get(&e));
    }
    if times.len() < 2 {
        bail!("{}: fewer than two samples", path.display());
    }
    let dt = (times[times.len() - 1] - times[0]) / (times.len() - 1) as f64;
    Ok((seg, 1.0 / dt))
}

pub fn identify_cmd(a: IdentifyArgs) -> Result<()> {
    let p = ModelParams::load(&a.model).with_context(|| format!("--model {}", a.model))?;
    let joints = p.joint_names();
    let t0 = Instant::now();
    let (segments, rate, source, note) = match (&a.bag, &a.trace) {
        (Some(bag), _) => {
            let rec = rpp_control::record::bag_read::read(bag)?;
            let (segs, rate, unanswered) = rpp_control::record::bag_read::segments(&rec, &joints)?;
            let note = format!(
                "{} states, {} commands, {} states unanswered, {} segments",
                rec.states.len(),
                rec.commands.len(),
                unanswered,
                segs.len()
            );
            (segs, rate, bag.display().to_string(), note)
        }
        (None, Some(tr)) => {
            let (seg, rate) = trace_segment(tr, &joints)?;
            let note = format!("{} samples", seg.q.len());
            (vec![seg], rate, tr.display().to_string(), note)
        }
        (None, None) => bail!("give --bag or --trace"),
    };
    let read_s = t0.elapsed().as_secs_f64();
    let rate = match a.rate_hz {
        Some(r) if r.is_finite() && r > 0.0 => r,
        Some(r) => bail!("--rate-hz {r}: must be finite and > 0"),
        None => rate,
    };
    let mut cfg = IdentifyConfig::new(rate, p.gravity_m_s2, &p.limits());
    cfg.epsilon = [a.epsilon; 3];
    cfg.cutoff_hz = a.cutoff_hz;
    cfg.max_condition = a.max_condition;
    let id = identify(&segments, &cfg).with_context(|| source.clone())?;
    let total_s = t0.elapsed().as_secs_f64();
    print_identification(&id, &p, &source, &note, rate, read_s, total_s);
    if let Some(out) = &a.out {
        write_model(&p, &id, &source, out)?;
        println!("wrote {}", out.display());
    }
    if let Some(j) = &a.json {
        let nominal = id_theta_of(&p.dynamics());
        let v = serde_json::json!({
            "source": source,
            "rate_hz": rate,
            "names": ID_NAMES,
            "theta": id.fit.theta,
            "std_err": id.fit.std_err,
            "at_bound": id.fit.at_bound,
            "nominal": nominal.as_slice(),
            "condition": id.fit.condition,
            "residual_rms": id.fit.rms,
            "r2": id.fit.r2,
            "samples": id.fit.samples,
            "left_out": id.saturated,
            "cutoff_hz": id.cutoff_hz,
            "seconds": total_s,
        });
        std::fs::write(j, serde_json::to_string_pretty(&v)?)?;
    }
    Ok(())
}

fn print_identification(
    id: &Identification,
    p: &ModelParams,
    source: &str,
    note: &str,
    rate: f64,
    read_s: f64,
    total_s: f64,
) {
    let nominal = id_theta_of(&p.dynamics());
    println!(
        "identified from {source}: {note}; {rate:.1} Hz, fit cut-off {} Hz",
        id.cutoff_hz
    );
    println!(
        "{:>26} {:>12} {:>11} {:>12}",
        "parameter", "estimate", "std err", "nominal"
    );
    for k in 0..N_ID {
        let bound = if id.fit.at_bound[k] { " (at bound 0)" } else { "" };
        println!(
            "{:>26} {:>12.5} {:>11.2e} {:>12.5}{bound}",
            ID_NAMES[k], id.fit.theta[k], id.fit.std_err[k], nominal[k]
        );
    }
    let d = &id.dynamics;
    println!(
        "model: J0 {:.5} kg·m², μ {:.4} kg, c3 {:.4} m, m_lift {:.4} kg, m_rad {:.4} kg",
        d.j0, d.mu, d.c3, d.m_lift, d.m_rad
    );
    println!("condition number (column-scaled, weighted): {:.2}", id.fit.condition);
    for (i, j) in p.joint_names().iter().enumerate() {
        println!(
            "  {j:>7}: residual RMS {:.4} ({}), R² {:.6}",
            id.fit.rms[i],
            if i == 0 { "N·m" } else { "N" },
            id.fit.r2[i]
        );
    }
    println!(
        "{} samples used, {} left out (saturated or at an end stop); read {read_s:.3} s, total {total_s:.3} s",
        id.fit.samples, id.saturated
    );
}

fn write_model(p: &ModelParams, id: &Identification, source: &str, out: &Path) -> Result<()> {
    let d = &id.dynamics;
    let mut m = p.clone();
    m.name = format!("{}_identified", p.name);
    m.identified = Some(IdentifiedDynamics {
        j0_kg_m2: d.j0,
        mu_kg: d.mu,
        c3_m: d.c3,
        m_lift_kg: d.m_lift,
        m_rad_kg: d.m_rad,
        source: source.to_string(),
    });
    m.friction = Some(Friction { ..d.friction });
    // refuse to write what the loaders would refuse
    m.validate(&out.display().to_string())?;
    let text = format!(
        "# rpp_tune identify from {source}: the `identified:` block replaces the links' lumped\n\
         # coefficients, `friction:` is compensated by the controller; links and joints as in `{}`.\n{}",
        p.name,
        serde_yaml::to_string(&m)?
    );
    std::fs::write(out, text).with_context(|| format!("cannot write {}", out.display()))?;
    Ok(())
}
