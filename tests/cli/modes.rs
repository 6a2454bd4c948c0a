//! rpp_tune's issue-9 pieces end to end: evaluate's scenario flags (accepted for every
//! mode, bad values refused naming the flag), `--controllers`, and `compare` (files written,
//! sane numbers, the same bytes run after run and for any thread count).

use crate::common::{tmpdir, MODES};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn shipped(mode: &str) -> PathBuf {
    Path::new("launch_scripts/config").join(format!("tuned_{mode}.yaml"))
}

fn tune(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rpp_tune"))
        .args(args)
        .output()
        .unwrap()
}

fn json(o: &Output) -> serde_json::Value {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap()
}

#[test]
fn evaluate_takes_every_scenario_flag_for_every_mode() {
    for mode in MODES {
        let g = shipped(mode);
        let g = g.to_str().unwrap();
        let v = json(&tune(&[
            "evaluate",
            "--gains",
            g,
            "--duration",
            "1.5",
            "--payload",
            "2",
            "--mass-scale",
            "1.1",
            "--disturbance",
            "1,-5,2.5",
            "--disturbance-start",
            "0.5",
            "--noise",
            "1e-5,1e-4",
            "--noise-seed",
            "7",
            "--path",
        ]));
        // today's fields
        for k in [
            "gains_file",
            "mode",
            "model",
            "scenario",
            "saturation",
            "objective",
            "objective_kind",
            "metrics",
            "iae_si",
        ] {
            assert!(v.get(k).is_some(), "{mode}: missing {k}");
        }
        assert_eq!(v["mode"], mode);
        let s = &v["scenario"];
        assert_eq!(s["plant_payload_kg"], 2.0);
        assert_eq!(s["plant_mass_scale"], 1.1);
        assert_eq!(s["disturbance"], serde_json::json!([1.0, -5.0, 2.5]));
        assert_eq!(s["disturbance_start_s"], 0.5);
        assert_eq!(s["noise_position_std"], serde_json::json!([1e-5, 1e-5, 1e-5]));
        assert_eq!(s["noise_velocity_std"], serde_json::json!([1e-4, 1e-4, 1e-4]));
        assert_eq!(s["noise_seed"], 7);
        assert_eq!(v["reference"], "path");
        assert!(v["scenario_description"].as_str().unwrap().contains("path"));
        assert_eq!(v["metrics"]["diverged"], false, "{mode}");
        assert_eq!(
            v["estimates"].is_null(),
            mode != "adaptive",
            "{mode}: estimates only for adaptive"
        );
    }
    // the adaptive estimates name every parameter and carry the truth
    let v = json(&tune(&[
        "evaluate",
        "--gains",
        shipped("adaptive").to_str().unwrap(),
        "--payload",
        "5",
        "--duration",
        "1",
    ]));
    let e = &v["estimates"];
    assert_eq!(e["names"].as_array().unwrap().len(), 8);
    assert_eq!(e["payload_truth_kg"]["m_lift"], 5.0);
    assert!(e["payload_estimate_kg"]["m_lift"].as_f64().unwrap() > 0.0);
}

#[test]
fn evaluate_refuses_bad_values_naming_the_flag() {
    let g = shipped("fuzzy_pid");
    let g = g.to_str().unwrap();
    for (args, flag, why) in [
        (vec!["--disturbance", "1,2"], "--disturbance", "needs 3"),
        (vec!["--disturbance", "1,nan,2"], "--disturbance", "not finite"),
        (vec!["--disturbance", "1,x,2"], "--disturbance", "not a number"),
        (vec!["--disturbance-start", "1"], "--disturbance", ""),
        (
            vec!["--disturbance", "1,2,3", "--disturbance-start", "-1"],
            "--disturbance-start",
            ">= 0",
        ),
        (
            vec!["--disturbance", "1,2,3", "--disturbance-start", "inf"],
            "--disturbance-start",
            "not finite",
        ),
        (vec!["--mass-scale", "0"], "--mass-scale", "> 0"),
        (vec!["--mass-scale", "-1.2"], "--mass-scale", ""),
        (vec!["--mass-scale", "nan"], "--mass-scale", "not finite"),
        (vec!["--noise", "1e-3"], "--noise", "needs 2"),
        (vec!["--noise", "-1e-3,0"], "--noise", ">= 0"),
        (vec!["--noise-seed", "3"], "--noise", ""),
        (vec!["--noise", "0,0", "--noise-seed", "-3"], "--noise-seed", ""),
        (vec!["--payload", "-1"], "--payload", ">= 0"),
        (vec!["--payload", "nan"], "--payload", "not finite"),
    ] {
        let mut a = vec!["evaluate", "--gains", g];
        a.extend(&args);
        let o = tune(&a);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{args:?} was accepted");
        assert!(err.contains(flag) && err.contains(why), "{args:?}: `{err}`");
        assert!(!err.contains("panicked"), "{err}");
    }
}

