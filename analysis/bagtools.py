"""Load an rpp_control rosbag2 run into plain numpy arrays and compute step-response metrics.

Bags are read with the ``rosbags`` library (PyPI): ``rosbags.rosbag2.Reader`` and a
ROS 2 Jazzy typestore (``get_typestore(Stores.ROS2_JAZZY)``). Types the Jazzy store does
not ship (``control_msgs/msg/JointTrajectoryControllerState``, our ``rpp_msgs/msg/FuzzyPdState``)
are registered from the definition the bag itself embeds (MCAP ``ros2msg`` schema / the
connection's message definition) and, failing that, from the repository's ``.msg`` text
(``msgs/msg/`` and ``msgs/ros2_std/``).

    run = load_run("path/to/bag_dir", ns="/arm")      # ns optional: topics matched by suffix
    run.joint_states.col("position", "theta1")        # numpy array, one value per message
    run.joint_states.stamp_ns, run.joint_states.log_ns
    run.setpoints[0].target                            # {"theta1": 0.1745, ...}
    run.fuzzy.kp                                       # (N, J) array, columns = run.fuzzy.names
    run.diagnostics_last()                             # {status name: {key: value}}
    m = step_metrics(run)                              # dict, see METRICS below (JSON-ready)

METRICS (per joint, from joint_states after the setpoint; e = q − q* with q* the target):

* ``iae``: ∫|e| dt, trapezoid rule over the joint_states header stamps from the first
  sample stamped at or after the setpoint start to the end of the window (the next
  setpoint or the end of the bag); SI (rad·s or m·s); revolute joints also ``iae_deg_s``.
  This is the rule the controller uses for its own ``iae_<joint>`` diagnostics value.
* ``settling_time_s``: time from the setpoint start until |e| enters, for the last time,
  the band 2 % × |q* − q0| (q0 = position of the last sample stamped at or before the
  start), linearly interpolated between the last sample outside and the first inside;
  0 if never outside, ``None`` if still outside at the last sample or the step is 0.
* ``overshoot_pct``: 100 × max(0, max_t sign(q* − q0)·(q − q*)) / |q* − q0|.
* ``peak_effort``: max |u|; ``rms_effort``: sqrt(∫u² dt / T) (trapezoid over the stamps),
  u from ``joint_commands`` effort (stamp = the state it answers), or from ``joint_states``
  effort when no command carries that joint; N·m or N.
* ``final_error``: e at the last sample of the window.
* ``iae_tracking``: ∫|error| dt over ``controller_state`` error.positions (q − reference) in the
  window, the same rule; equals ``iae`` for a step, and is the tracking IAE for a timed move
  (exact only when controller_state is published every cycle).
* ``controller_iae`` / ``iae_at_diag`` / ``iae_rel_diff``: the controller's own value from
  the last ``/diagnostics`` "…: control loop" status logged inside the window, our IAE over
  the samples logged up to that message, and their relative difference.

Loop figures (``loop``): jitter/latency p50/p99 (µs), missed_cycles, cycles, mode from the
last controller diagnostics status in the bag.
"""
from __future__ import annotations

import math
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, Iterable, List, Optional, Sequence, Tuple

import numpy as np

REPO = Path(__file__).resolve().parents[1]
MSG_DIRS = [REPO / "msgs" / "msg", REPO / "msgs" / "ros2_std"]

TOPIC_JOINT_STATES = "joint_states"
TOPIC_JOINT_COMMANDS = "joint_commands"
TOPIC_TRAJECTORY = "rpp_controller/joint_trajectory"
TOPIC_CONTROLLER_STATE = "rpp_controller/controller_state"
TOPIC_FUZZY_STATE = "rpp_controller/fuzzy_state"
TOPIC_DIAGNOSTICS = "/diagnostics"
TOPIC_CLOCK = "/clock"

# vendored definitions of the types the Jazzy typestore lacks: (type name, path relative to repo)
VENDORED_TYPES = {
    "rpp_msgs/msg/FuzzyPdState": REPO / "msgs" / "msg" / "FuzzyPdState.msg",
    "control_msgs/msg/JointTrajectoryControllerState":
        REPO / "msgs" / "ros2_std" / "control_msgs" / "msg" / "JointTrajectoryControllerState.msg",
}

