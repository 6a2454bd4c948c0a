//! `rpp_model`: kinematics and dynamics of a parameter set as JSON, or its URDF.
//!
//! rpp_model --params physical --q 0.5,0.2,0.8 --qd 0.1,0,0.2 --qdd 1,0,0 [--tau 1,50,2]
//! rpp_model urdf --params physical

use anyhow::{bail, Context, Result};
use clap::{Args, Parser, Subcommand};
use nalgebra::{DMatrix, Vector3};
use rpp_control::model::{kinematics, urdf, ModelParams};
use serde_json::json;

#[derive(Parser)]
#[command(
    name = "rpp_model",
    about = "Kinematics and dynamics of the RPP arm as JSON, or its URDF",
    args_conflicts_with_subcommands = true
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Cmd>,
    #[command(flatten)]
    eval: EvalArgs,
}

#[derive(Subcommand)]
enum Cmd {
    /// Print the URDF of a parameter set.
    Urdf {
        /// Parameter file or preset (physical, paper).
        #[arg(long, default_value = "physical")]
        params: String,
    },
}

#[derive(Args)]
struct EvalArgs {
    /// Parameter file or preset (physical, paper).
    #[arg(long, default_value = "physical")]
    params: String,
    /// Joint positions θ1 (rad), d2 (m), d3 (m).
    #[arg(long, allow_hyphen_values = true)]
    q: Option<String>,
    /// Joint velocities (rad/s, m/s, m/s); default 0.
    #[arg(long, allow_hyphen_values = true)]
    qd: Option<String>,
    /// Joint accelerations for inverse dynamics; default 0.
    #[arg(long, allow_hyphen_values = true)]
    qdd: Option<String>,
    /// Forces/torques (N·m, N, N) for forward dynamics; default 0.
    #[arg(long, allow_hyphen_values = true)]
    tau: Option<String>,
}

fn vec3(name: &str, s: Option<&str>) -> Result<Vector3<f64>> {
    let Some(s) = s else {
        return Ok(Vector3::zeros());
    };
    let v: Vec<f64> = s
        .split(',')
        .map(|x| {
            x.trim()
                .parse::<f64>()
                .with_context(|| format!("--{name}: `{x}` is not a number"))
        })
        .collect::<Result<_>>()?;
    if v.len() != 3 {
        bail!("--{name}: needs 3 comma-separated values, got {}", v.len());
    }
    if v.iter().any(|x| !x.is_finite()) {
        bail!("--{name}: values must be finite");
    }
    Ok(Vector3::new(v[0], v[1], v[2]))
}

fn rows(m: DMatrix<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|r| (0..m.ncols()).map(|c| m[(r, c)]).collect())
        .collect()
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    if let Some(Cmd::Urdf { params }) = cli.command {
        let p = ModelParams::load(&params)?;
        print!("{}", urdf::to_urdf(&p));
        return Ok(());
    }
    let a = cli.eval;
    let p = ModelParams::load(&a.params)?;
    let q = vec3("q", a.q.as_deref())?;
    let qd = vec3("qd", a.qd.as_deref())?;
    let qdd = vec3("qdd", a.qdd.as_deref())?;
    let tau = vec3("tau", a.tau.as_deref())?;
    let d = p.dynamics();
    let lim = p.limits();
    let out = json!({
        "params": p.name,
        "formulation": p.formulation,
        "joint_names": p.joint_names(),
        "q": q.as_slice(), "qd": qd.as_slice(), "qdd_in": qdd.as_slice(), "tau_in": tau.as_slice(),
        "within_limits": lim.contains_position(&q),
        "fk": rows(DMatrix::from_column_slice(4, 4, kinematics::forward(p.base_height_m, &q).as_slice())),
        "jacobian": rows(DMatrix::from_column_slice(6, 3, kinematics::jacobian(&q).as_slice())),
        "mass_matrix": rows(DMatrix::from_column_slice(3, 3, d.mass_matrix(&q).as_slice())),
        "coriolis_matrix": rows(DMatrix::from_column_slice(3, 3, d.coriolis_matrix(&q, &qd).as_slice())),
        "gravity": d.gravity(&q).as_slice(),
        "tau": d.inverse(&q, &qd, &qdd).as_slice(),
        "qdd": d.forward(&q, &qd, &tau).as_slice(),
        "lumped": d,
    });
    println!("{}", serde_json::to_string_pretty(&out)?);
    Ok(())
}