#[test]
fn controllers_selects_the_modes_and_writes_their_gain_files() {
    let o = tune(&["--controllers", "fuzzy_pid,sliding", "--iterations", "1"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("--controllers") && err.contains("sliding"),
        "{err}"
    );
    let o = tune(&["--controllers", "robust,robust", "--iterations", "1"]);
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("twice"));
    let out = tmpdir("controllers");
    let o = Command::new(env!("CARGO_BIN_EXE_rpp_tune"))
        .args([
            "--controllers",
            "fuzzy_pid,adaptive",
            "--particles",
            "4",
            "--iterations",
            "2",
            "--duration",
            "1",
            "--threads",
            "1",
            "--no-plots",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["controllers"], serde_json::json!(["fuzzy_pid", "adaptive"]));
    for mode in ["fuzzy_pid", "adaptive"] {
        let f = out.join(format!("tuned_{mode}.yaml"));
        let v = json(&tune(&["evaluate", "--gains", f.to_str().unwrap(), "--duration", "1"]));
        assert_eq!(v["mode"], mode);
        // the file reproduces the winner's nominal run
        let iae: Vec<f64> = v["iae_si"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        let rep: Vec<f64> = report["nominal_metrics"][mode]["joints"]
            .as_array()
            .unwrap()
            .iter()
            .map(|j| j["iae"].as_f64().unwrap())
            .collect();
        assert_eq!(iae, rep, "{mode}");
        let text = std::fs::read_to_string(&f).unwrap();
        assert!(text.contains("provenance:") && text.contains(&format!("mode: {mode}")));
    }
    assert!(!out.join("tuned_pd.yaml").exists());
    let csv = std::fs::read_to_string(out.join("convergence.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 2 * 3);
}

fn compare(out: &Path, threads: &str, gains: &str) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rpp_tune"))
        .args([
            "compare",
            "--duration",
            "1.5",
            "--threads",
            threads,
            "--gains",
            gains,
            "--out",
        ])
        .arg(out)
        .output()
        .unwrap()
}

#[test]
fn compare_writes_the_matrix_deterministically() {
    let gains = MODES
        .iter()
        .map(|m| shipped(m).to_str().unwrap().to_string())
        .collect::<Vec<_>>()
        .join(",");
    let (a, b, c) = (tmpdir("cmp_a"), tmpdir("cmp_b"), tmpdir("cmp_c"));
    let oa = compare(&a, "1", &gains);
    assert!(oa.status.success(), "{}", String::from_utf8_lossy(&oa.stderr));
    assert!(compare(&b, "1", &gains).status.success());
    assert!(compare(&c, "2", &gains).status.success());
    for f in [
        "compare.md",
        "compare.json",
        "compare_d2_payload5.png",
        "compare_estimates_adaptive.png",
    ] {
        let p = a.join(f);
        assert!(p.exists() && std::fs::metadata(&p).unwrap().len() > 0, "{f} missing");
    }
    let ja = std::fs::read(a.join("compare.json")).unwrap();
    assert_eq!(ja, std::fs::read(b.join("compare.json")).unwrap(), "run A != run B");
    assert_eq!(
        ja,
        std::fs::read(c.join("compare.json")).unwrap(),
        "1 thread != 2 threads"
    );
    assert_eq!(
        std::fs::read(a.join("compare.md")).unwrap(),
        std::fs::read(c.join("compare.md")).unwrap()
    );
    let v: serde_json::Value = serde_json::from_slice(&ja).unwrap();
    let scenarios: Vec<&str> = v["scenarios"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["name"].as_str().unwrap())
        .collect();
    for s in [
        "nominal",
        "payload_1kg",
        "payload_2kg",
        "payload_5kg",
        "mass_minus20",
        "mass_plus20",
        "disturbance_theta1",
        "disturbance_d2",
        "disturbance_d3",
        "disturbance_all",
        "noise",
        "path",
        "path_payload_5kg",
    ] {
        assert!(scenarios.contains(&s), "scenario {s} missing: {scenarios:?}");
    }
    let results = v["results"].as_array().unwrap();
    assert_eq!(results.len(), MODES.len() * scenarios.len());
    for r in results {
        let m = &r["metrics"];
        assert_eq!(m["diverged"], false, "{r}");
        let iae = r["iae_sum_si"].as_f64().unwrap();
        assert!((0.0..1.0).contains(&iae), "{} {}: {iae}", r["label"], r["scenario"]);
        for j in m["joints"].as_array().unwrap() {
            assert!(j["final_error"].as_f64().unwrap().abs() < 0.1, "{r}");
            assert!(j["peak_effort"].as_f64().unwrap() <= 200.0 + 1e-9);
        }
        assert_eq!(r["estimates"].is_null(), r["mode"] != "adaptive");
    }
    // the step scenarios: a payload costs the static modes more IAE than nominal
    let iae = |label: &str, sc: &str| {
        results
            .iter()
            .find(|r| r["label"] == label && r["scenario"] == sc)
            .unwrap()["iae_sum_si"]
            .as_f64()
            .unwrap()
    };
    assert!(iae("pd", "payload_5kg") > iae("pd", "nominal"));
    let md = std::fs::read_to_string(a.join("compare.md")).unwrap();
    for mode in MODES {
        assert!(md.contains(&format!("| {mode} | payload_5kg |")), "{mode} row missing");
    }
    // a bad gain file is refused naming it
    let bad = a.join("bad.yaml");
    std::fs::write(&bad, "rpp_controller:\n  ros__parameters:\n    mode: sliding\n").unwrap();
    let o = compare(&b, "1", bad.to_str().unwrap());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("bad.yaml") && err.contains("--gains"),
        "{err}"
    );
}
