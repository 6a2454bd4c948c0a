#!/usr/bin/env python3
"""Compare a PD run with a fuzzy-PD run (two rosbag2 directories): the paper's Figs. 4–6
and a Markdown table.

Usage:
  analysis/compare_runs.py --pd BAG --fuzzy BAG [--out DIR] [--ns /arm] [--pd-ns NS] [--fuzzy-ns NS]
                           [--tmin S] [--tmax S] [--labels "optimal PD,optimal fuzzy PD"]

Writes to DIR (default out/compare):
  fig4_position.png   joint positions, PD vs fuzzy PD, one panel per joint, setpoint dashed
  fig5_effort.png     efforts (joint_commands, else joint_states effort)
  fig6_velocity.png   joint velocities
  comparison.md       per joint: IAE, settling time (2 %), overshoot, peak and RMS effort,
                      final error; per run: loop jitter p50/p99, latency p50/p99, missed cycles
  comparison.json     both runs' full metrics (analysis/bagtools.py step_metrics)

Both runs are put on one time axis: seconds from each run's setpoint start.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import bagtools  # noqa: E402
from plot_run import DPI, joint_label, rel_s, window  # noqa: E402

COLORS = ("tab:blue", "tab:red")
FIGS = (("position", "fig4_position.png", "Fig. 4 — joint positions"),
        ("effort", "fig5_effort.png", "Fig. 5 — control efforts"),
        ("velocity", "fig6_velocity.png", "Fig. 6 — joint velocities"))


def fmt(x, digits=4) -> str:
    if x is None:
        return "—"
    if isinstance(x, str):
        return x
    return f"{x:.{digits}g}"


def _effort_series(run: bagtools.Run, name: str):
    for s in (run.joint_commands, run.joint_states):
        if s is not None and len(s) and s.has("effort", name):
            return s
    return None


def comparison_figure(runs, labels, what: str, path: Path, title: str, tmin=None, tmax=None) -> Path:
    names = [n for n in runs[0].joint_names if any(n in r.joint_names for r in runs)]
    for r in runs[1:]:
        names += [n for n in r.joint_names if n not in names]
    fig, axes = plt.subplots(len(names), 1, figsize=(8, 2.4 * len(names) + 0.6), sharex=True, squeeze=False)
    for ax, name in zip(axes[:, 0], names):
        t_end = None
        for run, lab, col in zip(runs, labels, COLORS):
            s = _effort_series(run, name) if what == "effort" else run.joint_states
            if s is None or name not in s.names:
                continue
            t = rel_s(run, s.stamp_ns)
            w = window(t, tmin, tmax)
            ax.plot(t[w], s.col(what, name)[w], color=col, lw=1.4, label=lab)
            if w.any():
                t_end = float(t[w][-1]) if t_end is None else max(t_end, float(t[w][-1]))
        if what == "position":
            targets = [r.setpoints[0].target.get(name) for r in runs if r.setpoints]
            targets = [v for v in targets if v is not None]
            if targets and t_end is not None:
                t0 = 0.0 if tmin is None else max(tmin, 0.0)
                for k, v in enumerate(dict.fromkeys(targets)):
                    ax.plot([t0, t_end], [v, v], "--", color="k", lw=1.0, label="setpoint" if k == 0 else None)
        ax.set_ylabel(joint_label(name, what))
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    axes[-1, 0].set_xlabel("time from setpoint [s]")
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def markdown_table(metrics, labels, bags) -> str:
    lines = ["# PD vs fuzzy PD", ""]
    for lab, bag, m in zip(labels, bags, metrics):
        sp = m.get("setpoint") or {}
        lines.append(f"- **{lab}**: `{bag}` — mode `{(m.get('loop') or {}).get('mode') or '?'}`, "
                     f"{m.get('samples', 0)} joint states over {fmt(m.get('window_s'))} s after the setpoint "
                     f"(start from {sp.get('start_source', '?')})")
    lines += ["", "Per joint, from joint_states after the setpoint: IAE = ∫|e| dt (trapezoid over the "
              "header stamps; θ1 also in deg·s), settling time = last entry into ±2 % of the step, "
              "overshoot in % of the step, peak and RMS effort from joint_commands.", ""]
    lines.append("| joint | controller | IAE | settling time [s] | overshoot [%] | peak effort | RMS effort | final error |")
    lines.append("|---|---|---|---|---|---|---|---|")
    joints = []
    for m in metrics:
        joints += [j for j in m.get("joints", {}) if j not in joints]
    for j in joints:
        for lab, m in zip(labels, metrics):
            jm = m.get("joints", {}).get(j)
            if jm is None:
                lines.append(f"| {j} | {lab} | — | — | — | — | — | — |")
                continue
            u = jm["units"]
            iae = f"{fmt(jm['iae'])} {u['iae']}"
            if "iae_deg_s" in jm:
                iae += f" ({fmt(jm['iae_deg_s'])} deg·s)"
            pe = "—" if jm["peak_effort"] is None else f"{fmt(jm['peak_effort'])} {u['effort']}"
            re_ = "—" if jm["rms_effort"] is None else f"{fmt(jm['rms_effort'])} {u['effort']}"
            lines.append(f"| {j} | {lab} | {iae} | {fmt(jm['settling_time_s'])} | {fmt(jm['overshoot_pct'])} | "
                         f"{pe} | {re_} | {fmt(jm['final_error'], 3)} {u['position']} |")
    lines.append("| Σ (SI) | " + " / ".join(labels) + " | "
                 + " / ".join(fmt(m.get("iae_sum_si")) for m in metrics) + " | | | | | |")
    lines += ["", "Control loop (last `/diagnostics` status of the controller in each bag):", "",
              "| controller | mode | jitter p50 [µs] | jitter p99 [µs] | latency p50 [µs] | latency p99 [µs] | missed cycles | cycles |",
              "|---|---|---|---|---|---|---|---|"]
    for lab, m in zip(labels, metrics):
        lp = m.get("loop") or {}
        lines.append(f"| {lab} | {lp.get('mode') or '—'} | {fmt(lp.get('jitter_p50_us'))} | {fmt(lp.get('jitter_p99_us'))} | "
                     f"{fmt(lp.get('latency_p50_us'))} | {fmt(lp.get('latency_p99_us'))} | "
                     f"{fmt(lp.get('missed_cycles'), 12)} | {fmt(lp.get('cycles'), 12)} |")
    ctrl = [(lab, j, jm) for lab, m in zip(labels, metrics) for j, jm in m.get("joints", {}).items()
            if jm.get("controller_iae") is not None]
    if ctrl:
        lines += ["", "IAE cross-check against the controller's own `iae_<joint>` (diagnostics):", "",
                  "| controller | joint | from the bag | controller | difference [%] |", "|---|---|---|---|---|"]
        for lab, j, jm in ctrl:
            d = jm.get("iae_rel_diff")
            lines.append(f"| {lab} | {j} | {fmt(jm['iae_at_diag'])} | {fmt(jm['controller_iae'])} | "
                         f"{'—' if d is None else f'{100 * d:.3f}'} |")
    return "\n".join(lines) + "\n"


def compare(pd_bag, fuzzy_bag, out, pd_ns=None, fuzzy_ns=None, tmin=None, tmax=None,
            labels=("optimal PD", "optimal fuzzy PD")) -> dict:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    bags = [Path(pd_bag), Path(fuzzy_bag)]
    runs = [bagtools.load_run(bags[0], ns=pd_ns), bagtools.load_run(bags[1], ns=fuzzy_ns)]
    for r, b in zip(runs, bags):
        if r.joint_states is None or not r.setpoints:
            raise ValueError(f"{b}: needs joint_states and a setpoint (rpp_controller/joint_trajectory)")
    metrics = [bagtools.step_metrics(r) for r in runs]
    if tmin is None:
        tmin = -0.1
    files = [comparison_figure(runs, labels, what, out / fn, f"{title}: {labels[0]} vs {labels[1]}", tmin, tmax)
             for what, fn, title in FIGS]
    md = out / "comparison.md"
    md.write_text(markdown_table(metrics, labels, bags))
    js = out / "comparison.json"
    js.write_text(json.dumps(bagtools.to_json({"labels": list(labels), "pd": metrics[0], "fuzzy_pd": metrics[1],
                                                "files": [p.name for p in files] + [md.name]}),
                             indent=2, ensure_ascii=False) + "\n")
    return {"metrics": metrics, "files": files + [md, js]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pd", required=True, help="rosbag2 directory of the PD run")
    ap.add_argument("--fuzzy", required=True, help="rosbag2 directory of the fuzzy-PD run")
    ap.add_argument("--out", default="out/compare", help="output directory (default out/compare)")
    ap.add_argument("--ns", default=None, help="namespace of both runs' topics (default: match by suffix)")
    ap.add_argument("--pd-ns", default=None, help="namespace of the PD run (overrides --ns)")
    ap.add_argument("--fuzzy-ns", default=None, help="namespace of the fuzzy-PD run (overrides --ns)")
    ap.add_argument("--tmin", type=float, default=None, help="plot from this time [s from the setpoint] (default -0.1)")
    ap.add_argument("--tmax", type=float, default=None, help="plot up to this time [s from the setpoint]")
    ap.add_argument("--labels", default="optimal PD,optimal fuzzy PD", help="two comma-separated legend labels")
    a = ap.parse_args(argv)
    labels = tuple(s.strip() for s in a.labels.split(","))
    if len(labels) != 2:
        ap.error("--labels takes two comma-separated labels")
    try:
        r = compare(a.pd, a.fuzzy, a.out, a.pd_ns or a.ns, a.fuzzy_ns or a.ns, a.tmin, a.tmax, labels)
    except Exception as e:  # unreadable bag (rosbags' ReaderError), missing topics
        print(f"compare_runs: {type(e).__name__}: {e}", file=sys.stderr)
        return 1
    for p in r["files"]:
        print(p)
    return 0


if __name__ == "__main__":
    sys.exit(main())
