"""Helpers of the fault and load suite (test_faults.py, test_load.py; docs/faults.md).

* ``SOAK`` / ``dur(ci, soak)`` — durations of the CI run and of the soak run
  (``RPP_SOAK=1``, or ``bash tests/soak.sh``).
* ``FaultPeer`` — a ``node_util.Peer`` whose diagnostics recorder keeps many samples
  (a long flood does not spin the peer; the reader's history must hold them all) and
  records the publish stamps of both nodes' diagnostics.
* ``EffortGuard`` — a listener on ``joint_commands`` for the whole test: every command it
  receives is checked against the actuator limits of the physical model (60 N·m, 200 N,
  100 N, read from launch_scripts/config/model_physical.yaml); stamps are kept so the
  stamp tests can check which state each command answered. Messages a test itself
  injects on joint_commands carry ``frame_id == ROGUE`` and are not counted as commands.
* ``RawWriter`` — a DDS writer on its own participant that puts arbitrary bytes on a ROS
  topic under the ROS type name (an IdlStruct ``sequence<uint8>`` with the ROS DDS type
  name): the Rust nodes (type matched by name only) receive them, the test's own typed
  readers do not (Cyclone's XTypes check refuses the mismatch).
* ``hostile_payloads`` — malformed CDR bodies: random bytes, truncations of a valid
  message, huge length prefixes, invalid UTF-8, an empty payload.
* ``rss_kb`` — VmRSS / VmHWM of a process from /proc.
* ``figures`` — print a measured figure line and, with ``RPP_FAULT_FIGURES=FILE``, append
  it as JSON to FILE (docs/faults.md is filled from these).
"""
from __future__ import annotations

import json
import math
import os
import random
import re
import struct
import sys
import time
from typing import Any, Dict, List, Optional, Sequence, Tuple

from node_util import DA, JOINTS, JS, JT, REPO_ROOT, TOL, Diag, Peer, _level, ordered, stamp_ns, stamp_s

if str(REPO_ROOT / "tests" / "pyutil") not in sys.path:        # conftest put it there already
    sys.path.insert(0, str(REPO_ROOT / "tests" / "pyutil"))
from rpp_testutil import DomainPool  # noqa: E402

SOAK = os.environ.get("RPP_SOAK", "").strip() not in ("", "0", "false", "no")
ROGUE = "rogue"          # frame_id of everything a test injects on joint_commands
MODEL_FILE = REPO_ROOT / "launch_scripts" / "config" / "model_physical.yaml"


_DOMAINS = DomainPool(range(200, 230), stride=7)


def next_domain_id() -> int:
    """A DDS domain for one fault/load test: 200..229, apart from conftest's 100..199 that
    the other bus tests (maybe running at the same time on this machine) take, so that
    two tests never share a domain (a second sim on joint_states would be a fault of its
    own). Override of the ``domain_id`` fixture in test_faults.py and test_load.py. No lock
    file is taken: tests/ros2 (200..230, locked) running at the same time could pick one."""
    return _DOMAINS.next()


def dur(ci: float, soak: float) -> float:
    return soak if SOAK else ci


def ctrl_diag(ns: str = "/") -> str:
    return f"{ns.rstrip('/')}/rpp_controller: control loop"


def sim_diag(ns: str = "/") -> str:
    return f"{ns.rstrip('/')}/rpp_sim: plant"


def effort_limits(path=MODEL_FILE) -> Dict[str, float]:
    """{joint: effort_max} of a model file (a plain scan; no YAML library needed)."""
    names, limits = [], []
    for line in path.read_text().splitlines():
        m = re.match(r"\s*-\s*name:\s*(\S+)", line)
        if m:
            names.append(m.group(1))
        m = re.match(r"\s*effort_max:\s*([-+0-9.eE]+)", line)
        if m:
            limits.append(float(m.group(1)))
    out = dict(zip(names, limits))       # joints come first in the file, links have no effort_max
    assert all(j in out for j in JOINTS), f"effort limits of {JOINTS} not found in {path}: {out}"
    return {j: out[j] for j in JOINTS}


