//! Report writing for `rpp_tune` (the imperative shell): CSV traces and histories, PNG
//! figures in the layout of the paper's Figs. 3–6, and Markdown text.

use std::fmt::Write;
use std::path::{Path, PathBuf};

use crate::plot::{write_panels, Panel, PlotError, Series};
use crate::sim::{EpisodeMetrics, Trace};
use crate::tune::pso::IterationRecord;

/// CSV of every sample: time, state, reference, command, scheduled gains, fuzzy outputs.
pub fn trace_csv(trace: &Trace, names: &[String; 3]) -> String {
    let mut s = String::from("t_s");
    for col in [
        "q",
        "qd",
        "q_ref",
        "qd_ref",
        "effort",
        "effort_unsat",
        "kp",
        "kd",
        "dw1",
        "dw2",
        "saturated",
    ] {
        for n in names {
            let _ = write!(s, ",{col}_{n}");
        }
    }
    s.push('\n');
    for smp in &trace.samples {
        let _ = write!(s, "{:?}", smp.t);
        let c = &smp.command;
        for v in [
            &smp.state.position,
            &smp.state.velocity,
            &smp.reference.position,
            &smp.reference.velocity,
            &c.effort,
            &c.effort_unsaturated,
            &c.kp,
            &c.kd,
            &c.dw1,
            &c.dw2,
        ] {
            for x in v.iter() {
                let _ = write!(s, ",{x:?}");
            }
        }
        for b in c.saturated {
            let _ = write!(s, ",{}", b as u8);
        }
        s.push('\n');
    }
    s
}

/// CSV of the PSO histories: stage, iteration, best, mean, evaluations.
pub fn convergence_csv(stages: &[(&str, &[IterationRecord])]) -> String {
    let mut s = String::from("stage,iteration,best_cost,mean_cost,evaluations\n");
    for (name, hist) in stages {
        for r in *hist {
            let _ = writeln!(
                s,
                "{name},{},{:?},{:?},{}",
                r.iteration, r.best_cost, r.mean_cost, r.evaluations
            );
        }
    }
    s
}

fn series(label: &str, trace: &Trace, f: impl Fn(&crate::sim::Sample) -> f64, dashed: bool) -> Series {
    Series {
        label: label.to_string(),
        x: trace.samples.iter().map(|s| s.t).collect(),
        y: trace.samples.iter().map(f).collect(),
        dashed,
    }
}

const UNITS_Q: [&str; 3] = ["rad", "m", "m"];
const UNITS_QD: [&str; 3] = ["rad/s", "m/s", "m/s"];
const UNITS_U: [&str; 3] = ["N·m", "N", "N"];

/// Figures 3–6: convergence, and position / effort / velocity per joint for the two
/// controllers. `traces` are (label, trace) pairs, e.g. ("optimal PD", …), ("optimal fuzzy PD", …).
pub fn write_figures(
    dir: &Path,
    names: &[String; 3],
    histories: &[(&str, &[IterationRecord])],
    traces: &[(&str, &Trace)],
) -> Result<Vec<PathBuf>, PlotError> {
    let mut out = Vec::new();
    // Fig. 3: convergence
    let panels: Vec<Panel> = histories.iter().map(|(name, h)| convergence_panel(name, h)).collect();
    let p = dir.join("convergence.png");
    write_panels(&p, "Convergence of the PSO (cf. paper Fig. 3)", &panels, 1000, 320)?;
    out.push(p);
    // Figs. 4-6
    type Getter = fn(&crate::sim::Sample, usize) -> f64;
    let figs: [(&str, &str, &[&str; 3], Getter, bool); 3] = [
        (
            "position.png",
            "Joint positions (cf. paper Fig. 4)",
            &UNITS_Q,
            |s, i| s.state.position[i],
            true,
        ),
        (
            "effort.png",
            "Actuator force/torque (cf. paper Fig. 5)",
            &UNITS_U,
            |s, i| s.command.effort[i],
            false,
        ),
        (
            "velocity.png",
            "Joint velocities (cf. paper Fig. 6)",
            &UNITS_QD,
            |s, i| s.state.velocity[i],
            false,
        ),
    ];
    for (file, title, units, get, with_ref) in figs {
        let panels: Vec<Panel> = (0..3)
            .map(|i| joint_panel(&names[i], units[i], traces, |s| get(s, i), with_ref.then_some(i)))
            .collect();
        let p = dir.join(file);
        write_panels(&p, title, &panels, 1000, 300)?;
        out.push(p);
    }
    Ok(out)
}

/// Fig. 3's panel for one swarm: its best and mean objective per iteration (log scale).
fn convergence_panel(name: &str, h: &[IterationRecord]) -> Panel {
    let iterations = || h.iter().map(|r| r.iteration as f64).collect();
    Panel {
        title: format!("PSO convergence: {name}"),
        x_label: "iteration".into(),
        y_label: "objective".into(),
        series: vec![
            Series {
                label: "best".into(),
                x: iterations(),
                y: h.iter().map(|r| r.best_cost).collect(),
                dashed: false,
            },
            Series {
                label: "swarm mean".into(),
                x: iterations(),
                y: h.iter().map(|r| r.mean_cost).collect(),
                dashed: true,
            },
        ],
        log_y: true,
    }
}