BAND = 0.02
REVOLUTE_PREFIXES = ("theta", "revolute", "rot")
_SEP_RE = re.compile(r"^={10,}\s*$", re.M)
_LOOP_KEYS = ("jitter_p50_us", "jitter_p99_us", "latency_p50_us", "latency_p99_us",
              "missed_cycles", "cycles", "mode", "rate_hz")


# ----------------------------------------------------------------------------- typestore

def _full_type_name(name: str) -> str:
    name = name.strip()
    parts = name.split("/")
    if len(parts) == 2:
        return f"{parts[0]}/msg/{parts[1]}"
    return name


def split_ros2msg(text: str, main_type: str) -> List[Tuple[str, str]]:
    """Split a rosbag2 ``ros2msg`` definition bundle into (type name, .msg text) pairs."""
    sections = _SEP_RE.split(text)
    out = [(_full_type_name(main_type), sections[0])]
    for sec in sections[1:]:
        lines = sec.strip("\n").split("\n")
        if not lines or not lines[0].startswith("MSG:"):
            continue
        out.append((_full_type_name(lines[0][4:]), "\n".join(lines[1:])))
    return out


def make_typestore(connections: Iterable = ()):
    """A fresh ROS 2 Jazzy typestore, plus the types of ``connections`` it lacks.

    Returns (typestore, sources) where sources maps each added type to "bag" or "repo".
    """
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    sources: Dict[str, str] = {}

    def try_register(types: dict) -> bool:
        try:
            ts.register(types)
            return True
        except Exception as exc:  # conflicting or unparsable definitions
            warnings.warn(f"bagtools: could not register {sorted(types)}: {exc}")
            return False

    # 1. what the bag embeds (the writer's own definition is the one its payloads follow)
    for conn in connections:
        if conn.msgtype in ts.types:
            continue
        msgdef = getattr(conn, "msgdef", None)
        data = getattr(msgdef, "data", msgdef)
        fmt = str(getattr(msgdef, "format", "MSG")).upper()
        if not isinstance(data, str) or not data.strip() or "IDL" in fmt:
            continue
        types: dict = {}
        try:
            for name, txt in split_ros2msg(data, conn.msgtype):
                if name not in ts.types:
                    types.update(get_types_from_msg(txt, name))
        except Exception as exc:
            warnings.warn(f"bagtools: cannot parse the bag's definition of {conn.msgtype}: {exc}")
            continue
        if types and try_register(types):
            sources.update({k: "bag" for k in types})
    # 2. the repository's vendored .msg files for what is still missing
    for name, path in VENDORED_TYPES.items():
        if name not in ts.types and path.is_file():
            if try_register(get_types_from_msg(path.read_text(), name)):
                sources[name] = "repo"
    return ts, sources


# ----------------------------------------------------------------------------- data classes

def _t_ns(t) -> int:
    return int(t.sec) * 1_000_000_000 + int(t.nanosec)


@dataclass
class TopicInfo:
    topic: str
    msgtype: str
    count: int
    log_ns: np.ndarray
    stamp_ns: Optional[np.ndarray]  # header.stamp (or Clock.clock) when the type has one


@dataclass
class JointSeries:
    """sensor_msgs/JointState messages as arrays; columns in ``names`` order, NaN = absent."""
    topic: str
    names: List[str]
    stamp_ns: np.ndarray
    log_ns: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray

    def __len__(self) -> int:
        return len(self.stamp_ns)

    def col(self, fieldname: str, joint: str) -> np.ndarray:
        arr = getattr(self, fieldname)
        if joint not in self.names:
            return np.full(len(self), np.nan)
        return arr[:, self.names.index(joint)]

    def has(self, fieldname: str, joint: str) -> bool:
        return bool(np.isfinite(self.col(fieldname, joint)).any())