LIMITS = effort_limits()


def figures(case: str, **values: Any) -> None:
    """Print the measured figures of a case; append them as JSON to $RPP_FAULT_FIGURES."""
    txt = ", ".join(f"{k}={_fmt(v)}" for k, v in values.items())
    print(f"\n[figures] {case}: {txt}")
    path = os.environ.get("RPP_FAULT_FIGURES")
    if path:
        with open(path, "a") as f:
            f.write(json.dumps({"case": case, "soak": SOAK, **values}, default=str) + "\n")


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


# ----------------------------------------------------------------------------------------
# the peer

class FaultPeer(Peer):
    def listen_diagnostics(self, depth: int = 20000):
        def cb(m):
            now, wall = time.monotonic(), time.time()
            st = stamp_s(m.header.stamp)
            for s in m.status:
                self.diags.append(Diag(now, str(s.name), _level(s.level), str(s.message),
                                       {str(kv.key): str(kv.value) for kv in s.values}, st, wall))
        self.subs["diagnostics"] = self.bus.subscription("/diagnostics", DA, cb, reliable=False, depth=depth)
        return self.subs["diagnostics"]

    def diag_at(self, name: str, wall: float, before: bool = True) -> Optional[Diag]:
        """The status ``name`` published last before (or first after) wall time ``wall``
        (by the node's own publish stamp, so it is right even when the peer did not spin)."""
        ds = sorted((d for d in self.diags if d.name == name), key=lambda d: d.stamp)
        if before:
            cands = [d for d in ds if d.stamp <= wall]
            return cands[-1] if cands else None
        cands = [d for d in ds if d.stamp >= wall]
        return cands[0] if cands else None

    def wait_next_diag(self, name: str, timeout: float = 3.0) -> Diag:
        """A status ``name`` the node published after now."""
        w = time.time()
        return self.wait(lambda: self.diag_at(name, w, before=False), timeout, f"a fresh {name!r} status")


def missed_pct(d0: Diag, d1: Diag) -> Tuple[float, float, float]:
    """(missed %, missed, cycles) between two controller statuses (missed / cycles, as the
    loop summary line computes it)."""
    cycles = d1.num("cycles") - d0.num("cycles")
    missed = d1.num("missed_cycles") - d0.num("missed_cycles")
    return (100.0 * missed / cycles if cycles > 0 else math.nan), missed, cycles


def wait_running(peer: FaultPeer, ns: str = "/", sim: bool = True, timeout: float = 15.0) -> Diag:
    """Both nodes report watchdog ok (commands and states flow)."""
    d = peer.wait_diag(ctrl_diag(ns), lambda d: d.values.get("watchdog") == "ok"
                       and d.num("commands_sent") > 50, timeout, "controller watchdog ok and commanding")
    if sim:
        peer.wait_diag(sim_diag(ns), lambda d: d.values.get("watchdog") == "ok", timeout, "sim watchdog ok")
    return d


# ----------------------------------------------------------------------------------------
# every command checked against the actuator limits

