"""Shared helpers of the node tests (test_nodes, test_safety, test_bad_input, test_ros_args).

A ``Peer`` is the test's side of the bus: an ``rpp_bus.Bus`` (cyclonedds backend, the
test's own domain, loopback) plus recorders that keep every received sample with its
arrival time (``time.monotonic()`` when it was taken from the reader), so waits and
detection times can be measured. Everything here is bounded in time: every ``wait_*``
takes a timeout and fails the test (``AssertionError`` with what was seen) when it passes.

Node processes are started through the conftest ``spawn`` fixture (own process group,
killed at teardown even on failure); ``controller_cmd``/``sim_cmd`` only build argv.
"""
from __future__ import annotations

import csv
import json
import math
import os
import signal
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Dict, Iterable, List, Optional, Sequence, Tuple

REPO_ROOT = Path(__file__).resolve().parents[2]
TUNED_GAINS = REPO_ROOT / "launch_scripts" / "config" / "tuned_fuzzy_pd.yaml"

JOINTS = ["theta1", "d2", "d3"]
# Table 4 of the paper: initial position (the sim's default) and the step target.
INITIAL = [math.radians(30.0), 0.1, 0.5]
TARGET = [math.radians(10.0), 0.5, 1.0]
TOL = 2e-3

JS = "sensor_msgs/msg/JointState"
JT = "trajectory_msgs/msg/JointTrajectory"
CS = "control_msgs/msg/JointTrajectoryControllerState"
FZ = "rpp_msgs/msg/FuzzyPdState"
DA = "diagnostic_msgs/msg/DiagnosticArray"
CLOCK = "rosgraph_msgs/msg/Clock"

# controller-side env: INFO from our crate (so "setpoint accepted" can be seen), DDS quiet
INFO_LOG = "info,rustdds=error,ros2_client=error"


# ----------------------------------------------------------------------------------------
# command lines

def ros_cmd(exe: os.PathLike, *ros_args: str, params: Optional[Dict[str, Any]] = None) -> List[str]:
    """``[exe, "--ros-args", *ros_args, -p k:=v ...]``."""
    cmd = [str(exe), "--ros-args", *[str(a) for a in ros_args]]
    for k, v in (params or {}).items():
        cmd += ["-p", f"{k}:={param_text(v)}"]
    return cmd


def param_text(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (list, tuple)):
        return "[" + ",".join(param_text(x) for x in v) + "]"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def with_env(env: Dict[str, str], **kw: str) -> Dict[str, str]:
    e = dict(env)
    e.update(kw)
    return e


# ----------------------------------------------------------------------------------------
# messages

def stamp_ns(header_stamp: Any) -> int:
    return int(header_stamp.sec) * 1_000_000_000 + int(header_stamp.nanosec)


def stamp_s(header_stamp: Any) -> float:
    return stamp_ns(header_stamp) * 1e-9


def by_name(names: Sequence[str], values: Sequence[float]) -> Dict[str, float]:
    vals = list(values)
    return {n: float(vals[i]) for i, n in enumerate(names) if i < len(vals)}


def ordered(names: Sequence[str], values: Sequence[float], joints: Sequence[str] = JOINTS) -> List[float]:
    d = by_name(list(names), values)
    return [d.get(j, math.nan) for j in joints]


def trajectory(names: Sequence[str], positions: Sequence[float], t: float = 0.0, **extra: Any) -> Dict[str, Any]:
    """Fields of a one-point JointTrajectory (a step when t == 0)."""
    sec = int(math.floor(t))
    point = {"positions": [float(p) for p in positions],
             "time_from_start": {"sec": sec, "nanosec": int(round((t - sec) * 1e9))}}
    point.update(extra)
    return {"header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""},
            "joint_names": list(names), "points": [point]}


@dataclass
class Diag:
    t: float                    # arrival (monotonic)
    name: str
    level: int
    message: str
    values: Dict[str, str]
    stamp: float = 0.0          # header.stamp: the node's wall clock when it published
    wall: float = 0.0           # arrival (time.time())

    def num(self, key: str) -> float:
        return float(self.values[key])


def _level(v: Any) -> int:
    if isinstance(v, (bytes, bytearray)):
        return v[0] if v else 0
    return int(v)


# ----------------------------------------------------------------------------------------
# the test's peer on the bus