@dataclass
class Setpoint:
    """One trajectory_msgs/JointTrajectory message."""
    stamp_ns: int                      # header.stamp (0 = "now")
    log_ns: int
    joint_names: List[str]
    times_s: List[float]               # time_from_start of each point
    positions: List[List[float]]
    start_ns: Optional[int] = None     # resolved start on the joint_states stamp time line
    start_source: str = ""             # "controller_state" | "header" | "log_time"

    @property
    def target(self) -> Dict[str, float]:
        if not self.positions:
            return {}
        return {n: float(v) for n, v in zip(self.joint_names, self.positions[-1])}

    @property
    def is_step(self) -> bool:
        return len(self.times_s) == 1 and self.times_s[0] == 0.0

    @property
    def duration_s(self) -> float:
        return float(self.times_s[-1]) if self.times_s else 0.0


@dataclass
class FuzzySeries:
    """rpp_msgs/FuzzyPdState messages: scheduled gains per joint."""
    topic: str
    names: List[str]
    stamp_ns: np.ndarray
    log_ns: np.ndarray
    mode: List[str]
    kp: np.ndarray
    kd: np.ndarray
    dw1: np.ndarray
    dw2: np.ndarray
    saturated: np.ndarray
    effort_unsaturated: np.ndarray

    def __len__(self) -> int:
        return len(self.stamp_ns)

    def col(self, fieldname: str, joint: str) -> np.ndarray:
        arr = getattr(self, fieldname)
        if joint not in self.names:
            return np.full(len(self), np.nan)
        return arr[:, self.names.index(joint)].astype(float)


@dataclass
class ControllerStateSeries:
    """control_msgs/JointTrajectoryControllerState: reference, feedback, error, output."""
    topic: str
    names: List[str]
    stamp_ns: np.ndarray
    log_ns: np.ndarray
    reference_position: np.ndarray
    reference_velocity: np.ndarray
    feedback_position: np.ndarray
    error_position: np.ndarray
    output_effort: np.ndarray
    speed_scaling_factor: np.ndarray

    def __len__(self) -> int:
        return len(self.stamp_ns)

    def col(self, fieldname: str, joint: str) -> np.ndarray:
        arr = getattr(self, fieldname)
        if joint not in self.names:
            return np.full(len(self), np.nan)
        return arr[:, self.names.index(joint)]


@dataclass
class DiagnosticSample:
    log_ns: int
    stamp_ns: int
    name: str
    level: int
    message: str
    hardware_id: str
    values: Dict[str, str]


@dataclass
class Run:
    path: Path
    ns: str
    topics: Dict[str, TopicInfo]
    resolved: Dict[str, Optional[str]]          # relative name -> bag topic
    joint_states: Optional[JointSeries]
    joint_commands: Optional[JointSeries]
    setpoints: List[Setpoint]
    fuzzy: Optional[FuzzySeries]
    controller_state: Optional[ControllerStateSeries]
    diagnostics: List[DiagnosticSample]
    clock_ns: Optional[np.ndarray]
    clock_log_ns: Optional[np.ndarray]
    type_sources: Dict[str, str] = field(default_factory=dict)

    @property
    def joint_names(self) -> List[str]:
        for s in (self.joint_states, self.joint_commands, self.controller_state, self.fuzzy):
            if s is not None and s.names:
                return list(s.names)
        return []

    def count(self, rel: str) -> int:
        t = self.resolved.get(rel)
        return self.topics[t].count if t else 0

    def diagnostics_last(self) -> Dict[str, Dict[str, str]]:
        """The last values of every diagnostics status, by status name."""
        out: Dict[str, Dict[str, str]] = {}
        for d in self.diagnostics:
            out[d.name] = dict(d.values)
        return out

    def controller_status_name(self) -> Optional[str]:
        """Name of the controller's loop status ("<fqn>: control loop"), namespace-aware."""
        names = list(dict.fromkeys(d.name for d in self.diagnostics))
        ns = self.ns.rstrip("/")
        prefs = [
            lambda n: n == f"{ns}/rpp_controller: control loop",
            lambda n: n.endswith(": control loop") and (not ns or n.startswith(ns + "/")),
            lambda n: n.endswith(": control loop"),
            lambda n: "rpp_controller" in n and (not ns or n.startswith(ns + "/") or n.startswith(ns.lstrip("/") + "/")),
            lambda n: "rpp_controller" in n,
        ]
        for p in prefs:
            hits = [n for n in names if p(n)]
            if hits:
                return hits[0]
        return None

    def controller_diagnostics(self) -> List[DiagnosticSample]:
        name = self.controller_status_name()
        return [d for d in self.diagnostics if d.name == name] if name else []

    def time_origin_ns(self) -> int:
        """t = 0 of plots: the first setpoint's start, else the first joint state."""
        if self.setpoints and self.setpoints[0].start_ns is not None:
            return int(self.setpoints[0].start_ns)
        if self.joint_states is not None and len(self.joint_states):
            return int(self.joint_states.stamp_ns[0])
        return 0