class EffortGuard:
    """Listens on ``joint_commands`` (best effort, deep history: nothing is dropped while
    the test does not spin) and checks every command against ``LIMITS``."""

    def __init__(self, bus, topic: str = "joint_commands", depth: int = 100000, label: str = ""):
        self.label = label or bus.resolve(topic)
        self.count = 0
        self.rogue = 0
        self.violations: List[Tuple[float, Dict[str, float]]] = []
        self.bad_shape: List[str] = []
        # (arrival monotonic, header.stamp ns) of every command, in arrival order
        self.stamps: List[Tuple[float, int]] = []
        # (header.stamp ns, efforts in JOINTS order) of every command
        self.efforts: List[Tuple[int, Tuple[float, ...]]] = []
        self.peak = {j: 0.0 for j in JOINTS}
        self.sub = bus.subscription(topic, JS, self._cb, reliable=False, depth=depth)

    def _cb(self, m) -> None:
        if str(m.header.frame_id) == ROGUE:
            self.rogue += 1
            return
        now = time.monotonic()
        self.count += 1
        names, eff = list(m.name), list(m.effort)
        if sorted(names) != sorted(JOINTS) or len(eff) != len(names):
            self.bad_shape.append(f"names {names[:5]} effort {eff[:5]}")
            return
        e = dict(zip(names, eff))
        st = stamp_ns(m.header.stamp)
        self.stamps.append((now, st))
        self.efforts.append((st, tuple(e[j] for j in JOINTS)))
        for j in JOINTS:
            v = e[j]
            if not math.isfinite(v) or abs(v) > LIMITS[j] * (1 + 1e-12):
                self.violations.append((now, e))
                break
            self.peak[j] = max(self.peak[j], abs(v))

    def since(self, t: float) -> List[Tuple[float, int]]:
        return [x for x in self.stamps if x[0] >= t]

    def check(self, commands_sent: Optional[float] = None, min_count: int = 1) -> str:
        """Assert that no command left the limits; returns a one-line summary."""
        cov = "" if not commands_sent else f", {100.0 * self.count / commands_sent:.1f} % of commands_sent"
        s = (f"{self.label}: {self.count} commands checked{cov}, peak |effort| "
             + ", ".join(f"{j} {self.peak[j]:.2f}/{LIMITS[j]:g}" for j in JOINTS))
        assert not self.bad_shape, f"{self.label}: malformed commands: {self.bad_shape[:3]}"
        assert not self.violations, (f"{self.label}: {len(self.violations)} commands outside the limits "
                                     f"{LIMITS}, first {self.violations[0][1]}")
        assert self.count >= min_count, f"{self.label}: only {self.count} commands seen"
        return s


# ----------------------------------------------------------------------------------------
# processes

def rss_kb(pid: int) -> Tuple[int, int]:
    """(VmRSS, VmHWM) in kB."""
    vals = {}
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            k, _, v = line.partition(":")
            if k in ("VmRSS", "VmHWM"):
                vals[k] = int(v.split()[0])
    return vals.get("VmRSS", 0), vals.get("VmHWM", 0)


# ----------------------------------------------------------------------------------------
# raw bytes on a ROS topic

_raw_classes: Dict[str, type] = {}


def raw_class(dds_type_name: str) -> type:
    """An IdlStruct ``{ sequence<uint8> data; }`` registered under ``dds_type_name``."""
    cls = _raw_classes.get(dds_type_name)
    if cls is None:
        import dataclasses
        from cyclonedds.idl import IdlStruct
        from cyclonedds.idl import types as T
        from cyclonedds.idl._main import IdlMeta
        ns = IdlMeta.__prepare__("Raw", (IdlStruct,), typename=dds_type_name)
        ns["__annotations__"]["data"] = T.sequence[T.uint8]
        ns["__module__"] = "fault_util.raw"
        ns["__qualname__"] = "Raw_" + re.sub(r"\W", "_", dds_type_name)
        cls = dataclasses.dataclass(IdlMeta("Raw", (IdlStruct,), ns))
        _raw_classes[dds_type_name] = cls
    return cls


def dds_type_name(ros_type: str) -> str:
    pkg, _, name = ros_type.split("/")
    return f"{pkg}::msg::dds_::{name}_"


