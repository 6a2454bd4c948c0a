"""Identification over the bus (issue 20): launch_scripts/demo_identify.py on a short run —
excitation of one 10 s period, recorded from rpp_sim with a 5 kg payload, the issue's friction
and noise 1e-5 / 1e-4, identified from the bag, fuzzy PD re-tuned (a small swarm), and the
Table 4 step before and after — and its table regenerated from the run's own numbers."""
from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys

from conftest import LAUNCH_SCRIPTS


def run_demo(rust_bin, ros_env, out, timeout=240):
    bin_dir = rust_bin("rpp_tune").parent
    for b in ("rpp_sim", "rpp_controller", "rpp_record"):
        rust_bin(b)
    cmd = [sys.executable, str(LAUNCH_SCRIPTS / "demo_identify.py"), "--bin-dir", str(bin_dir), "--out", str(out),
           "--excite-duration", "10", "--tune-iterations", "12", "--tune-particles", "10", "--step-seconds", "3",
           "--noise", "1e-5,1e-4"]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=ros_env)
    try:
        log, _ = p.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        p.send_signal(signal.SIGINT)        # its finally stops the nodes it started
        log, _ = p.communicate(timeout=30)
        raise AssertionError(f"demo_identify.py did not finish in {timeout} s:\n{log[-4000:]}")
    assert p.returncode == 0, log[-4000:]
    return log


def test_identify_on_the_bus_recovers_the_plant_and_the_retuned_controller_meets_its_targets(rust_bin, ros_env, tmp_path):
    out = tmp_path / "demo"
    log = run_demo(rust_bin, ros_env, out)
    s = json.loads((out / "summary.json").read_text())
    for k, p in enumerate(s["parameters"]):
        tol = 2.0 if k < 5 else 5.0     # % : base parameters 2 %, friction 5 % (the targets)
        assert p["error_pct"] is not None and p["error_pct"] < tol, (p, log[-3000:])
    assert s["condition"] < 50, s["condition"]
    before, after = s["runs"]["before"], s["runs"]["after"]
    # the nominal model leaves d2 tens of mm short under the payload; the identified one does not
    assert abs(before["d2"]["final_error"]) > 0.01, before
    for j, v in after.items():
        assert abs(v["final_error"]) < 1e-4, (j, v)
    # the bus run does what the tuning predicted on the identified model (Σ IAE within 5 %)
    assert abs(s["iae_sum"]["after"] / s["predicted_iae_sum"] - 1.0) < 0.05, s["iae_sum"]
    assert s["iae_sum"]["after"] < 0.8 * s["iae_sum"]["before"]
    # the printed table is this run's numbers
    md = (out / "summary.md").read_text()
    for p in s["parameters"]:
        row = next(ln for ln in md.splitlines() if ln.startswith(f"| {p['parameter']} |"))
        cells = [c.strip() for c in row.strip("|").split("|")]
        assert float(cells[3]) == float(f"{p['identified']:.4g}"), (row, p)
    for j in after:
        row = next(ln for ln in md.splitlines() if ln.startswith(f"| {j} |"))
        assert re.search(re.escape(f"{after[j]['final_error']:.3e}"), row), (row, after[j])
    # the model file has both blocks (the controller's after-run above used it) and the plots exist
    model = (out / "identified.yaml").read_text()
    assert "\nidentified:\n" in model and "\nfriction:\n" in model, model
    for f in ("fig4_position.png", "fig5_effort.png"):
        assert (out / "compare" / f).stat().st_size > 10_000
