#!/usr/bin/env python3
"""From a recording to a tuned controller, on the bus (issue 20): the arm's dynamics
identified from a bag, the controller re-tuned on them, and the Table 4 step before/after.

1. `rpp_tune excite` writes an excitation (finite Fourier series, 20 s at 0.1 Hz, 5 harmonics);
2. rpp_sim with a payload and joint friction the controller does not know
   (`payload_kg`, `friction.viscous`, `friction.coulomb`), rpp_controller with the nominal model
   and the shipped fuzzy-PD gains, rpp_record; `send_setpoint.py --file` sends the excitation as
   a FollowJointTrajectory goal; the run is recorded (bag_excite);
3. `rpp_tune identify --bag bag_excite --out identified.yaml`;
4. `rpp_tune --model identified.yaml --controllers fuzzy_pd` re-tunes on the identified model;
5. the Table 4 step on the same plant twice, recorded: the nominal model with the shipped gains
   (bag_before), then `-p model:=identified.yaml` with the re-tuned gains (bag_after);
6. prints θ (truth / nominal / identified) and per joint final error, settling time and IAE
   before/after (from the bags, analysis/compare_runs.py, which also writes the plots), and
   writes summary.json and summary.md.

Usage: launch_scripts/demo_identify.py [--bin-dir target/release] [--out out/demo_identify]
       [--payload-kg 5] [--friction-viscous 0.5,20,10] [--friction-coulomb 0.3,8,4]
       [--excite-duration 20] [--tune-iterations N] [--tune-particles N]
Env: ROS_DOMAIN_ID (default 0); ROS_AUTOMATIC_DISCOVERY_RANGE defaults to LOCALHOST.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(HERE))
from demo import start, stop  # noqa: E402

SHIPPED = HERE / "config" / "tuned_fuzzy_pd.yaml"
TABLE4 = "theta1=10deg,d2=0.5,d3=1.0"


def floats3(text: str, what: str):
    v = [float(x) for x in text.split(",")]
    if len(v) != 3 or any(not (x >= 0.0 and x < float("inf")) for x in v):
        raise SystemExit(f"{what}: three finite values >= 0 (F1,F2,F3), got {text!r}")
    return v


def run(cmd, log: Path, env, check=True):
    """A command to completion, its output in `log`; returns its stdout."""
    r = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, env=env)
    log.write_text(r.stdout + r.stderr)
    if check and r.returncode != 0:
        raise SystemExit(f"{' '.join(map(str, cmd))} failed ({r.returncode}); see {log}\n{r.stderr[-2000:]}")
    return r.stdout


def recorded(tag, a, out, env, ctl_args, setpoint_args, timeout):
    """Sim (payload, friction), controller (`ctl_args`), recorder; one send_setpoint call."""
    b = Path(a.bin_dir)
    bag = out / f"bag_{tag}"
    if bag.exists():
        shutil.rmtree(bag)
    arr = lambda v: "[" + ",".join(repr(float(x)) for x in v) + "]"  # noqa: E731 (doubles, as the schema wants)
    sim = [b / "rpp_sim", "--ros-args", "-p", f"payload_kg:={float(a.payload_kg)}",
           "-p", f"friction.viscous:={arr(a.fv)}", "-p", f"friction.coulomb:={arr(a.fc)}",
           "-p", f"noise.position_std:={arr([a.noise_std[0]] * 3)}", "-p", f"noise.velocity_std:={arr([a.noise_std[1]] * 3)}",
           "-p", "noise.seed:=1"]
    procs = []
    try:
        procs.append(start([b / "rpp_record", "-o", bag], out / f"rpp_record_{tag}.log", env))
        procs.append(start(sim, out / f"rpp_sim_{tag}.log", env))
        procs.append(start([b / "rpp_controller", "--ros-args", *ctl_args], out / f"rpp_controller_{tag}.log", env))
        time.sleep(1.5)  # discovery: the recorder subscribes before the motion starts
        sp = subprocess.run([sys.executable, str(HERE / "send_setpoint.py"), *setpoint_args, "--timeout", str(timeout)],
                            capture_output=True, text=True, env=env)
        (out / f"send_setpoint_{tag}.log").write_text(sp.stdout + sp.stderr)
        time.sleep(0.5)
        result = json.loads(sp.stdout.strip().splitlines()[-1]) if sp.stdout.strip() else {"error": sp.stderr[-500:]}
    finally:
        stop(procs[1:])
        stop(procs[:1])
    return bag, result


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bin-dir", default=str(REPO / "target" / "release"))
    ap.add_argument("--out", default=str(REPO / "out" / "demo_identify"))
    ap.add_argument("--payload-kg", type=float, default=5.0)
    ap.add_argument("--friction-viscous", default="0.5,20,10")
    ap.add_argument("--friction-coulomb", default="0.3,8,4")
    ap.add_argument("--noise", default="0,0", metavar="POS_STD,VEL_STD",
                    help="the sim's measurement noise on every joint (noise.position_std / velocity_std)")
    ap.add_argument("--excite-duration", type=float, default=20.0, help="excitation length (s, whole periods of 0.1 Hz)")
    ap.add_argument("--fundamental", type=float, default=0.1, help="excitation fundamental (Hz)")
    ap.add_argument("--step-seconds", type=float, default=4.0, help="how long each Table 4 run is watched")
    ap.add_argument("--tune-iterations", type=int, default=None, help="PSO iterations of the re-tuning (default: the preset's)")
    ap.add_argument("--tune-particles", type=int, default=None)
    a = ap.parse_args()
    fv, fc = floats3(a.friction_viscous, "--friction-viscous"), floats3(a.friction_coulomb, "--friction-coulomb")
    a.fv, a.fc = fv, fc
    a.noise_std = [float(x) for x in a.noise.split(",")]
    if len(a.noise_std) != 2 or any(not (x >= 0.0 and x < float("inf")) for x in a.noise_std):
        ap.error(f"--noise: POS_STD,VEL_STD, two finite values >= 0, got {a.noise!r}")
    if not (a.payload_kg >= 0.0 and a.payload_kg < float("inf")):
        ap.error(f"--payload-kg must be finite and >= 0, got {a.payload_kg}")
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env = dict(os.environ)
    env.setdefault("RUST_LOG", "info,rustdds=off,ros2_client=off")
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    tune = Path(a.bin_dir) / "rpp_tune"

    print("== 1. excitation", flush=True)
    print(run([tune, "excite", "--out", out / "excitation.yaml", "--duration", a.excite_duration,
               "--fundamental", a.fundamental], out / "excite.log", env), end="")

    print(f"== 2. recording it: payload {a.payload_kg} kg, friction viscous {fv}, Coulomb {fc}", flush=True)
    bag_x, r = recorded("excite", a, out, env, ["--params-file", SHIPPED],
                        ["--file", str(out / "excitation.yaml"), "--tolerance", "0.2"], a.excite_duration + 20)
    print(f"   goal: {r.get('result', {}).get('status', r.get('error'))}; bag {bag_x}", flush=True)

    print("== 3. identification", flush=True)
    print(run([tune, "identify", "--bag", bag_x, "--rate-hz", "1000", "--out", out / "identified.yaml", "--json", out / "identify.json"],
              out / "identify.log", env), end="")
    ident = json.loads((out / "identify.json").read_text())

    print("== 4. re-tuning fuzzy PD on the identified model", flush=True)
    cmd = [tune, "--model", out / "identified.yaml", "--controllers", "fuzzy_pd", "--out", out / "tune", "--no-plots"]
    if a.tune_iterations is not None:
        cmd += ["--iterations", a.tune_iterations]
    if a.tune_particles is not None:
        cmd += ["--particles", a.tune_particles]
    run(cmd, out / "tune.log", env)
    retuned = out / "tune" / "tuned_fuzzy_pd.yaml"
    # what the tuning promises: the re-tuned gains on the identified model, offline
    pred = json.loads(run([tune, "evaluate", "--gains", retuned, "--model", out / "identified.yaml"],
                          out / "evaluate_identified.log", env))
    predicted_iae = sum(pred["iae_si"])

    print("== 5. the Table 4 step, before and after", flush=True)
    step = ["--joints", TABLE4, "--topic"]
    bag_b, rb = recorded("before", a, out, env, ["--params-file", SHIPPED], step, a.step_seconds)
    bag_a, ra = recorded("after", a, out, env, ["--params-file", retuned, "-p", f"model:={out / 'identified.yaml'}"],
                         step, a.step_seconds)
    subprocess.run([sys.executable, str(REPO / "analysis" / "compare_runs.py"), "--pd", str(bag_b), "--fuzzy", str(bag_a),
                    "--out", str(out / "compare"), "--labels", "nominal model + shipped gains,identified model + re-tuned gains"],
                   check=True, stdout=subprocess.DEVNULL)
    metrics = json.loads((out / "compare" / "comparison.json").read_text())

    # the truth: the nominal θ with the payload (Dynamics::with_payload: +m_p on μ, m_lift and
    # m_rad, J_a and h unchanged) and the plant's friction
    names, nominal = ident["names"], ident["nominal"]
    truth = list(nominal)
    for k in (2, 3, 4):
        truth[k] += a.payload_kg
    truth[5:8], truth[8:11] = fv, fc
    rows = []
    for k, n in enumerate(names):
        err = abs(ident["theta"][k] - truth[k]) / abs(truth[k]) * 100 if truth[k] else None
        rows.append({"parameter": n, "truth": truth[k], "nominal": nominal[k], "identified": ident["theta"][k],
                     "std_err": ident["std_err"][k], "error_pct": err})
    md = ["| parameter | truth | nominal | identified | ± std err | error % |", "|---|---|---|---|---|---|"]
    for r_ in rows:
        e = "-" if r_["error_pct"] is None else f"{r_['error_pct']:.2f}"
        md.append(f"| {r_['parameter']} | {r_['truth']:.4g} | {r_['nominal']:.4g} | {r_['identified']:.4g} | "
                  f"{r_['std_err']:.2g} | {e} |")
    runs = {"before": metrics_of(metrics, 0), "after": metrics_of(metrics, 1)}
    md += ["", "| joint | final error before | after | settling (s) before | after | IAE before | after |",
           "|---|---|---|---|---|---|---|"]
    for j in runs["before"]:
        b, c = runs["before"][j], runs["after"][j]
        md.append(f"| {j} | {fmt(b['final_error'])} | {fmt(c['final_error'])} | {fmt(b['settling_time_s'])} | "
                  f"{fmt(c['settling_time_s'])} | {fmt(b['iae'])} | {fmt(c['iae'])} |")
    iae = {k: sum(v["iae"] for v in runs[k].values()) for k in runs}
    md += ["", f"Σ IAE before {iae['before']:.4f}, after {iae['after']:.4f}; the tuning's offline prediction on the "
               f"identified model {predicted_iae:.4f} (after / predicted = {iae['after'] / predicted_iae:.3f})"]
    text = "\n".join(md)
    (out / "summary.md").write_text(text + "\n")
    (out / "summary.json").write_text(json.dumps({"parameters": rows, "runs": runs, "identify": ident,
                                                  "condition": ident["condition"], "iae_sum": iae,
                                                  "predicted_iae_sum": predicted_iae}, indent=2))
    print("\n" + text)
    print(f"\nfigures: {out / 'compare'}/fig4_position.png fig5_effort.png fig6_velocity.png; "
          f"model: {out / 'identified.yaml'}; gains: {retuned}")
    return 0


def metrics_of(m, i):
    """Per joint final error, settling time and IAE of run i of compare_runs.py's JSON."""
    joints = m[("pd", "fuzzy_pd")[i]]["joints"]   # compare_runs.py's keys for its two runs
    return {j: {k: v.get(k) for k in ("final_error", "settling_time_s", "iae")}
            for j, v in joints.items() if isinstance(v, dict) and "iae" in v}


def fmt(x):
    return "-" if x is None else (f"{x:.3e}" if abs(x) < 1e-2 else f"{x:.4f}")


if __name__ == "__main__":
    sys.exit(main())