class RawWriter:
    """Writes ``data`` so that the CDR body on the wire is ``u32(len(data)) + data``: a
    reader of the ROS type reads the first four bytes as its first field (for every message
    here ``header.stamp.sec``, which therefore equals ``len(data)``) and the rest as the
    remaining fields."""

    def __init__(self, domain_id: int, dds_topic: str, ros_type: str, reliable: bool = True):
        from cyclonedds.core import Policy, Qos
        from cyclonedds.domain import DomainParticipant
        from cyclonedds.pub import DataWriter
        from cyclonedds.topic import Topic
        from cyclonedds.util import duration
        self.cls = raw_class(dds_type_name(ros_type))
        self.dp = DomainParticipant(domain_id)
        rel = Policy.Reliability.Reliable(duration(milliseconds=100)) if reliable else Policy.Reliability.BestEffort
        qos = Qos(rel, Policy.Durability.Volatile, Policy.History.KeepLast(100),
                  Policy.DataRepresentation(use_cdrv0_representation=True))
        self.topic = Topic(self.dp, dds_topic, self.cls)
        self.writer = DataWriter(self.dp, self.topic, qos=qos)
        self.sent = 0

    def wait_matched(self, timeout: float = 10.0, count: int = 1) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.writer.get_publication_matched_status().current_count >= count:
                return True
            time.sleep(0.02)
        return False

    def write(self, data: bytes) -> None:
        self.writer.write(self.cls(data=list(data)))
        self.sent += 1

    def close(self) -> None:
        for e in (self.writer, self.topic, self.dp):
            try:
                e.__del__()
            except Exception:
                pass


def body_after_sec(msg) -> bytes:
    """The CDR body of a typed message after its encapsulation header and first u32."""
    b = msg.serialize(use_version_2=False)
    return bytes(b[8:])


def _u32(v: int) -> bytes:
    return struct.pack("<I", v)


def _cdr_string(s: bytes) -> bytes:
    """A CDR string (at a 4-aligned offset): u32 length incl. NUL, the bytes, NUL."""
    return _u32(len(s) + 1) + s + b"\0"


def _pad(n: int, align: int) -> bytes:
    return b"\0" * ((-n) % align)


