#!/usr/bin/env python3
"""Live monitor of an rpp_control arm: joints, errors, efforts, scheduled gains, loop stats.

Subscribes (best effort, so it matches any publisher and never slows one down) to, under
``--ns``: ``joint_states``, ``rpp_controller/controller_state``,
``rpp_controller/fuzzy_state`` and ``/diagnostics``, and prints a compact table at
``--rate`` Hz (default 5) until Ctrl-C or ``--duration``.

``--once`` waits (at most ``--timeout`` s) for the first joint state, gathers the other
topics for up to ``--gather`` s more, prints one snapshot and exits: 0 if joint states
arrived, 1 if not. ``--json`` prints snapshots as JSON objects (one a line).

Examples:
  monitor.py --ns /arm
  monitor.py --once --json --timeout 5

The rclpy backend is used when rclpy is importable, else cyclonedds; ROS_DOMAIN_ID and
ROS_AUTOMATIC_DISCOVERY_RANGE are honoured.
"""
from __future__ import annotations

import argparse
import collections
import json
import math
import os
import signal
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

TOPICS = [
    ("joint_states", "joint_states", "sensor_msgs/msg/JointState"),
    ("controller_state", "rpp_controller/controller_state", "control_msgs/msg/JointTrajectoryControllerState"),
    ("fuzzy_state", "rpp_controller/fuzzy_state", "rpp_msgs/msg/FuzzyPdState"),
    ("diagnostics", "/diagnostics", "diagnostic_msgs/msg/DiagnosticArray"),
]
LEVELS = {0: "OK", 1: "WARN", 2: "ERROR", 3: "STALE"}
RATE_WINDOW_S = 2.0


def _round(v, nd=2):
    return None if v is None else round(v, nd)


def _level(v) -> int:
    if isinstance(v, (bytes, bytearray)):
        return v[0] if v else 0
    return int(v)


def _by_name(names, values) -> dict:
    vals = list(values)
    return {n: float(vals[i]) for i, n in enumerate(names) if i < len(vals)}


class State:
    def __init__(self):
        self.t0 = time.monotonic()
        self.count = {k: 0 for k, _, _ in TOPICS}
        self.first = {k: None for k, _, _ in TOPICS}
        self.last = {k: None for k, _, _ in TOPICS}
        self.arrivals = {k: collections.deque(maxlen=20000) for k, _, _ in TOPICS}
        self.joints: list = []
        self.js: dict = {}
        self.cs: dict = {}
        self.fz: dict = {}
        self.diag: dict = {}

    def _tick(self, key):
        now = time.monotonic()
        self.count[key] += 1
        if self.first[key] is None:
            self.first[key] = now
        self.last[key] = now
        arr = self.arrivals[key]
        arr.append(now)
        while arr and now - arr[0] > RATE_WINDOW_S:
            arr.popleft()

    def _add_joints(self, names):
        for n in names:
            if n not in self.joints:
                self.joints.append(n)

    def on_js(self, m):
        self._tick("joint_states")
        names = list(m.name)
        self._add_joints(names)
        stamp = float(m.header.stamp.sec) + float(m.header.stamp.nanosec) * 1e-9
        self.js = {"stamp": stamp, "position": _by_name(names, m.position),
                   "velocity": _by_name(names, m.velocity), "effort": _by_name(names, m.effort)}

    def on_cs(self, m):
        self._tick("controller_state")
        names = list(m.joint_names)
        self._add_joints(names)
        self.cs = {"reference": _by_name(names, m.reference.positions),
                   "error": _by_name(names, m.error.positions),
                   "output": _by_name(names, m.output.effort)}

    def on_fz(self, m):
        self._tick("fuzzy_state")
        names = list(m.joint_names)
        self._add_joints(names)
        sat = list(m.saturated)
        self.fz = {"mode": str(m.mode), "kp": _by_name(names, m.kp), "kd": _by_name(names, m.kd),
                   "dw1": _by_name(names, m.dw1), "dw2": _by_name(names, m.dw2),
                   "saturated": {n: bool(sat[i]) for i, n in enumerate(names) if i < len(sat)}}

    def on_diag(self, m):
        self._tick("diagnostics")
        for s in m.status:
            self.diag[str(s.name)] = {"level": _level(s.level), "message": str(s.message),
                                      "hardware_id": str(s.hardware_id),
                                      "values": {str(kv.key): str(kv.value) for kv in s.values}}

    def rate(self, key):
        """Arrival rate over the last RATE_WINDOW_S seconds (None until it can be told)."""
        arr, now = self.arrivals[key], time.monotonic()
        if self.last[key] is None or now - self.last[key] > RATE_WINDOW_S:
            return 0.0 if self.count[key] else None
        span = max(now, arr[-1]) - self.first[key] if self.first[key] > now - RATE_WINDOW_S else RATE_WINDOW_S
        if span < 0.5:
            return None
        return len(arr) / span

    def snapshot(self) -> dict:
        joints = {}
        for j in self.joints:
            row = {}
            for k in ("position", "velocity", "effort"):
                if j in self.js.get(k, {}):
                    row[k] = self.js[k][j]
            for k in ("reference", "error", "output"):
                if j in self.cs.get(k, {}):
                    row[k] = self.cs[k][j]
            for k in ("kp", "kd", "dw1", "dw2", "saturated"):
                if j in self.fz.get(k, {}):
                    row[k] = self.fz[k][j]
            joints[j] = row
        return {"t": round(time.monotonic() - self.t0, 3), "joints": joints,
                "stamp": self.js.get("stamp"), "mode": self.fz.get("mode"),
                "topics": {k: {"count": self.count[k], "rate_hz": _round(self.rate(k))} for k, _, _ in TOPICS},
                "diagnostics": self.diag}


