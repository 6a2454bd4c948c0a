#!/usr/bin/env python3
"""The main job: for each controller mode (optimal fuzzy PD, then optimal PD — the shipped
tuned gain files) start rpp_sim, rpp_controller and the recorder rpp_record, send the
paper's Table 4 setpoint with send_setpoint.py, record the run to a rosbag2 (MCAP)
directory, stop everything with SIGINT; then analyse the two bags with analysis/
(rosbags): per-run plots, the paper's comparison figures (Figs. 4-6) and a Markdown table.
Prints per-joint final error, settling time (2 %) and IAE for both runs.

With --payload-kg KG the plant carries a payload the controller's model does not know
(rpp_sim -p payload_kg:=KG); with any other set of --modes than PD and fuzzy PD the runs are
compared by analysis/compare_modes.py (launch_scripts/demo_payload.sh: fuzzy_pd, fuzzy_pid
and adaptive under 5 kg).

Usage: launch_scripts/demo.py [--bin-dir target/release] [--duration 4] [--out out/demo]
                              [--modes fuzzy_pd,pd] [--payload-kg 0]
Modes: pd, fuzzy_pd, fuzzy_pid, robust, adaptive, fuzzy_direct (launch_scripts/config/tuned_<mode>.yaml).
Env: ROS_DOMAIN_ID (default 0); this script sets ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST.
"""
import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
MODES = ("pd", "fuzzy_pd", "fuzzy_pid", "robust", "adaptive", "fuzzy_direct")
GAINS = {m: HERE / "config" / f"tuned_{m}.yaml" for m in MODES}
LABEL = {"fuzzy_pd": "optimal fuzzy PD", "pd": "optimal PD", "fuzzy_pid": "fuzzy PID", "robust": "robust fuzzy PD",
         "adaptive": "adaptive (Slotine-Li)", "fuzzy_direct": "fuzzy PD + gravity only"}


def start(cmd, log, env):
    return subprocess.Popen([str(c) for c in cmd], stdout=open(log, "w"), stderr=subprocess.STDOUT, env=env,
                            start_new_session=True)


def stop(procs, timeout=10.0):
    for p in procs:
        try:
            os.killpg(p.pid, signal.SIGINT)
        except ProcessLookupError:
            pass
    for p in procs:
        try:
            p.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()