# ----------------------------------------------------------------------------- loading

def _norm_ns(ns: Optional[str]) -> str:
    if not ns or ns.strip("/") == "":
        return ""
    return "/" + ns.strip("/")


def resolve_topic(names: Sequence[str], rel: str, ns: str = "") -> Optional[str]:
    """The bag topic for ``rel``.

    With ``ns``: "<ns>/rel" (absolute names such as "/diagnostics" also as given). Without:
    "/rel" if present, else the one topic ending in "/rel" (an error if several do).
    """
    names = list(names)
    absolute = rel.startswith("/")
    r = rel.strip("/")
    ns = _norm_ns(ns)
    if ns:
        if f"{ns}/{r}" in names:
            return f"{ns}/{r}"
        return "/" + r if absolute and "/" + r in names else None
    if "/" + r in names:
        return "/" + r
    hits = [n for n in names if n.endswith("/" + r)]
    if len(hits) > 1:
        raise ValueError(f"topic {r!r} is ambiguous in the bag ({', '.join(sorted(hits))}): pass ns (--ns)")
    return hits[0] if hits else None


def _joint_series(topic: str, rows: list) -> JointSeries:
    names: List[str] = []
    for _, _, m in rows:
        for n in m.name:
            if n not in names:
                names.append(n)
    n_rows, n_j = len(rows), len(names)
    idx = {n: i for i, n in enumerate(names)}
    arrs = {f: np.full((n_rows, n_j), np.nan) for f in ("position", "velocity", "effort")}
    stamp = np.zeros(n_rows, dtype=np.int64)
    log = np.zeros(n_rows, dtype=np.int64)
    for r, (log_ns, _, m) in enumerate(rows):
        stamp[r] = _t_ns(m.header.stamp)
        log[r] = log_ns
        cols = [idx[n] for n in m.name]
        for f in ("position", "velocity", "effort"):
            vals = np.asarray(getattr(m, f), dtype=float)
            k = min(len(vals), len(cols))
            if k:
                arrs[f][r, cols[:k]] = vals[:k]
    return JointSeries(topic, names, stamp, log, arrs["position"], arrs["velocity"], arrs["effort"])


def _by_name(names_msg: Sequence[str], values, names: List[str], dtype=float, fill=np.nan) -> np.ndarray:
    out = np.full(len(names), fill, dtype=dtype)
    vals = list(values)
    for i, n in enumerate(names_msg):
        if i < len(vals) and n in names:
            out[names.index(n)] = vals[i]
    return out


def _names_union(rows, attr: str) -> List[str]:
    names: List[str] = []
    for _, _, m in rows:
        for n in getattr(m, attr):
            if n not in names:
                names.append(n)
    return names


def _fuzzy_series(topic: str, rows: list) -> FuzzySeries:
    names = _names_union(rows, "joint_names")
    def stack(attr, dtype=float, fill=np.nan):
        if not rows:
            return np.zeros((0, len(names)), dtype=dtype)
        return np.vstack([_by_name(m.joint_names, getattr(m, attr), names, dtype, fill) for _, _, m in rows])
    return FuzzySeries(
        topic, names,
        np.array([_t_ns(m.header.stamp) for _, _, m in rows], dtype=np.int64),
        np.array([r[0] for r in rows], dtype=np.int64),
        [str(m.mode) for _, _, m in rows],
        stack("kp"), stack("kd"), stack("dw1"), stack("dw2"),
        stack("saturated", bool, False), stack("effort_unsaturated"))


