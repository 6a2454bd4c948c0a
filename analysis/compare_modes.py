#!/usr/bin/env python3
"""Compare recorded runs of several controller modes (rosbag2 directories), e.g. the
unknown-payload demo (launch_scripts/demo_payload.sh).

Usage:
  analysis/compare_modes.py --run LABEL=BAG [--run LABEL=BAG ...] [--out DIR]
                            [--payload-kg KG] [--ns /arm]

Writes to DIR (default out/compare_modes):
  comparison.md     per mode and joint: final error, 2 % settling time, overshoot, IAE,
                    peak |effort| (bagtools.step_metrics, the same numbers plot_run writes)
  d2.png            d2 against time for every run, the setpoint dashed, and |e_d2| (log)
  estimates.png     (runs that recorded rpp_controller/adaptive_state) the payload seen by
                    the adaptive law — m_lift and m_rad estimates minus the model's — against
                    the true payload (--payload-kg)
  comparison.json   the same numbers

Time is in seconds from the setpoint's start (the joint_states stamp at which the
controller applied it), as in plot_run.py.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Dict, List, Optional, Tuple

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bagtools  # noqa: E402

DPI = 110


def adaptive_estimates(bag: Path, ns: Optional[str]) -> Optional[Tuple[np.ndarray, List[str], np.ndarray, np.ndarray]]:
    """(header stamps ns, names, estimates [n×8], initial [8]) from the bag's
    ``adaptive_state`` topic, or None when the bag has none."""
    from rosbags.rosbag2 import Reader

    with Reader(bag) as reader:
        conns = list(reader.connections)
        topic = bagtools.resolve_topic(sorted({c.topic for c in conns}), "rpp_controller/adaptive_state",
                                       bagtools._norm_ns(ns))
        if topic is None:
            return None
        ts, _ = bagtools.make_typestore(conns)
        wanted = [c for c in conns if c.topic == topic]
        stamps, rows, names, initial = [], [], None, None
        for conn, _log_ns, raw in reader.messages(connections=wanted):
            m = ts.deserialize_cdr(raw, conn.msgtype)
            names = list(m.names)
            initial = np.asarray(m.initial, dtype=float)
            stamps.append(int(m.header.stamp.sec) * 1_000_000_000 + int(m.header.stamp.nanosec))
            rows.append(np.asarray(m.estimates, dtype=float))
    if not rows:
        return None
    return np.asarray(stamps, dtype=np.int64), names, np.vstack(rows), initial


def fmt(x, digits=3) -> str:
    if x is None:
        return "—"
    return f"{x:.{digits}g}" if abs(x) >= 1e-3 or x == 0 else f"{x:.2e}"


def markdown(results: Dict[str, dict], payload_kg: Optional[float]) -> str:
    lines = ["# Controller modes compared (recorded runs)", ""]
    if payload_kg:
        lines += [f"The plant (`rpp_sim`) carries a payload of {payload_kg:g} kg that the controller's model does "
                  "not know. Metrics from each run's bag (`analysis/bagtools.step_metrics`); settling: 2 % of the "
                  "step, `—` = not settled by the end of the recording.", ""]
    lines += ["| mode | joint | final error | settling 2 % (s) | overshoot (%) | IAE (SI) | peak \\|effort\\| |",
              "|---|---|---|---|---|---|---|"]
    for label, r in results.items():
        for j, m in r["metrics"].get("joints", {}).items():
            lines.append(f"| {label} | {j} | {fmt(m.get('final_error'))} | {fmt(m.get('settling_time_s'))} | "
                         f"{fmt(m.get('overshoot_pct'))} | {fmt(m.get('iae'), 4)} | {fmt(m.get('peak_effort'))} |")
    est = {k: r["payload_estimate"] for k, r in results.items() if r.get("payload_estimate")}
    if est:
        lines += ["", "Payload seen by the adaptive law at the end of the run (estimate − model):", "",
                  "| mode | m_lift (kg) | m_rad (kg) | true payload (kg) |", "|---|---|---|---|"]
        for k, e in est.items():
            lines.append(f"| {k} | {e['m_lift_kg']:.4g} | {e['m_rad_kg']:.4g} | "
                         f"{'—' if payload_kg is None else f'{payload_kg:g}'} |")
    return "\n".join(lines) + "\n"


def d2_figure(results: Dict[str, dict], path: Path) -> Path:
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    target = None
    for label, r in results.items():
        run = r["run"]
        js = run.joint_states
        if js is None or not js.has("position", "d2"):
            continue
        t = (js.stamp_ns - run.time_origin_ns()) * 1e-9
        q = js.col("position", "d2")
        ax.plot(t, q, lw=1.3, label=label)
        for sp in run.setpoints:
            if "d2" in sp.target:
                target = sp.target["d2"]
        if target is not None:
            e = np.abs(q - target)
            ax2.semilogy(t, np.maximum(e, 1e-9), lw=1.1, label=label)
    if target is not None:
        ax.axhline(target, ls="--", color="k", lw=1.0, label="setpoint")
    ax.set_ylabel("d2 [m]")
    ax.set_title("d2 with a payload the model does not know (recorded runs)")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right")
    ax2.set_ylabel("|e_d2| [m] (floored at 1e-9)")
    ax2.set_xlabel("t [s] from the setpoint")
    ax2.grid(alpha=0.3, which="both")
    ax2.set_xlim(left=-0.1)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def estimates_figure(results: Dict[str, dict], payload_kg: Optional[float], path: Path) -> Optional[Path]:
    rows = [(k, r) for k, r in results.items() if r.get("estimates") is not None]
    if not rows:
        return None
    fig, ax = plt.subplots(figsize=(9, 4.5))
    for label, r in rows:
        stamps, names, est, initial = r["estimates"]
        t = (stamps - r["run"].time_origin_ns()) * 1e-9
        for pname in ("m_lift_kg", "m_rad_kg"):
            if pname in names:
                i = names.index(pname)
                ax.plot(t, est[:, i] - initial[i], lw=1.3, label=f"{label}: {pname[:-3]} − model")
    if payload_kg is not None:
        ax.axhline(payload_kg, ls="--", color="k", lw=1.0, label=f"true payload {payload_kg:g} kg")
    ax.set_xlabel("t [s] from the setpoint")
    ax.set_ylabel("payload estimate [kg]")
    ax.set_title("What the adaptive law learns about the payload")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right")
    ax.set_xlim(left=-0.1)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def compare(runs: List[Tuple[str, Path]], out: Path, payload_kg: Optional[float] = None,
            ns: Optional[str] = None) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    results: Dict[str, dict] = {}
    for label, bag in runs:
        run = bagtools.load_run(bag, ns=ns)
        metrics = bagtools.step_metrics(run) if run.setpoints else {"joints": {}, "error": "no setpoint"}
        r = {"run": run, "metrics": metrics, "estimates": adaptive_estimates(bag, ns)}
        if r["estimates"] is not None:
            _, names, est, initial = r["estimates"]
            r["payload_estimate"] = {p: float(est[-1, names.index(p)] - initial[names.index(p)])
                                     for p in ("m_lift_kg", "m_rad_kg") if p in names}
        results[label] = r
    files = [d2_figure(results, out / "d2.png")]
    e = estimates_figure(results, payload_kg, out / "estimates.png")
    if e:
        files.append(e)
    (out / "comparison.md").write_text(markdown(results, payload_kg))
    summary = {k: {"bag": str(b), "metrics": bagtools.to_json(results[k]["metrics"]),
                   "payload_estimate": results[k].get("payload_estimate")} for k, b in runs}
    (out / "comparison.json").write_text(json.dumps({"payload_kg": payload_kg, "runs": summary}, indent=2) + "\n")
    files += [out / "comparison.md", out / "comparison.json"]
    return {"results": results, "files": files}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--run", action="append", required=True, metavar="LABEL=BAG",
                    help="a recorded run: label and rosbag2 directory (repeat)")
    ap.add_argument("--out", default="out/compare_modes")
    ap.add_argument("--payload-kg", type=float, default=None, help="the true payload, for the estimate figure")
    ap.add_argument("--ns", default=None)
    a = ap.parse_args(argv)
    runs = []
    for spec in a.run:
        label, sep, bag = spec.partition("=")
        if not sep or not label or not bag:
            print(f"compare_modes: --run wants LABEL=BAG, got {spec!r}", file=sys.stderr)
            return 2
        if not Path(bag).is_dir():
            print(f"compare_modes: --run {label}: {bag} is not a rosbag2 directory", file=sys.stderr)
            return 2
        runs.append((label, Path(bag)))
    if a.payload_kg is not None and not (np.isfinite(a.payload_kg) and a.payload_kg >= 0):
        print(f"compare_modes: --payload-kg must be finite and >= 0, got {a.payload_kg}", file=sys.stderr)
        return 2
    try:
        r = compare(runs, Path(a.out), a.payload_kg, a.ns)
    except Exception as e:  # unreadable bag
        print(f"compare_modes: {type(e).__name__}: {e}", file=sys.stderr)
        return 1
    for p in r["files"]:
        print(p)
    return 0


if __name__ == "__main__":
    sys.exit(main())
