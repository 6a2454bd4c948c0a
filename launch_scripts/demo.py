#!/usr/bin/env python3
"""The main job: start rpp_sim and rpp_controller (shipped tuned fuzzy-PD gains), send the
paper's Table 4 setpoint with send_setpoint.py, and print per-joint final error, settling
time (2 %) and IAE, measured from the joint_states the sim published.

Usage: launch_scripts/demo.py [--bin-dir target/release] [--duration 4] [--out out/demo]
Env: ROS_DOMAIN_ID (default 0), ROS_AUTOMATIC_DISCOVERY_RANGE (this script sets LOCALHOST).
"""
import argparse
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(HERE))

from rpp_bus import Bus, time_to_float, to_dict  # noqa: E402

TARGET = {"theta1": math.radians(10.0), "d2": 0.5, "d3": 1.0}
START = {"theta1": math.radians(30.0), "d2": 0.1, "d3": 0.5}


def metrics(samples, t_send):
    """Per joint: final error, 2 % settling time after the send, IAE (trapezoid) after it."""
    out = {}
    rows = [(t, pos) for t, pos in samples if t >= t_send]
    for j, target in TARGET.items():
        step = abs(target - START[j])
        es = [(t - t_send, pos[j] - target) for t, pos in rows if j in pos]
        if not es:
            out[j] = {"final_error": None, "settling_time_s": None, "iae": None}
            continue
        iae = sum(0.5 * (abs(a) + abs(b)) * (tb - ta) for (ta, a), (tb, b) in zip(es, es[1:]))
        outside = [t for t, e in es if abs(e) > 0.02 * step]
        settle = 0.0 if not outside else (None if outside[-1] >= es[-1][0] else outside[-1])
        out[j] = {"final_error": es[-1][1], "settling_time_s": settle, "iae": iae}
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bin-dir", default=str(REPO / "target" / "release"))
    ap.add_argument("--duration", type=float, default=4.0, help="seconds to record after the setpoint")
    ap.add_argument("--out", default=str(REPO / "out" / "demo"))
    a = ap.parse_args()
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ)
    env.setdefault("RUST_LOG", "info,rustdds=off,ros2_client=error")
    procs = []
    try:
        for exe in ("rpp_sim", "rpp_controller"):
            log = open(out / f"{exe}.log", "w")
            procs.append(subprocess.Popen([str(Path(a.bin_dir) / exe)], stdout=log, stderr=subprocess.STDOUT, env=env,
                                          start_new_session=True))
        samples = []

        def on_state(m):
            d = to_dict(m)
            samples.append((time_to_float(d["header"]["stamp"]), dict(zip(d["name"], d["position"]))))

        with Bus("rpp_demo") as bus:
            bus.subscription("joint_states", "sensor_msgs/msg/JointState", on_state)
            deadline = time.monotonic() + 15
            while not samples and time.monotonic() < deadline:
                bus.spin_once(0.05)
            if not samples:
                sys.exit("demo: no joint_states from rpp_sim within 15 s (see out/demo/*.log)")
            # the sim stamps joint_states with the wall clock: time the send on that clock
            t_send = time.time()
            sp = subprocess.Popen([sys.executable, str(HERE / "send_setpoint.py"), "--joints", "theta1=10deg,d2=0.5,d3=1.0",
                                   "--timeout", "10"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
            t_end = time.monotonic() + a.duration
            while time.monotonic() < t_end or sp.poll() is None:
                bus.spin_once(0.02)
                if time.monotonic() > t_end + 20:
                    sp.kill()
                    break
            stdout, stderr = sp.communicate(timeout=5)
        result = json.loads(stdout.strip().splitlines()[-1]) if stdout.strip() else {"error": stderr}
        m = metrics(samples, t_send)
        (out / "metrics.json").write_text(json.dumps({"send_setpoint": result, "joints": m}, indent=2))
        print(f"Table 4 setpoint sent; settled: {result.get('settled')}")
        print(f"{'joint':8} {'final error':>14} {'settling 2% (s)':>16} {'IAE (SI)':>12}")
        for j, v in m.items():
            fe = "-" if v["final_error"] is None else f"{v['final_error']:.3e}"
            st = "not settled" if v["settling_time_s"] is None else f"{v['settling_time_s']:.3f}"
            ia = "-" if v["iae"] is None else f"{v['iae']:.5f}"
            print(f"{j:8} {fe:>14} {st:>16} {ia:>12}")
        return 0 if result.get("settled") else 1
    finally:
        for p in procs:
            try:
                os.killpg(p.pid, signal.SIGINT)
            except ProcessLookupError:
                pass
        for p in procs:
            try:
                p.wait(timeout=5)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
        for exe in ("rpp_controller", "rpp_sim"):
            log = (out / f"{exe}.log").read_text(errors="replace").splitlines()
            for line in log:
                if "loop summary" in line or "stopped after" in line:
                    print(line.split("rpp_control::node::controller: ")[-1])
                    break


if __name__ == "__main__":
    sys.exit(main())