def _controller_state_series(topic: str, rows: list) -> ControllerStateSeries:
    names = _names_union(rows, "joint_names")
    def stack(point: str, attr: str):
        if not rows:
            return np.zeros((0, len(names)))
        return np.vstack([_by_name(m.joint_names, getattr(getattr(m, point), attr), names) for _, _, m in rows])
    return ControllerStateSeries(
        topic, names,
        np.array([_t_ns(m.header.stamp) for _, _, m in rows], dtype=np.int64),
        np.array([r[0] for r in rows], dtype=np.int64),
        stack("reference", "positions"), stack("reference", "velocities"),
        stack("feedback", "positions"), stack("error", "positions"), stack("output", "effort"),
        np.array([float(getattr(m, "speed_scaling_factor", np.nan)) for _, _, m in rows]))


def _duration_s(d) -> float:
    return float(d.sec) + float(d.nanosec) * 1e-9


def load_run(path, ns: Optional[str] = None) -> Run:
    """Read a rosbag2 directory (metadata.yaml + storage files) into a :class:`Run`."""
    from rosbags.rosbag2 import Reader

    path = Path(path)
    ns = _norm_ns(ns)
    with Reader(path) as reader:
        conns = list(reader.connections)
        ts, sources = make_typestore(conns)
        topic_names = sorted({c.topic for c in conns})
        rels = [TOPIC_JOINT_STATES, TOPIC_JOINT_COMMANDS, TOPIC_TRAJECTORY, TOPIC_CONTROLLER_STATE,
                TOPIC_FUZZY_STATE, TOPIC_DIAGNOSTICS, TOPIC_CLOCK]
        resolved = {r: resolve_topic(topic_names, r, ns) for r in rels}
        wanted = {t for t in resolved.values() if t}
        rows: Dict[str, list] = {t: [] for t in topic_names}
        types = {c.topic: c.msgtype for c in conns}
        undecodable: Dict[str, str] = {}
        for conn, log_ns, raw in reader.messages():
            if conn.topic in wanted and conn.topic not in undecodable:
                try:
                    msg = ts.deserialize_cdr(raw, conn.msgtype)
                except Exception as exc:
                    undecodable[conn.topic] = f"{conn.msgtype}: {exc}"
                    msg = None
                rows[conn.topic].append((int(log_ns), None, msg))
            else:
                rows[conn.topic].append((int(log_ns), None, None))
        for t, why in undecodable.items():
            warnings.warn(f"bagtools: cannot decode {t} ({why}); ignored")
            wanted.discard(t)

    topics: Dict[str, TopicInfo] = {}
    for t in topic_names:
        r = rows[t]
        log = np.array([x[0] for x in r], dtype=np.int64)
        stamp = None
        if t in wanted and r:
            m0 = r[0][2]
            if hasattr(m0, "header"):
                stamp = np.array([_t_ns(x[2].header.stamp) for x in r], dtype=np.int64)
            elif hasattr(m0, "clock"):
                stamp = np.array([_t_ns(x[2].clock) for x in r], dtype=np.int64)
        topics[t] = TopicInfo(t, types[t], len(r), log, stamp)

    def got(rel):
        t = resolved.get(rel)
        return (t, rows[t]) if t and t in wanted and rows[t] else (t, None)

    js_t, js_rows = got(TOPIC_JOINT_STATES)
    jc_t, jc_rows = got(TOPIC_JOINT_COMMANDS)
    tr_t, tr_rows = got(TOPIC_TRAJECTORY)
    cs_t, cs_rows = got(TOPIC_CONTROLLER_STATE)
    fz_t, fz_rows = got(TOPIC_FUZZY_STATE)
    dg_t, dg_rows = got(TOPIC_DIAGNOSTICS)
    ck_t, ck_rows = got(TOPIC_CLOCK)

    setpoints = []
    for log_ns, _, m in (tr_rows or []):
        setpoints.append(Setpoint(
            _t_ns(m.header.stamp), log_ns, list(m.joint_names),
            [_duration_s(p.time_from_start) for p in m.points],
            [[float(v) for v in p.positions] for p in m.points]))
    diags = []
    for log_ns, _, m in (dg_rows or []):
        for s in m.status:
            diags.append(DiagnosticSample(log_ns, _t_ns(m.header.stamp), str(s.name), int(s.level),
                                          str(s.message), str(s.hardware_id),
                                          {str(kv.key): str(kv.value) for kv in s.values}))
    run = Run(
        path=path, ns=ns, topics=topics, resolved=resolved,
        joint_states=_joint_series(js_t, js_rows) if js_rows else None,
        joint_commands=_joint_series(jc_t, jc_rows) if jc_rows else None,
        setpoints=setpoints,
        fuzzy=_fuzzy_series(fz_t, fz_rows) if fz_rows else None,
        controller_state=_controller_state_series(cs_t, cs_rows) if cs_rows else None,
        diagnostics=diags,
        clock_ns=np.array([_t_ns(m.clock) for _, _, m in ck_rows], dtype=np.int64) if ck_rows else None,
        clock_log_ns=np.array([r[0] for r in ck_rows], dtype=np.int64) if ck_rows else None,
        type_sources=sources,
    )
    _fix_stamps(run)
    for i in range(len(run.setpoints)):
        _resolve_start(run, i)
    return run