/// One joint's panel of Figs. 4–6: `get` over time for each labelled trace, and with
/// `reference` = Some(joint) the first trace's setpoint of that joint, dashed.
fn joint_panel(
    name: &str,
    unit: &str,
    traces: &[(&str, &Trace)],
    get: impl Fn(&crate::sim::Sample) -> f64,
    reference: Option<usize>,
) -> Panel {
    let mut ser: Vec<Series> = traces.iter().map(|(label, t)| series(label, t, &get, false)).collect();
    if let (Some(i), Some((_, t))) = (reference, traces.first()) {
        ser.push(series("setpoint", t, |s| s.reference.position[i], true));
    }
    Panel {
        title: name.to_string(),
        x_label: "t [s]".into(),
        y_label: format!("{name} [{unit}]"),
        series: ser,
        log_y: false,
    }
}

/// A Markdown table of per-joint metrics for several labelled runs.
pub fn metrics_table(runs: &[(&str, &EpisodeMetrics)]) -> String {
    let mut s = String::from(
        "| controller | joint | IAE (SI) | IAE θ1 (deg·s) | settling 2 % (s) | overshoot (%) | peak effort | RMS effort | saturated (s) | final error |\n|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for (label, m) in runs {
        for (i, j) in m.joints.iter().enumerate() {
            let _ = writeln!(
                s,
                "| {label} | {} | {:.5} | {} | {} | {:.2} | {:.2} | {:.2} | {:.3} | {:.2e} |",
                j.name,
                j.iae,
                if i == 0 {
                    format!("{:.3}", m.iae_theta1_deg_s)
                } else {
                    "".into()
                },
                j.settling_time_s
                    .map(|t| format!("{t:.3}"))
                    .unwrap_or_else(|| "not settled".into()),
                j.overshoot_pct,
                j.peak_effort,
                j.rms_effort,
                j.saturation_time_s,
                j.final_error
            );
        }
    }
    s
}

/// The figures of `rpp_tune compare`: d2 under the 5 kg payload for every gain file on one
/// plot (with |e_d2| on a log scale below), and the adaptive estimates against the truth
/// over time on the path with the payload. Returns the files written.
pub fn compare_figures(dir: &Path, r: &crate::tune::compare::CompareResult) -> Result<Vec<PathBuf>, PlotError> {
    let mut out = Vec::new();
    if !r.traces.is_empty() {
        out.push(payload_figure(dir, r)?);
    }
    for (label, hist, truth) in &r.estimate_histories {
        out.push(estimates_figure(dir, label, hist, truth)?);
    }
    Ok(out)
}

/// `compare_d2_payload5.png`: d2 of every mode under the unknown payload, and |e_d2| (log).
fn payload_figure(dir: &Path, r: &crate::tune::compare::CompareResult) -> Result<PathBuf, PlotError> {
    let mut pos: Vec<Series> = r
        .traces
        .iter()
        .map(|(label, t)| series(label, t, |s| s.state.position[1], false))
        .collect();
    pos.push(series("setpoint", &r.traces[0].1, |s| s.reference.position[1], true));
    let err: Vec<Series> = r
        .traces
        .iter()
        .map(|(label, t)| {
            series(
                label,
                t,
                |s| (s.state.position[1] - s.reference.position[1]).abs(),
                false,
            )
        })
        .collect();
    let panels = vec![
        Panel {
            title: format!("{} under an unknown 5 kg payload (Table 4 step)", r.joint_names[1]),
            x_label: "t [s]".into(),
            y_label: format!("{} [m]", r.joint_names[1]),
            series: pos,
            log_y: false,
        },
        Panel {
            title: format!("|e_{}|", r.joint_names[1]),
            x_label: "t [s]".into(),
            y_label: "|e| [m]".into(),
            series: err,
            log_y: true,
        },
    ];
    let p = dir.join("compare_d2_payload5.png");
    write_panels(
        &p,
        "Every mode with a 5 kg payload the model does not know",
        &panels,
        1000,
        360,
    )?;
    Ok(p)
}

/// `compare_estimates_<label>.png`: an adaptive mode's estimates against the truth (dashed),
/// in three panels by kind.
fn estimates_figure(
    dir: &Path,
    label: &str,
    hist: &[crate::tune::eval::EstimateSample],
    truth: &[f64],
) -> Result<PathBuf, PlotError> {
    use crate::control::THETA_NAMES;
    let groups: [(&str, &str, &[usize]); 3] = [
        ("masses μ, m_lift, m_rad", "kg", &[2, 3, 4]),
        ("constant efforts b1, b2, b3", "N·m, N", &[5, 6, 7]),
        ("inertia J_a and first moment h", "kg·m², kg·m", &[0, 1]),
    ];
    let panels: Vec<Panel> = groups
        .iter()
        .map(|(title, unit, ks)| {
            let mut ser = Vec::new();
            for &k in ks.iter() {
                ser.push(Series {
                    label: format!("{} estimate", THETA_NAMES[k]),
                    x: hist.iter().map(|h| h.t).collect(),
                    y: hist.iter().map(|h| h.values[k]).collect(),
                    dashed: false,
                });
                ser.push(Series {
                    label: format!("{} true", THETA_NAMES[k]),
                    x: vec![0.0, hist.last().map_or(1.0, |h| h.t)],
                    y: vec![truth.get(k).copied().unwrap_or(f64::NAN); 2],
                    dashed: true,
                });
            }
            Panel {
                title: title.to_string(),
                x_label: "t [s]".into(),
                y_label: format!("[{unit}]"),
                series: ser,
                log_y: false,
            }
        })
        .collect();
    let p = dir.join(format!("compare_estimates_{label}.png"));
    write_panels(
        &p,
        &format!("{label}: estimates on the path with a 5 kg payload (dashed: truth)"),
        &panels,
        1000,
        300,
    )?;
    Ok(p)
}
