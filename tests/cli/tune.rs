//! rpp_tune and rpp_model end to end: files written, gain files loadable, evaluate agrees
//! with the report, bad input refused with a clear message.

use crate::common::tmpdir;
use std::process::Command;

#[test]
fn tune_writes_gains_report_and_figures_and_evaluate_agrees() {
    let out = tmpdir("tune");
    let st = Command::new(env!("CARGO_BIN_EXE_rpp_tune"))
        .args(["--preset", "paper", "--iterations", "3", "--seed", "5", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    for f in [
        "pd_gains.yaml",
        "fuzzy_pd_gains.yaml",
        "convergence.csv",
        "report.md",
        "report.json",
        "convergence.png",
        "position.png",
        "effort.png",
        "velocity.png",
        "trace_pd.csv",
        "trace_fuzzy_pd.csv",
    ] {
        let p = out.join(f);
        assert!(p.exists() && std::fs::metadata(&p).unwrap().len() > 0, "{f} missing");
    }
    let csv = std::fs::read_to_string(out.join("convergence.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 2 * 4, "header + 2 stages x (iteration 0..=3)");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    let fz_iae: Vec<f64> = report["nominal_metrics"]["fuzzy_pd"]["joints"]
        .as_array()
        .unwrap()
        .iter()
        .map(|j| j["iae"].as_f64().unwrap())
        .collect();
    let ev = Command::new(env!("CARGO_BIN_EXE_rpp_tune"))
        .args(["evaluate", "--preset", "paper", "--gains"])
        .arg(out.join("fuzzy_pd_gains.yaml"))
        .arg("--trace")
        .arg(out.join("eval.csv"))
        .output()
        .unwrap();
    assert!(ev.status.success(), "{}", String::from_utf8_lossy(&ev.stderr));
    let v: serde_json::Value = serde_json::from_slice(&ev.stdout).unwrap();
    let iae: Vec<f64> = v["iae_si"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!(iae, fz_iae, "the gain file reproduces the tuned run exactly");
    let objective = report["stages"]["fuzzy_pd"]["cost"].as_f64().unwrap();
    assert_eq!(v["objective"].as_f64().unwrap(), objective);
    // the trace has one row per sample plus a header
    let rows = std::fs::read_to_string(out.join("eval.csv")).unwrap().lines().count();
    assert_eq!(rows, 1 + 5000);
}

#[test]
fn evaluate_refuses_a_bad_gain_file_naming_file_and_parameter() {
    let out = tmpdir("bad");
    let f = out.join("bad.yaml");
    std::fs::write(&f, "rpp_controller:\n  ros__parameters:\n    mode: pd\n    pd:\n      kp: [1.0, .nan, 1.0]\n      kd: [1.0, 1.0, 1.0]\n").unwrap();
    let ev = Command::new(env!("CARGO_BIN_EXE_rpp_tune"))
        .args(["evaluate", "--gains"])
        .arg(&f)
        .output()
        .unwrap();
    assert!(!ev.status.success());
    let err = String::from_utf8_lossy(&ev.stderr);
    assert!(
        err.contains("bad.yaml") && err.contains("pd.kp") && err.contains("not finite"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn rpp_model_prints_the_dynamics_as_json_and_the_urdf() {
    let o = Command::new(env!("CARGO_BIN_EXE_rpp_model"))
        .args([
            "--params",
            "paper",
            "--q",
            "0.5,0.2,0.8",
            "--qd",
            "0.1,0,0.2",
            "--qdd",
            "1,0,-1",
            "--tau",
            "1,50,2",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for k in [
        "fk",
        "jacobian",
        "mass_matrix",
        "coriolis_matrix",
        "gravity",
        "tau",
        "qdd",
    ] {
        assert!(v.get(k).is_some(), "missing {k}");
    }
    assert_eq!(v["fk"].as_array().unwrap().len(), 4);
    assert_eq!(v["jacobian"].as_array().unwrap().len(), 6);
    // paper preset: D11 = Iyy + 2 Izz + (m1+m2+m3) d3^2 = 0.06 + 0.04 + 10 * 0.64
    let d11 = v["mass_matrix"][0][0].as_f64().unwrap();
    assert!((d11 - (0.1 + 10.0 * 0.64)).abs() < 1e-12, "{d11}");
    // tau2 = (m2+m3)(qdd2 + g) = 5 * 9.81
    assert!((v["tau"][1].as_f64().unwrap() - 5.0 * 9.81).abs() < 1e-12);
    // forward dynamics of --tau: d2'' = 50/5 - g
    assert!((v["qdd"][1].as_f64().unwrap() - (10.0 - 9.81)).abs() < 1e-12);
    let u = Command::new(env!("CARGO_BIN_EXE_rpp_model"))
        .args(["urdf", "--params", "physical"])
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&u.stdout).contains("<robot name=\"rpp_arm_physical\">"));
    let bad = Command::new(env!("CARGO_BIN_EXE_rpp_model"))
        .args(["--q", "1,2"])
        .output()
        .unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--q: needs 3"));
}