def _fix_stamps(run: Run) -> None:
    """Publishers that leave header.stamp at 0: fall back to the log time."""
    for s in (run.joint_states, run.joint_commands, run.fuzzy, run.controller_state):
        if s is not None and len(s) and not np.any(s.stamp_ns):
            warnings.warn(f"bagtools: {s.topic} has no header stamps; using log times")
            s.stamp_ns = s.log_ns.copy()


def _resolve_start(run: Run, i: int) -> None:
    """When the controller applied setpoint i, on the joint_states stamp time line.

    1. controller_state: the first sample (logged from 50 ms before the setpoint on) whose
       reference equals the step target (or, for a move, whose reference starts to change);
       with a decimated controller_state the start is the first joint state after the
       previous controller_state sample that is logged no earlier than the setpoint.
    2. header.stamp, when non-zero and inside the joint_states stamps.
    3. the stamp of the first joint state logged at or after the setpoint.
    """
    sp = run.setpoints[i]
    js = run.joint_states
    nxt_log = run.setpoints[i + 1].log_ns if i + 1 < len(run.setpoints) else None
    slack = 50_000_000

    log_mapped = None
    if js is not None and len(js):
        k = int(np.searchsorted(js.log_ns, sp.log_ns, side="left"))
        log_mapped = int(js.stamp_ns[min(k, len(js) - 1)])

    cs = run.controller_state
    target = sp.target
    if cs is not None and len(cs) and target:
        cols = [cs.names.index(n) for n in target if n in cs.names]
        tv = np.array([target[n] for n in target if n in cs.names])
        sel = cs.log_ns >= sp.log_ns - slack
        if nxt_log is not None:
            sel &= cs.log_ns < nxt_log - slack
        cand = np.nonzero(sel)[0]
        hit = None
        if cols and len(cand):
            ref = cs.reference_position[:, cols]
            if sp.is_step:
                ok = np.all(np.abs(ref[cand] - tv) <= 1e-9 * np.maximum(1.0, np.abs(tv)), axis=1)
            else:
                prev = ref[np.maximum(cand - 1, 0)]
                ok = np.any(np.abs(ref[cand] - prev) > 0, axis=1) & (cand > 0)
            if ok.any():
                hit = int(cand[np.argmax(ok)])
        if hit is not None:
            start = int(cs.stamp_ns[hit])
            if hit > 0 and js is not None and len(js):
                lo = int(cs.stamp_ns[hit - 1])
                if lo < start:  # decimated: the start lies in (lo, start]
                    cand_js = js.stamp_ns[(js.stamp_ns > lo) & (js.stamp_ns <= start)]
                    if len(cand_js) > 1 and log_mapped is not None:
                        # The first recorded joint state at or after the log-mapped time; when
                        # that lies past the last one recorded in (lo, start] (the state the
                        # controller answered was lost on the way to the recorder), the
                        # controller_state stamp itself.
                        at = max(log_mapped, int(cand_js[0]))
                        if at <= cand_js[-1]:
                            start = int(cand_js[np.searchsorted(cand_js, at)])
            sp.start_ns, sp.start_source = start, "controller_state"
            return
    if sp.stamp_ns and js is not None and len(js) and \
            js.stamp_ns[0] - 1_000_000_000 <= sp.stamp_ns <= js.stamp_ns[-1]:
        sp.start_ns, sp.start_source = int(sp.stamp_ns), "header"
        return
    if log_mapped is not None:
        sp.start_ns, sp.start_source = log_mapped, "log_time"
        return
    sp.start_ns, sp.start_source = int(sp.stamp_ns or sp.log_ns), "log_time"