def _f(v, width=10, prec=4) -> str:
    if v is None:
        return "-".rjust(width)
    if isinstance(v, bool):
        return ("SAT" if v else "-").rjust(width)
    if isinstance(v, float) and (abs(v) >= 1e5 or (0 < abs(v) < 1e-3)):
        return f"{v:.{max(1, prec - 2)}e}".rjust(width)
    return f"{v:.{prec}f}".rjust(width)


def render(snap: dict, header: str) -> str:
    cols = [("position", "pos"), ("velocity", "vel"), ("effort", "effort"), ("reference", "ref"),
            ("error", "error"), ("kp", "Kp"), ("kd", "Kd"), ("dw1", "dW1"), ("dw2", "dW2"), ("saturated", "sat")]
    lines = [f"{header}  t={snap['t']:.1f}s  stamp={_f(snap['stamp'], 0, 3).strip()}  mode={snap['mode'] or '-'}",
             "joint".ljust(10) + "".join(h.rjust(10) for _, h in cols)]
    for j, row in snap["joints"].items():
        lines.append(j[:10].ljust(10) + "".join(_f(row.get(k)) for k, _ in cols))
    if not snap["joints"]:
        lines.append("(no joint data yet)")
    lines.append("topics: " + " | ".join(
        f"{k} {'-' if v['rate_hz'] is None else format(v['rate_hz'], '.1f')} Hz ({v['count']})"
        for k, v in snap["topics"].items()))
    for name, d in sorted(snap["diagnostics"].items()):
        kv = " ".join(f"{k}={v}" for k, v in d["values"].items())
        lines.append(f"  [{LEVELS.get(d['level'], d['level'])}] {name}: {d['message']}  {kv}".rstrip())
    return "\n".join(lines)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="monitor.py", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog=__doc__.split("\n\n", 1)[1])
    p.add_argument("--ns", default="/", help="namespace of the nodes (default /)")
    p.add_argument("--rate", type=float, default=5.0, help="table refresh rate in Hz (default 5)")
    p.add_argument("--duration", type=float, default=0.0, metavar="S",
                   help="stop after S seconds (default 0: until Ctrl-C)")
    p.add_argument("--once", action="store_true", help="print one snapshot once data arrived, then exit")
    p.add_argument("--timeout", type=float, default=10.0, metavar="S",
                   help="with --once: how long to wait for the first joint state (default 10)")
    p.add_argument("--gather", type=float, default=1.2, metavar="S",
                   help="with --once: after the first joint state, wait up to S s for the other topics (default 1.2)")
    p.add_argument("--json", action="store_true", help="print snapshots as JSON (one object a line)")
    p.add_argument("--backend", choices=("auto", "rclpy", "cyclonedds"), default=None,
                   help="bus backend (default auto: rclpy if importable, else cyclonedds)")
    p.add_argument("--domain-id", type=int, default=None, help="DDS domain (default $ROS_DOMAIN_ID or 0)")
    return p