class Peer:
    """Recorders on a Bus. ``rec[key]`` is a list of ``(arrival, msg)``."""

    def __init__(self, bus):
        self.bus = bus
        self.rec: Dict[str, List[Tuple[float, Any]]] = {}
        self.diags: List[Diag] = []
        self.subs: Dict[str, Any] = {}

    # --- subscriptions -----------------------------------------------------------------
    def listen(self, key: str, topic: str, type_name: str, reliable: bool = False, depth: int = 100):
        buf = self.rec.setdefault(key, [])

        def cb(m, buf=buf):
            buf.append((time.monotonic(), m))
        self.subs[key] = self.bus.subscription(topic, type_name, cb, reliable=reliable, depth=depth)
        return self.subs[key]

    def listen_diagnostics(self):
        def cb(m):
            now, wall = time.monotonic(), time.time()
            st = stamp_s(m.header.stamp)
            for s in m.status:
                self.diags.append(Diag(now, str(s.name), _level(s.level), str(s.message),
                                       {str(kv.key): str(kv.value) for kv in s.values}, st, wall))
        self.subs["diagnostics"] = self.bus.subscription("/diagnostics", DA, cb, reliable=False, depth=50)
        return self.subs["diagnostics"]

    def listen_standard(self, node: str = "rpp_controller", commands: bool = False,
                        controller_state: bool = True, fuzzy: bool = True):
        self.listen("js", "joint_states", JS)
        if commands:
            self.listen("cmd", "joint_commands", JS)
        if controller_state:
            self.listen("cs", f"{node}/controller_state", CS)
        if fuzzy:
            self.listen("fz", f"{node}/fuzzy_state", FZ)
        self.listen_diagnostics()

    # --- spinning and waiting ----------------------------------------------------------
    def spin(self, seconds: float) -> None:
        self.bus.spin_for(seconds)

    def wait(self, pred: Callable[[], Any], timeout: float, what: str,
             on_fail: Optional[Callable[[], str]] = None, poll: float = 0.005) -> Any:
        """Spin until ``pred()`` is truthy (returned) or fail after ``timeout`` s."""
        deadline = time.monotonic() + timeout
        while True:
            self.bus.spin_once(0.0)
            v = pred()
            if v:
                return v
            left = deadline - time.monotonic()
            if left <= 0:
                extra = on_fail() if on_fail else self.summary()
                raise AssertionError(f"timed out after {timeout} s waiting for {what}; {extra}")
            self.bus.spin_once(min(poll, left))

    def summary(self) -> str:
        counts = {k: len(v) for k, v in self.rec.items()}
        last = {}
        for d in reversed(self.diags):
            last.setdefault(d.name, d)
        ds = {n: {"message": d.message, **{k: d.values.get(k) for k in
                                           ("watchdog", "rejected_inputs", "last_rejection", "cycles")
                                           if k in d.values}} for n, d in last.items()}
        return f"received {counts}, last diagnostics {ds}"

    def clear(self, *keys: str) -> None:
        for k in keys or list(self.rec):
            self.rec[k].clear()

    def last(self, key: str) -> Any:
        buf = self.rec.get(key) or []
        return buf[-1][1] if buf else None

    def count(self, key: str) -> int:
        return len(self.rec.get(key) or [])

    def since(self, key: str, t: float) -> List[Tuple[float, Any]]:
        return [(a, m) for a, m in self.rec.get(key, []) if a >= t]

    # --- diagnostics -------------------------------------------------------------------
    def diag_last(self, name: str, after: float = -math.inf) -> Optional[Diag]:
        for d in reversed(self.diags):
            if d.name == name and d.t >= after:
                return d
        return None

    def wait_diag(self, name: str, pred: Callable[[Diag], bool], timeout: float, what: str,
                  after: float = -math.inf) -> Diag:
        """The first diagnostics status ``name`` arriving at/after ``after`` with ``pred``."""
        start = [0]

        def check():
            for i in range(start[0], len(self.diags)):
                d = self.diags[i]
                if d.name == name and d.t >= after and pred(d):
                    return d
            start[0] = len(self.diags)
            return None

        def fail():
            d = self.diag_last(name)
            names = sorted({x.name for x in self.diags})
            return (f"last {name!r}: {None if d is None else (d.message, d.values)}; "
                    f"status names seen: {names}")
        return self.wait(check, timeout, f"diagnostics {name!r}: {what}", on_fail=fail)

    # --- arm state ---------------------------------------------------------------------
    def positions(self) -> Optional[List[float]]:
        m = self.last("js")
        return None if m is None else ordered(list(m.name), list(m.position))

    def wait_settled(self, target: Sequence[float], timeout: float, tol: float = TOL,
                     hold: float = 0.3) -> float:
        """Wait until every joint stays within ``tol`` of ``target`` for ``hold`` s of
        arrivals; returns the arrival time it entered the band for good."""
        since = [None]
        idx = [0]

        def check():
            buf = self.rec["js"]
            for i in range(idx[0], len(buf)):
                a, m = buf[i]
                q = ordered(list(m.name), list(m.position))
                if all(abs(x - y) <= tol for x, y in zip(q, target)):
                    if since[0] is None:
                        since[0] = a
                else:
                    since[0] = None
            idx[0] = len(buf)
            return since[0] is not None and time.monotonic() - since[0] >= hold

        def fail():
            q = self.positions()
            return f"last positions {q}, target {list(target)}; {self.summary()}"
        self.wait(check, timeout, f"the arm to settle within {tol} of {list(target)}", on_fail=fail)
        return since[0]