# ----------------------------------------------------------------------------- metrics

def is_revolute(name: str, revolute: Optional[Sequence[str]] = None) -> bool:
    if revolute is not None:
        return name in revolute
    return name.lower().startswith(REVOLUTE_PREFIXES)


def units(name: str, revolute: Optional[Sequence[str]] = None) -> Dict[str, str]:
    if is_revolute(name, revolute):
        return {"position": "rad", "velocity": "rad/s", "effort": "N·m", "iae": "rad·s"}
    return {"position": "m", "velocity": "m/s", "effort": "N", "iae": "m·s"}


def trapz(y: np.ndarray, t_s: np.ndarray) -> float:
    """Trapezoid rule ∑ (y_k + y_{k−1})/2 · (t_k − t_{k−1})."""
    if len(y) < 2:
        return 0.0
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t_s)))


def iae_trapezoid(stamp_ns: np.ndarray, error: np.ndarray) -> float:
    """∫|e| dt with the trapezoid rule on integer-ns stamps (the controller's rule)."""
    stamp_ns = np.asarray(stamp_ns, dtype=np.int64)
    e = np.abs(np.asarray(error, dtype=float))
    if len(e) < 2:
        return 0.0
    return float(np.sum((e[1:] + e[:-1]) * (0.5 * np.diff(stamp_ns).astype(float) * 1e-9)))


def settling_time(t_s: np.ndarray, error: np.ndarray, band: float) -> Optional[float]:
    """Time (on t_s's scale) at which |e| last enters [0, band]; interpolated linearly."""
    a = np.abs(np.asarray(error, dtype=float))
    if not len(a):
        return None
    outside = a > band
    if not outside.any():
        return float(t_s[0])
    k = int(np.nonzero(outside)[0][-1])
    if k == len(a) - 1:
        return None
    frac = (a[k] - band) / (a[k] - a[k + 1]) if a[k] != a[k + 1] else 1.0
    return float(t_s[k] + frac * (t_s[k + 1] - t_s[k]))


def _f(x):
    if x is None:
        return None
    try:
        v = float(x)
    except (TypeError, ValueError):
        return x
    return v if math.isfinite(v) else None


def loop_stats(run: Run) -> Dict[str, object]:
    """Loop figures from the last controller diagnostics status of the bag."""
    ds = run.controller_diagnostics()
    if not ds:
        return {"status": None}
    last = ds[-1]
    out: Dict[str, object] = {"status": last.name, "level": last.level, "message": last.message}
    for k in _LOOP_KEYS:
        v = last.values.get(k)
        out[k] = v if k == "mode" else _f(v)
    return out