def run_mode(mode, a, out, env):
    """One recorded closed-loop run; returns (bag dir, send_setpoint result)."""
    bin_dir = Path(a.bin_dir)
    bag = out / f"bag_{mode}"
    if bag.exists():
        shutil.rmtree(bag)
    procs = []
    try:
        procs.append(start([bin_dir / "rpp_record", "-o", bag], out / f"rpp_record_{mode}.log", env))
        sim = [bin_dir / "rpp_sim"] + (["--ros-args", "-p", f"payload_kg:={a.payload_kg}"] if a.payload_kg else [])
        procs.append(start(sim, out / f"rpp_sim_{mode}.log", env))
        procs.append(start([bin_dir / "rpp_controller", "--ros-args", "--params-file", GAINS[mode]],
                           out / f"rpp_controller_{mode}.log", env))
        if not a.no_view and (bin_dir / "rpp_view").exists():
            # the live view (Foxglove WebSocket); a busy port only costs the view, not the run
            procs.append(start([bin_dir / "rpp_view", "--port", str(a.view_port)], out / f"rpp_view_{mode}.log", env))
            print(f"   watch it live: Foxglove > Open connection > Foxglove WebSocket > ws://127.0.0.1:{a.view_port}"
                  f" (layout: {HERE / 'foxglove_layout.json'})", flush=True)
        time.sleep(1.5)  # discovery: the recorder subscribes to every topic before the step
        sp = subprocess.run([sys.executable, str(HERE / "send_setpoint.py"), "--joints", "theta1=10deg,d2=0.5,d3=1.0",
                             "--topic", "--timeout", "10"], capture_output=True, text=True, env=env)
        time.sleep(max(0.0, a.duration - 1.0))
        result = json.loads(sp.stdout.strip().splitlines()[-1]) if sp.stdout.strip() else {"error": sp.stderr[-500:]}
    finally:
        # controller and sim first (the recorder keeps their last messages), then the recorder
        stop(procs[1:])
        stop(procs[:1])
    return bag, result


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bin-dir", default=str(REPO / "target" / "release"))
    ap.add_argument("--duration", type=float, default=4.0, help="seconds to run after the setpoint")
    ap.add_argument("--out", default=str(REPO / "out" / "demo"))
    ap.add_argument("--modes", default="fuzzy_pd,pd")
    ap.add_argument("--view-port", type=int, default=8765, help="port of the live view (rpp_view)")
    ap.add_argument("--no-view", action="store_true", help="do not start the live view rpp_view")
    ap.add_argument("--payload-kg", type=float, default=0.0, help="payload on the plant the controller does not know")
    a = ap.parse_args()
    modes = [m for m in a.modes.split(",") if m]
    bad = [m for m in modes if m not in MODES]
    if bad or not modes:
        ap.error(f"--modes: unknown mode(s) {bad} (known: {', '.join(MODES)})")
    if not (a.payload_kg >= 0.0 and a.payload_kg < float("inf")):
        ap.error(f"--payload-kg must be finite and >= 0, got {a.payload_kg}")
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ)
    env.setdefault("RUST_LOG", "info,rustdds=off,ros2_client=off")
    bags, results = {}, {}
    for mode in modes:
        print(f"== run: {LABEL[mode]} ({GAINS[mode].name})", flush=True)
        bags[mode], results[mode] = run_mode(mode, a, out, env)
        print(f"   send_setpoint: settled={results[mode].get('settled')}  bag: {bags[mode]}", flush=True)
        for line in (out / f"rpp_controller_{mode}.log").read_text(errors="replace").splitlines():
            if "loop summary" in line:
                print("   " + line[line.index("loop summary"):])
                break
    ok = all(r.get("settled") for r in results.values())
    py = sys.executable
    for mode, bag in bags.items():
        subprocess.run([py, str(REPO / "analysis" / "plot_run.py"), str(bag), "--out", str(out / f"plots_{mode}")],
                       check=True, stdout=subprocess.DEVNULL)
        m = json.loads((out / f"plots_{mode}" / "metrics.json").read_text())
        joints = m.get("joints", m)
        print(f"\n{LABEL[mode]}: from the recorded bag ({bag.name})")
        print(f"{'joint':8} {'final error':>14} {'settling 2% (s)':>16} {'IAE (SI)':>12}")
        for j, v in joints.items():
            if not isinstance(v, dict) or "iae" not in v:
                continue
            fe = "-" if v.get("final_error") is None else f"{v['final_error']:.3e}"
            st = "not settled" if v.get("settling_time_s") is None else f"{v['settling_time_s']:.3f}"
            print(f"{j:8} {fe:>14} {st:>16} {v['iae']:>12.5f}")
    if sorted(bags) == ["fuzzy_pd", "pd"]:
        subprocess.run([py, str(REPO / "analysis" / "compare_runs.py"), "--pd", str(bags["pd"]), "--fuzzy",
                        str(bags["fuzzy_pd"]), "--out", str(out / "compare")], check=True, stdout=subprocess.DEVNULL)
        print("\n" + (out / "compare" / "comparison.md").read_text())
        print(f"figures: {out / 'compare'}/fig4_position.png fig5_effort.png fig6_velocity.png; "
              f"per run: {out}/plots_*/")
    elif len(bags) > 1:
        cmd = [py, str(REPO / "analysis" / "compare_modes.py"), "--out", str(out / "compare")]
        cmd += [x for mode, bag in bags.items() for x in ("--run", f"{mode}={bag}")]
        if a.payload_kg:
            cmd += ["--payload-kg", str(a.payload_kg)]
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        print("\n" + (out / "compare" / "comparison.md").read_text())
        print(f"figures: {out / 'compare'}/d2.png estimates.png; per run: {out}/plots_*/")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
