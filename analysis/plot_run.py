#!/usr/bin/env python3
"""Plot one recorded run (a rosbag2 directory) and write its metrics.

Usage:
  analysis/plot_run.py BAG [--out DIR] [--ns /arm] [--setpoint N] [--tmin S] [--tmax S]

Writes to DIR (default BAG/../<bag name>_plots):
  position.png     joint positions vs time, setpoint target dashed (controller reference dotted)
  velocity.png     joint velocities vs time (controller reference velocity dotted)
  effort.png       commanded effort (joint_commands) and applied effort (joint_states)
  fuzzy_gains.png  scheduled K̂_P, K̂_D and ΔW1/ΔW2 per joint (when fuzzy_state was recorded)
  metrics.json     per-joint IAE, settling time, overshoot, peak/RMS effort, final error,
                   the controller's own IAE, loop jitter/latency (see analysis/bagtools.py)

Time is in seconds from the setpoint's start (the joint_states stamp at which the
controller applied it). Prints the metrics JSON path and a one-line summary per joint.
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

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bagtools  # noqa: E402

DPI = 110


def rel_s(run: bagtools.Run, stamp_ns: np.ndarray) -> np.ndarray:
    return (np.asarray(stamp_ns, dtype=np.int64) - run.time_origin_ns()) * 1e-9


def window(t: np.ndarray, tmin, tmax) -> np.ndarray:
    w = np.ones(len(t), dtype=bool)
    if tmin is not None:
        w &= t >= tmin
    if tmax is not None:
        w &= t <= tmax
    return w


def joint_label(name: str, what: str) -> str:
    u = bagtools.units(name)[what]
    return f"{name} [{u}]"


def setpoint_line(run: bagtools.Run, name: str, t_end: float):
    """(t, value) of the setpoint targets for ``name`` as a step line, or None."""
    ts, vs = [], []
    for sp in run.setpoints:
        if name in sp.target and sp.start_ns is not None:
            ts.append((sp.start_ns - run.time_origin_ns()) * 1e-9)
            vs.append(sp.target[name])
    if not ts:
        return None
    ts.append(max(t_end, ts[-1]))
    vs.append(vs[-1])
    return np.array(ts), np.array(vs)


def _finish(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def plot_series(run: bagtools.Run, what: str, out: Path, tmin=None, tmax=None, title="") -> Path:
    """position / velocity / effort per joint vs time."""
    js = run.joint_states
    names = run.joint_names
    fig, axes = plt.subplots(len(names), 1, figsize=(8, 2.3 * len(names) + 0.6), sharex=True, squeeze=False)
    cs = run.controller_state
    for ax, name in zip(axes[:, 0], names):
        t_end = 0.0
        if what == "effort":
            for series, lab, style in ((run.joint_commands, "commanded (joint_commands)", "-"),
                                       (js, "applied (joint_states)", "--")):
                if series is not None and series.has("effort", name):
                    t = rel_s(run, series.stamp_ns)
                    w = window(t, tmin, tmax)
                    ax.plot(t[w], series.col("effort", name)[w], style, lw=1.2, label=lab)
                    t_end = max(t_end, float(t[w][-1]) if w.any() else 0.0)
        elif js is not None:
            t = rel_s(run, js.stamp_ns)
            w = window(t, tmin, tmax)
            ax.plot(t[w], js.col(what, name)[w], lw=1.4, label=f"{what} (joint_states)")
            t_end = float(t[w][-1]) if w.any() else 0.0
            if cs is not None and name in cs.names and len(cs):
                tc = rel_s(run, cs.stamp_ns)
                wc = window(tc, tmin, tmax)
                ref = cs.col("reference_position" if what == "position" else "reference_velocity", name)
                if np.isfinite(ref[wc]).any():
                    ax.plot(tc[wc], ref[wc], ":", color="tab:green", lw=1.3, drawstyle="steps-post",
                            label="controller reference")
            if what == "position":
                sl = setpoint_line(run, name, t_end)
                if sl is not None:
                    ax.step(sl[0], sl[1], "--", where="post", color="k", lw=1.0, label="setpoint")
        if run.setpoints:
            ax.axvline(0.0, color="0.6", lw=0.8, ls=":")
        ax.set_ylabel(joint_label(name, what))
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    axes[-1, 0].set_xlabel("time from setpoint [s]" if run.setpoints else "time [s]")
    fig.suptitle(title or f"{what} — {run.path.name}", fontsize=11)
    return _finish(fig, out)


def plot_fuzzy(run: bagtools.Run, out: Path, tmin=None, tmax=None, title="") -> Path:
    fz = run.fuzzy
    # columns in the joint_states order when there is one (fuzzy_state is matched by name)
    names = [n for n in run.joint_names if n in fz.names] + [n for n in fz.names if n not in run.joint_names]
    fig, axes = plt.subplots(3, len(names), figsize=(3.6 * len(names) + 0.6, 7.2), sharex=True, squeeze=False)
    t = rel_s(run, fz.stamp_ns)
    w = window(t, tmin, tmax)
    for j, name in enumerate(names):
        axes[0, j].plot(t[w], fz.col("kp", name)[w], color="tab:blue")
        axes[0, j].set_title(name)
        axes[1, j].plot(t[w], fz.col("kd", name)[w], color="tab:orange")
        axes[2, j].plot(t[w], fz.col("dw1", name)[w], label=r"$\Delta W_1$ (→ $\hat K_P$)")
        axes[2, j].plot(t[w], fz.col("dw2", name)[w], "--", label=r"$\Delta W_2$ (→ $\hat K_D$)")
        axes[2, j].legend(fontsize=8, loc="best")
        axes[2, j].set_xlabel("time from setpoint [s]" if run.setpoints else "time [s]")
        for i in range(3):
            axes[i, j].grid(True, alpha=0.3)
            if run.setpoints:
                axes[i, j].axvline(0.0, color="0.6", lw=0.8, ls=":")
    axes[0, 0].set_ylabel(r"$\hat K_P$ [1/s$^2$]")
    axes[1, 0].set_ylabel(r"$\hat K_D$ [1/s]")
    axes[2, 0].set_ylabel(r"$\Delta W$ [–]")
    modes = sorted(set(fz.mode))
    fig.suptitle(title or f"scheduled gains ({', '.join(modes)}) — {run.path.name}", fontsize=11)
    return _finish(fig, out)


def summary_lines(metrics: dict):
    for name, m in metrics.get("joints", {}).items():
        st = m["settling_time_s"]
        yield (f"{name}: IAE {m['iae']:.5g} {m['units']['iae']}"
               + (f" ({m['iae_deg_s']:.4g} deg·s)" if "iae_deg_s" in m else "")
               + f", settling {'—' if st is None else f'{st:.3f} s'}, overshoot {m['overshoot_pct']:.2f} %"
               + f", final error {m['final_error']:.3g}")


def plot_run(bag, out=None, ns=None, setpoint=0, tmin=None, tmax=None) -> dict:
    """Load ``bag``, write the PNGs and metrics.json to ``out``; returns {"metrics":…, "files":[…]}."""
    bag = Path(bag)
    out = Path(out) if out else bag.parent / f"{bag.name}_plots"
    out.mkdir(parents=True, exist_ok=True)
    run = bagtools.load_run(bag, ns=ns)
    files = []
    if run.joint_states is not None or run.joint_commands is not None:
        for what in ("position", "velocity", "effort"):
            files.append(plot_series(run, what, out / f"{what}.png", tmin, tmax))
    if run.fuzzy is not None and len(run.fuzzy):
        files.append(plot_fuzzy(run, out / "fuzzy_gains.png", tmin, tmax))
    metrics = bagtools.step_metrics(run, setpoint_index=setpoint) if run.setpoints else \
        bagtools.step_metrics(run)
    metrics["files"] = [p.name for p in files]
    mpath = out / "metrics.json"
    mpath.write_text(json.dumps(bagtools.to_json(metrics), indent=2, ensure_ascii=False) + "\n")
    files.append(mpath)
    return {"metrics": metrics, "files": files, "run": run}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("bag", help="rosbag2 directory (metadata.yaml + .mcap)")
    ap.add_argument("--out", help="output directory (default: <bag>_plots beside the bag)")
    ap.add_argument("--ns", default=None, help="namespace of the nodes' topics, e.g. /arm (default: match by suffix)")
    ap.add_argument("--setpoint", type=int, default=0, help="which setpoint the metrics are for (default 0, the first)")
    ap.add_argument("--tmin", type=float, default=None, help="plot from this time [s from the setpoint]")
    ap.add_argument("--tmax", type=float, default=None, help="plot up to this time [s from the setpoint]")
    a = ap.parse_args(argv)
    if not Path(a.bag).is_dir():
        print(f"plot_run: {a.bag} is not a rosbag2 directory", file=sys.stderr)
        return 2
    try:
        r = plot_run(a.bag, a.out, a.ns, a.setpoint, a.tmin, a.tmax)
    except Exception as e:  # unreadable bag (rosbags' ReaderError), bad --setpoint, ambiguous topics
        print(f"plot_run: {type(e).__name__}: {e}", file=sys.stderr)
        return 1
    for p in r["files"]:
        print(p)
    for line in summary_lines(r["metrics"]):
        print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