def step_metrics(run: Run, setpoint_index: int = 0, band: float = BAND,
                 revolute: Optional[Sequence[str]] = None) -> Dict[str, object]:
    """Step-response metrics of one setpoint (JSON-ready dict; definitions in the module doc)."""
    js = run.joint_states
    res: Dict[str, object] = {"bag": str(run.path), "ns": run.ns, "loop": loop_stats(run),
                              "counts": {r: run.count(r) for r in run.resolved}}
    if js is None or not len(js) or not run.setpoints:
        res.update(setpoint=None, joints={}, error="no joint_states" if js is None else "no setpoint")
        return res
    sp = run.setpoints[setpoint_index]
    start = int(sp.start_ns)
    end = run.setpoints[setpoint_index + 1].start_ns if setpoint_index + 1 < len(run.setpoints) else None
    win = js.stamp_ns >= start
    if end is not None:
        win &= js.stamp_ns < end
    idx = np.nonzero(win)[0]
    before = np.nonzero(js.stamp_ns <= start)[0]
    i0 = int(before[-1]) if len(before) else (int(idx[0]) if len(idx) else 0)
    t = (js.stamp_ns[idx] - start) * 1e-9
    res["setpoint"] = {
        "index": setpoint_index, "count": len(run.setpoints), "target": sp.target,
        "time_from_start_s": sp.times_s, "is_step": sp.is_step,
        "start_ns": start, "start_source": sp.start_source,
        "header_stamp_ns": sp.stamp_ns, "log_ns": sp.log_ns,
    }
    res["window_s"] = float(t[-1]) if len(t) else 0.0
    res["samples"] = int(len(idx))

    # the controller's diagnostics logged inside this setpoint's window
    diag_in = [d for d in run.controller_diagnostics()
               if d.log_ns > sp.log_ns and (setpoint_index + 1 >= len(run.setpoints)
                                            or d.log_ns < run.setpoints[setpoint_index + 1].log_ns)]
    diag = diag_in[-1] if diag_in else None

    joints: Dict[str, dict] = {}
    for name, target in sp.target.items():
        if name not in js.names:
            continue
        q = js.col("position", name)
        ok = np.isfinite(q[idx])
        ji, tj = idx[ok], t[ok]
        if not len(ji):
            continue
        q0 = float(q[i0]) if np.isfinite(q[i0]) else float(q[ji[0]])
        step = target - q0
        e = q[ji] - target
        u = units(name, revolute)
        m: Dict[str, object] = {"target": target, "initial_position": q0, "step": step, "units": u}
        m["iae"] = iae_trapezoid(js.stamp_ns[ji], e)
        if is_revolute(name, revolute):
            m["iae_deg_s"] = math.degrees(m["iae"])
        m["settling_time_s"] = settling_time(tj, e, band * abs(step)) if step != 0 else None
        over = max(0.0, float(np.max(np.sign(step) * e))) if step != 0 else 0.0
        m["overshoot_pct"] = 100.0 * over / abs(step) if step != 0 else 0.0
        m["final_error"] = float(e[-1])
        m["peak_abs_error"] = float(np.max(np.abs(e)))
        # effort: joint_commands (stamp = the state it answers), else joint_states
        src, us, ut = None, None, None
        for series in (run.joint_commands, js):
            if series is None or not len(series) or not series.has("effort", name):
                continue
            w = series.stamp_ns >= start
            if end is not None:
                w &= series.stamp_ns < end
            col = series.col("effort", name)
            w &= np.isfinite(col)
            if w.any():
                src, us, ut = series.topic, col[w], (series.stamp_ns[w] - start) * 1e-9
                break
        m["effort_source"] = src
        if us is not None:
            m["peak_effort"] = float(np.max(np.abs(us)))
            span = float(ut[-1] - ut[0]) if len(ut) > 1 else 0.0
            m["rms_effort"] = float(math.sqrt(trapz(us ** 2, ut) / span)) if span > 0 \
                else float(np.sqrt(np.mean(us ** 2)))
        else:
            m["peak_effort"] = m["rms_effort"] = None
        # tracking IAE against the controller's (possibly moving) reference: controller_state error
        cs = run.controller_state
        m["iae_tracking"] = None
        if cs is not None and len(cs) and name in cs.names:
            wc = cs.stamp_ns >= start
            if end is not None:
                wc &= cs.stamp_ns < end
            ec = cs.col("error_position", name)
            wc &= np.isfinite(ec)
            if wc.sum() > 1:
                m["iae_tracking"] = iae_trapezoid(cs.stamp_ns[wc], ec[wc])
        # the controller's own integral
        ctrl = _f(diag.values.get(f"iae_{name}")) if diag is not None else None
        m["controller_iae"] = ctrl
        if isinstance(ctrl, float):
            upto = ji[js.log_ns[ji] <= diag.log_ns]
            m["iae_at_diag"] = iae_trapezoid(js.stamp_ns[upto], q[upto] - target)
            m["iae_rel_diff"] = (m["iae_at_diag"] - ctrl) / ctrl if ctrl else None
        else:
            m["iae_at_diag"] = m["iae_rel_diff"] = None
        joints[name] = m
    res["joints"] = joints
    rev = [n for n in joints if is_revolute(n, revolute)]
    res["iae_theta1_deg_s"] = joints[rev[0]]["iae_deg_s"] if rev else None
    res["iae_sum_si"] = float(sum(j["iae"] for j in joints.values()))
    return res


def to_json(obj):
    """Recursively make numpy scalars/arrays JSON-serialisable (NaN/inf -> None)."""
    if isinstance(obj, dict):
        return {str(k): to_json(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_json(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_json(obj.tolist())
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        return v if math.isfinite(v) else None
    return obj