def main(argv=None) -> int:
    parser = build_parser()
    a = parser.parse_args(argv)
    for name, v, lo in (("--rate", a.rate, 0.0), ("--timeout", a.timeout, 0.0)):
        if not math.isfinite(v) or v <= lo:
            parser.error(f"argument {name}: must be > 0, got {v}")
    for name, v in (("--duration", a.duration), ("--gather", a.gather)):
        if not math.isfinite(v) or v < 0:
            parser.error(f"argument {name}: must be >= 0, got {v}")
    from rpp_bus import Bus, BusError, normalize_namespace
    try:
        ns = normalize_namespace(a.ns)
    except BusError as e:
        parser.error(f"argument --ns: {e}")
    try:
        bus = Bus(f"rpp_monitor_{os.getpid()}", namespace=ns, domain_id=a.domain_id, backend=a.backend)
    except BusError as e:
        print(f"monitor: {e}", file=sys.stderr)
        return 1
    note = f" ({bus.fallback_reason})" if bus.fallback_reason else ""
    print(f"monitor: backend {bus.describe()}{note}", file=sys.stderr, flush=True)

    st = State()
    handlers = {"joint_states": st.on_js, "controller_state": st.on_cs,
                "fuzzy_state": st.on_fz, "diagnostics": st.on_diag}
    stop = {"flag": False}

    def on_signal(signum, frame):
        stop["flag"] = True
    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)

    header = f"rpp monitor  ns={ns}  backend={bus.backend}"
    try:
        for key, topic, typ in TOPICS:
            try:
                bus.subscription(topic, typ, handlers[key], reliable=False, depth=10)
            except BusError as e:     # e.g. rpp_msgs not built for rclpy: monitor the rest
                print(f"monitor: not watching {topic}: {e}", file=sys.stderr)

        if a.once:
            deadline = time.monotonic() + a.timeout
            while not stop["flag"] and st.count["joint_states"] == 0 and time.monotonic() < deadline:
                bus.spin_once(min(0.05, max(0.0, deadline - time.monotonic())))
            if st.count["joint_states"]:
                gather_end = min(time.monotonic() + a.gather, deadline + a.gather)
                while (not stop["flag"] and time.monotonic() < gather_end
                       and any(st.count[k] == 0 for k, _, _ in TOPICS)):
                    bus.spin_once(min(0.05, max(0.0, gather_end - time.monotonic())))
                bus.spin_once(0.0)
            snap = st.snapshot()
            print(json.dumps(snap) if a.json else render(snap, header), flush=True)
            if not st.count["joint_states"]:
                print(f"monitor: no joint_states on {bus.resolve('joint_states')} within {a.timeout} s",
                      file=sys.stderr)
                return 1
            return 0

        period = 1.0 / a.rate
        end = time.monotonic() + a.duration if a.duration > 0 else math.inf
        next_print = time.monotonic()
        clear = sys.stdout.isatty() and not a.json
        while not stop["flag"] and time.monotonic() < end:
            bus.spin_once(max(0.0, min(0.05, next_print - time.monotonic())))
            if time.monotonic() >= next_print:
                snap = st.snapshot()
                out = json.dumps(snap) if a.json else render(snap, header)
                print(("\x1b[H\x1b[2J" if clear else "") + out + ("" if clear or a.json else "\n"), flush=True)
                next_print += period
                if next_print < time.monotonic():
                    next_print = time.monotonic() + period
        return 0
    finally:
        bus.close()


if __name__ == "__main__":
    sys.exit(main())