def hostile_payloads(kind: str, valid_msg, rng: random.Random, n_random: int = 20) -> List[Tuple[str, bytes]]:
    """Malformed bodies for ``kind`` in ("JointState", "JointTrajectory"), as ``data`` for
    ``RawWriter.write`` (body offsets: data starts at body offset 4)."""
    valid = body_after_sec(valid_msg)
    out: List[Tuple[str, bytes]] = [("empty payload", b"")]
    for frac in (0.1, 0.33, 0.5, 0.75, 0.95):
        k = max(1, int(len(valid) * frac))
        out.append((f"valid {kind} truncated to {k}/{len(valid)} bytes", valid[:k]))
    # (Cyclone pads a payload to 4 bytes with zeros: cutting fewer than 4 trailing zero bytes
    # restores the valid message, so cut 4)
    out.append((f"valid {kind} minus its last 4 bytes", valid[:-4]))
    nanosec = _u32(0)
    frame = _u32(1) + b"\0" + _pad(1, 4)             # frame_id "" (body offset 8..16)
    out.append(("header.frame_id length 0xFFFFFFF0", nanosec + _u32(0xFFFFFFF0) + b"abcdefgh"))
    out.append(("header.frame_id length 0x7FFFFFFF, no bytes", nanosec + _u32(0x7FFFFFFF)))
    out.append(("first sequence count 0x7FFFFFFF", nanosec + frame + _u32(0x7FFFFFFF)))
    out.append(("first sequence count 100000, no elements", nanosec + frame + _u32(100000)))
    out.append(("first string length 0xFFFFFFFF", nanosec + frame + _u32(3) + _u32(0xFFFFFFFF) + b"theta1\0"))
    bad_utf8 = b"\xff\xfe\xfd"
    out.append(("invalid UTF-8 in a string", nanosec + frame + _u32(1) + _cdr_string(bad_utf8)
                + _pad(len(bad_utf8) + 1, 4) + _u32(0) * 4))
    out.append(("string without NUL terminator", nanosec + frame + _u32(1) + _u32(6) + b"theta1" + _pad(6, 4)
                + _u32(0) * 4))
    names = b"".join(_cdr_string(n.encode()) + _pad(len(n) + 1, 4) for n in JOINTS)
    if kind == "JointState":
        # body offset of the position count: 4 + len(nanosec + frame + count + names)
        head = nanosec + frame + _u32(3) + names
        off = 4 + len(head) + 4
        out.append(("position count 0x10000000 (2 GiB of float64), 16 bytes given",
                    head + _u32(0x10000000) + _pad(off, 8) + b"\0" * 16))
        out.append(("position count 0xFFFFFFFF", head + _u32(0xFFFFFFFF)))
    else:
        head = nanosec + frame + _u32(3) + names
        out.append(("points count 0x7FFFFFFF, no points", head + _u32(0x7FFFFFFF)))
        out.append(("point[0].positions count 0x20000000", head + _u32(1) + _u32(0x20000000) + b"\0" * 12))
    for i in range(n_random):
        n = rng.choice([1, 3, 4, 7, 8, 16, 31, 64, 200, 1000])
        out.append((f"random bytes #{i} ({n} B)", bytes(rng.randrange(256) for _ in range(n))))
    for i in range(5):
        b = bytearray(valid)
        for _ in range(max(1, len(b) // 10)):
            b[rng.randrange(len(b))] = rng.randrange(256)
        out.append((f"valid {kind} with 10 % of bytes flipped #{i}", bytes(b)))
    return out


# ----------------------------------------------------------------------------------------
# messages

def joint_state(bus, stamp_ns_: int, names: Sequence[str] = JOINTS, position: Sequence[float] = (),
                velocity: Sequence[float] = (), effort: Sequence[float] = (), frame_id: str = ""):
    sec, ns = divmod(int(stamp_ns_), 1_000_000_000)
    return bus.make(JS, header={"stamp": {"sec": sec, "nanosec": ns}, "frame_id": frame_id},
                    name=list(names), position=[float(x) for x in position],
                    velocity=[float(x) for x in velocity], effort=[float(x) for x in effort])


def feedback(cs) -> List[float]:
    return ordered(cs.joint_names, cs.feedback.positions)


def reference(cs) -> List[float]:
    return ordered(cs.joint_names, cs.reference.positions)


def settle_time(samples: Sequence[Tuple[float, Sequence[float]]], target: Sequence[float], t0: float,
                tol: float) -> Optional[float]:
    """First t - t0 after which every later sample stays within ``tol`` of ``target``
    (samples: (time, q), sorted); None if the last one is outside."""
    t_in = None
    for t, q in samples:
        if t < t0:
            continue
        if all(abs(a - b) <= tol for a, b in zip(q, target)):
            if t_in is None:
                t_in = t
        else:
            t_in = None
    return None if t_in is None else t_in - t0


# ----------------------------------------------------------------------------------------
# waits and end-of-test checks

def traj_pub(peer):
    pub = peer.bus.publisher("rpp_controller/joint_trajectory", JT, reliable=True)
    assert peer.bus.wait_for_matched(pub, 10.0), "controller's trajectory subscription not matched"
    peer.spin(0.3)
    return pub


def cs_settled(peer, target, t_after, tol=TOL, hold=0.3):
    """controller_state feedback within tol of target for ``hold`` s of plant stamps."""
    samples = sorted((stamp_s(m.header.stamp), feedback(m)) for a, m in peer.rec["cs"] if a >= t_after)
    if not samples:
        return None
    st = settle_time(samples, target, samples[0][0], tol)
    if st is None or samples[-1][0] - (samples[0][0] + st) < hold:
        return None
    return samples[0][0] + st


def wait_cs_settled(peer, target, timeout, t_after=None, tol=TOL):
    t_after = time.monotonic() if t_after is None else t_after

    def fail():
        m = peer.last("cs")
        return f"last feedback {None if m is None else feedback(m)}, target {list(target)}; {peer.summary()}"
    return peer.wait(lambda: cs_settled(peer, target, t_after, tol), timeout,
                     f"controller_state feedback to settle within {tol} of {list(target)}", on_fail=fail)


def final_checks(peer, guard, ns="/", sim=True):
    d = peer.wait_next_diag(ctrl_diag(ns))
    msg = guard.check(commands_sent=d.num("commands_sent"))
    if sim:
        s = peer.wait_next_diag(sim_diag(ns))
        assert s.num("effort_clamped") == 0, f"the sim had to clamp {s.values['effort_clamped']} commands"
        msg += f"; sim effort_clamped {s.values['effort_clamped']}"
    print(f"[limits] {msg}")
    return d