def assert_alive(*procs) -> None:
    for p in procs:
        rc = p.popen.poll()
        assert rc is None, f"{p.name} exited with {rc}:\n{p.log()}"


def wait_log(proc, text: str, timeout: float, stream: str = "stderr") -> None:
    """Wait until ``text`` appears in the process' stderr (or stdout)."""
    deadline = time.monotonic() + timeout
    while True:
        out = proc.stderr() if stream == "stderr" else proc.stdout()
        if text in out:
            return
        if proc.popen.poll() is not None:
            raise AssertionError(f"{proc.name} exited (rc {proc.popen.poll()}) before logging {text!r}:\n{proc.log()}")
        if time.monotonic() > deadline:
            raise AssertionError(f"{proc.name} did not log {text!r} within {timeout} s:\n{proc.log()}")
        time.sleep(0.02)


def signal_proc(proc, sig: int) -> None:
    """Signal one spawned process (its leader pid, not a name pattern)."""
    os.kill(proc.pid, sig)


def kill_and_reap(proc, timeout: float = 5.0) -> None:
    os.kill(proc.pid, signal.SIGKILL)
    proc.popen.wait(timeout=timeout)


# ----------------------------------------------------------------------------------------
# parameters (Cyclone-mapping client of tests/py/param_client.py)

def param_client(node_fqn: str, domain_id: int, timeout: float = 10.0, poll_s: float = 0.01):
    import param_client as pc
    return pc.ParamClient(node_fqn, domain=domain_id, timeout=timeout, poll_s=poll_s)


# ----------------------------------------------------------------------------------------
# offline reference

_offline_cache: Dict[Tuple[str, ...], Tuple[dict, Dict[str, List[float]]]] = {}


def offline_episode(rpp_tune: os.PathLike, out_dir: Path, gains: Path = TUNED_GAINS,
                    extra: Sequence[str] = ()) -> Tuple[dict, Dict[str, List[float]]]:
    """Run ``rpp_tune evaluate --preset default --gains G --trace CSV``: (metrics JSON,
    columns of the trace as lists of floats parsed with float(), bit-exact)."""
    key = (str(rpp_tune), str(gains), *extra)
    if key in _offline_cache:
        return _offline_cache[key]
    trace = Path(out_dir) / "offline_trace.csv"
    r = subprocess.run([str(rpp_tune), "evaluate", "--preset", "default", "--gains", str(gains),
                        "--trace", str(trace), *extra], capture_output=True, text=True, timeout=60,
                       cwd=str(REPO_ROOT))
    assert r.returncode == 0, f"rpp_tune evaluate failed ({r.returncode}): {r.stderr}"
    metrics = json.loads(r.stdout)
    cols: Dict[str, List[float]] = {}
    with open(trace, newline="") as f:
        rd = csv.reader(f)
        header = next(rd)
        for h in header:
            cols[h] = []
        for row in rd:
            for h, v in zip(header, row):
                cols[h].append(float(v))
    _offline_cache[key] = (metrics, cols)
    return metrics, cols


def iae(samples: Iterable[Tuple[float, Sequence[float]]], target: Sequence[float], t0: float,
        t_end: float) -> List[float]:
    """Trapezoidal integral of |target - q| over (stamp, q) samples with t0 <= stamp <= t_end
    (what send_setpoint.py integrates; rpp_tune's metrics use the same trapezoid)."""
    out = [0.0] * len(target)
    prev_t, prev_e = None, None
    for t, q in samples:
        if t < t0 - 1e-12 or t > t_end + 1e-12:
            continue
        e = [abs(a - b) for a, b in zip(target, q)]
        if prev_t is not None:
            dt = t - prev_t
            if dt <= 0:
                continue
            for i in range(len(out)):
                out[i] += 0.5 * (e[i] + prev_e[i]) * dt
        prev_t, prev_e = t, e
    return out
