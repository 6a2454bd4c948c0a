"""Tests of launch_scripts/rpp_bus and the bus scripts that need no Rust node.

Run: python3 -m pytest -q tests/py/test_rpp_bus.py   (pip install -r requirements.txt first)
Every DDS participant is on loopback, on a domain of its own test (conftest.domain_id).
"""
from __future__ import annotations

import json
import math
import re
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("cyclonedds")

REPO_ROOT = Path(__file__).resolve().parents[2]
LAUNCH_SCRIPTS = REPO_ROOT / "launch_scripts"
if str(LAUNCH_SCRIPTS) not in sys.path:
    sys.path.insert(0, str(LAUNCH_SCRIPTS))

from rpp_bus import (BusError, dds_topic_name, float_to_time, loopback_config_xml, make,  # noqa: E402
                     msgdefs, resolve_name, time_to_float, to_dict)

SEND = LAUNCH_SCRIPTS / "send_setpoint.py"
MONITOR = LAUNCH_SCRIPTS / "monitor.py"

JS = "sensor_msgs/msg/JointState"
JT = "trajectory_msgs/msg/JointTrajectory"
CS = "control_msgs/msg/JointTrajectoryControllerState"
FZ = "rpp_msgs/msg/FuzzyPdState"
DA = "diagnostic_msgs/msg/DiagnosticArray"

REQUIRED_TYPES = [
    "builtin_interfaces/msg/Time", "builtin_interfaces/msg/Duration", "std_msgs/msg/Header",
    "sensor_msgs/msg/JointState", "trajectory_msgs/msg/JointTrajectory",
    "trajectory_msgs/msg/JointTrajectoryPoint", "trajectory_msgs/msg/MultiDOFJointTrajectoryPoint",
    "control_msgs/msg/JointTrajectoryControllerState", "diagnostic_msgs/msg/DiagnosticArray",
    "diagnostic_msgs/msg/DiagnosticStatus", "diagnostic_msgs/msg/KeyValue", "rosgraph_msgs/msg/Clock",
    "rpp_msgs/msg/FuzzyPdState", "rpp_msgs/msg/AdaptiveState",
]


def vendored_msg_files():
    out = []
    for p in sorted((REPO_ROOT / "msgs").rglob("*.msg")):
        pkg_dir = p.parent.parent
        pkg = "rpp_msgs" if pkg_dir == REPO_ROOT / "msgs" else pkg_dir.name
        out.append((pkg, p))
    return out


# ----------------------------------------------------------------------------------------
# msgdefs


def _naive_parse(text: str, pkg: str):
    """An independent, deliberately simple reading of a .msg file (for cross-checking)."""
    builtins = {"bool", "byte", "char", "int8", "uint8", "int16", "uint16", "int32", "uint32",
                "int64", "uint64", "float32", "float64", "string", "wstring"}
    fields, consts = [], []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        typ, rest = line.split(None, 1)
        if "=" in rest:
            name, value = rest.split("=", 1)
            consts.append((typ, name.strip(), value.strip().strip('"')))
            continue
        name = rest.split()[0]
        base = re.match(r"[A-Za-z0-9_/]+", typ).group(0)
        suffix = typ[len(base):]
        if base == "Header":
            base = "std_msgs/Header"
        elif "/" not in base and base not in builtins:
            base = f"{pkg}/{base}"
        fields.append((name, base + suffix))
    return fields, consts


def test_vendored_types_present():
    have = set(msgdefs.default_library().vendored())
    missing = [t for t in REQUIRED_TYPES if t not in have]
    assert not missing, f"vendored .msg files missing: {missing}"


@pytest.mark.parametrize("pkg,path", vendored_msg_files(), ids=lambda x: x if isinstance(x, str) else x.stem)
def test_msgdefs_parses_every_vendored_msg(pkg, path):
    text = path.read_text()
    spec = msgdefs.get_spec(f"{pkg}/msg/{path.stem}")
    assert spec.path.resolve() == path.resolve()
    fields, consts = _naive_parse(text, pkg)
    assert [(f.name, str(f.type)) for f in spec.fields] == fields
    assert [(c.type, c.name) for c in spec.constants] == [(t, n) for t, n, _ in consts]
    for c, (_, _, raw) in zip(spec.constants, consts):
        assert str(c.value) == raw
    # the generated class: fields in .msg order, ROS 2 DDS type name, constants as attributes
    cls = msgdefs.idl_class(spec.full_name)
    assert cls.__idl_typename__ == f"{pkg}::msg::dds_::{path.stem}_"
    assert list(cls.__annotations__) == [f.name for f in spec.fields]
    for c in spec.constants:
        assert getattr(cls, c.name) == c.value
    obj = cls()
    assert type(obj).deserialize(obj.serialize()) == obj


def test_msgdefs_constants_and_defaults():
    st = msgdefs.idl_class("diagnostic_msgs/DiagnosticStatus")
    assert (st.OK, st.WARN, st.ERROR, st.STALE) == (0, 1, 2, 3)
    assert str(msgdefs.get_spec("diagnostic_msgs/DiagnosticStatus").field("level").type) == "byte"
    fz = msgdefs.idl_class(FZ)
    assert (fz.MODE_PD, fz.MODE_FUZZY_PD) == ("pd", "fuzzy_pd")
    q = msgdefs.idl_class("geometry_msgs/msg/Quaternion")()
    assert (q.x, q.y, q.z, q.w) == (0.0, 0.0, 0.0, 1.0)       # float64 w 1
    cs = msgdefs.get_spec(CS)
    assert cs.field_names[-1] == "speed_scaling_factor"
    assert str(cs.field("multi_dof_reference").type) == "trajectory_msgs/MultiDOFJointTrajectoryPoint"


def test_msgdefs_grammar(tmp_path):
    text = "\n".join([
        "# a comment",
        "int32 A=-5   # constant with a trailing comment",
        "string S=\"a # not a comment\"",
        "bool FLAG=true",
        "Header header",
        "float64[3] fixed",
        "float64[<=4] bounded [1.5, 2]",
        "string<=8 short_name \"ab\"",
        "string<=5[<=2] names",
        "uint8 small 7",
        "char c",
        "int16[] seq [1, -2, 3]",
        "Point[] pts",
        "other_pkg/Thing thing",
    ])
    spec = msgdefs.parse_msg(text, "my_pkg", "Test")
    assert [(c.name, c.value) for c in spec.constants] == [("A", -5), ("S", "a # not a comment"), ("FLAG", True)]
    t = {f.name: f for f in spec.fields}
    assert str(t["header"].type) == "std_msgs/Header"
    assert (t["fixed"].type.array, t["fixed"].type.array_size) == ("fixed", 3)
    assert (t["bounded"].type.array, t["bounded"].type.array_size, t["bounded"].default) == ("bounded", 4, [1.5, 2.0])
    assert (t["short_name"].type.string_bound, t["short_name"].default) == (8, "ab")
    assert str(t["names"].type) == "string<=5[<=2]"
    assert t["small"].default == 7 and t["seq"].default == [1, -2, 3]
    assert str(t["pts"].type) == "my_pkg/Point[]" and str(t["thing"].type) == "other_pkg/Thing"
    for bad in ["float64", "int8 x 300", "float64[<=] x", "Foo x", "uint8 X=256", "int32 x\nint32 x",
                "float64 Bad", "---"]:
        with pytest.raises(msgdefs.MsgDefError):
            msgdefs.parse_msg(bad, "my_pkg" if bad != "Foo x" else "", "Bad")

    # a class from a private library, with nested, fixed, bounded and default fields
    pkg = tmp_path / "my_pkg" / "msg"
    pkg.mkdir(parents=True)
    (pkg / "Inner.msg").write_text("float32 v 2.5\n")
    (pkg / "Outer.msg").write_text("uint8 K=3\nInner[2] two\nInner one\nbyte[] raw\nint64[<=3] few [4]\n")
    lib = msgdefs.MsgLibrary([tmp_path, REPO_ROOT / "msgs" / "ros2_std"])
    Outer = lib.idl_class("my_pkg/Outer")
    o = Outer()
    assert Outer.K == 3 and [x.v for x in o.two] == [2.5, 2.5] and o.one.v == 2.5 and o.few == [4]
    o.raw = [1, 2, 255]
    assert Outer.deserialize(o.serialize()) == o
    with pytest.raises(msgdefs.MsgDefError):
        lib.spec("my_pkg/Missing")


def test_jointstate_cdr_layout_matches_msg_order():
    """XCDR1 little endian, fields in .msg order — what RustDDS and rmw implementations expect."""
    m = make(JS, header={"stamp": {"sec": 7, "nanosec": 42}, "frame_id": "base"},
             name=["j1"], position=[1.5], velocity=[], effort=[-2.0])
    raw = m.serialize()

    def s(x):
        b = x.encode() + b"\0"
        return struct.pack("<I", len(b)) + b

    body = struct.pack("<iI", 7, 42) + s("base")            # header
    body += b"\0" * (-len(body) % 4) + struct.pack("<I", 1) + s("j1")
    body += b"\0" * (-len(body) % 4) + struct.pack("<I", 1)
    body += b"\0" * (-len(body) % 8) + struct.pack("<d", 1.5)
    body += struct.pack("<I", 0)
    body += struct.pack("<I", 1) + struct.pack("<d", -2.0)
    assert raw[:4] == b"\x00\x01\x00\x00"                    # CDR_LE encapsulation
    assert raw[4:] == body


# ----------------------------------------------------------------------------------------
# names, make


@pytest.mark.parametrize("name,ns,expected", [
    ("joint_states", "/arm", "/arm/joint_states"),
    ("joint_states", "/", "/joint_states"),
    ("joint_states", "arm/", "/arm/joint_states"),
    ("rpp_controller/joint_trajectory", "/arm", "/arm/rpp_controller/joint_trajectory"),
    ("rpp_controller/joint_trajectory", "/", "/rpp_controller/joint_trajectory"),
    ("/diagnostics", "/arm", "/diagnostics"),
    ("~/status", "/arm", "/arm/me/status"),
    ("~", "/", "/me"),
    ("{node}/x", "/a/b", "/a/b/me/x"),
])
def test_resolve_name(name, ns, expected):
    assert resolve_name(name, ns, "me") == expected
    assert dds_topic_name(name, ns, "me") == "rt" + expected


@pytest.mark.parametrize("name", ["", "a//b", "a/", "1abc", "a b", "a/-b"])
def test_resolve_name_rejects(name):
    with pytest.raises(BusError):
        resolve_name(name, "/arm", "me")


def test_make_and_to_dict():
    jt = make(JT, joint_names=["theta1"], points=[{"positions": [0.5], "time_from_start": float_to_time(1.25)}])
    assert jt.points[0].time_from_start.sec == 1 and jt.points[0].time_from_start.nanosec == 250_000_000
    assert time_to_float(jt.points[0].time_from_start) == 1.25
    assert to_dict(jt)["points"][0]["positions"] == [0.5]
    assert float_to_time(0.9999999999) == {"sec": 1, "nanosec": 0}
    assert float_to_time(-1.7) == {"sec": -2, "nanosec": 300_000_000}
    with pytest.raises(TypeError, match="no field"):
        make(JS, positions=[1.0])
    st = make("diagnostic_msgs/msg/DiagnosticStatus", level=2, values=[{"key": "k", "value": "v"}])
    assert st.level == 2 and st.values[0].key == "k"


def test_loopback_config_and_env(monkeypatch):
    xml = loopback_config_xml(["10.0.0.5"])
    assert "<AllowMulticast>false</AllowMulticast>" in xml and '<Peer address="127.0.0.1"/>' in xml
    assert "<ParticipantIndex>auto</ParticipantIndex>" in xml and '<Peer address="10.0.0.5"/>' in xml
    from rpp_bus import bus as busmod
    for k in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_LOCALHOST_ONLY"):
        monkeypatch.delenv(k, raising=False)
    assert not busmod.localhost_only_requested()
    monkeypatch.setenv("ROS_LOCALHOST_ONLY", "1")
    assert busmod.localhost_only_requested()
    monkeypatch.delenv("ROS_LOCALHOST_ONLY")
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    assert busmod.localhost_only_requested()
    monkeypatch.setenv("ROS_DOMAIN_ID", "42")
    assert busmod.env_domain_id() == 42
    monkeypatch.setenv("ROS_DOMAIN_ID", "x")
    with pytest.raises(BusError):
        busmod.env_domain_id()


def test_generated_loopback_config_in_a_fresh_process(ros_env, tmp_path):
    """Without CYCLONEDDS_URI but with LOCALHOST, the Bus generates a loopback config (and works)."""
    env = dict(ros_env)
    env.pop("CYCLONEDDS_URI")
    code = (
        "import sys; sys.path.insert(0, %r)\n"
        "from rpp_bus import Bus\n"
        "b = Bus('probe', '/x')\n"
        "got = []\n"
        "s = b.subscription('js', 'sensor_msgs/msg/JointState', got, reliable=True)\n"
        "p = b.publisher('js', 'sensor_msgs/msg/JointState')\n"
        "assert b.wait_for_matched(p, 5)\n"
        "p.publish(name=['a'], position=[1.0])\n"
        "for _ in range(100):\n"
        "    b.spin_once(0.05)\n"
        "    if got: break\n"
        "print(b.describe(), b.domain_id, got[0].position)\n"
        "b.close()\n" % str(LAUNCH_SCRIPTS))
    r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert "generated loopback config" in r.stdout and f" {env['ROS_DOMAIN_ID']} [1.0]" in r.stdout


# ----------------------------------------------------------------------------------------
# round trips over DDS, in one process


def _round_trip(local_bus, type_name, topic, fields):
    bus = local_bus("rt_test", "/arm")
    got = []
    sub = bus.subscription(topic, type_name, got, reliable=True, depth=10)
    pub = bus.publisher(topic, type_name, reliable=True, depth=10)
    assert pub.dds_topic == "rt" + resolve_name(topic, "/arm")
    assert bus.wait_for_matched(pub, 5.0) and bus.wait_for_matched(sub, 5.0)
    sent = bus.make(type_name, **fields)
    pub.publish(sent)
    deadline = time.monotonic() + 5.0
    while not got and time.monotonic() < deadline:
        bus.spin_once(0.05)
    assert got, f"nothing received on {pub.dds_topic}"
    assert type(got[0]).__idl_typename__ == msgdefs.get_spec(type_name).dds_type_name
    assert to_dict(got[0]) == to_dict(sent)
    return got[0]


def test_round_trip_joint_state(local_bus):
    m = _round_trip(local_bus, JS, "joint_states", {
        "header": {"stamp": {"sec": 12, "nanosec": 345}, "frame_id": "base_link"},
        "name": ["theta1", "d2", "d3"], "position": [0.1, 0.5, 1.0], "velocity": [-0.25, 0.0, 3.5],
        "effort": [1e-3, 2.0, -9.81]})
    assert m.position == [0.1, 0.5, 1.0] and m.header.frame_id == "base_link"


def test_round_trip_joint_trajectory(local_bus):
    m = _round_trip(local_bus, JT, "rpp_controller/joint_trajectory", {
        "joint_names": ["theta1", "d2", "d3"],
        "points": [{"positions": [0.0, 0.3, 0.8], "time_from_start": {"sec": 1, "nanosec": 0}},
                   {"positions": [0.17, 0.5, 1.0], "velocities": [0.0, 0.0, 0.0],
                    "time_from_start": {"sec": 2, "nanosec": 500_000_000}}]})
    assert len(m.points) == 2 and m.points[1].time_from_start.nanosec == 500_000_000


def test_round_trip_fuzzy_state(local_bus):
    FZc = msgdefs.idl_class(FZ)
    m = _round_trip(local_bus, FZ, "rpp_controller/fuzzy_state", {
        "header": {"stamp": {"sec": 3, "nanosec": 1}}, "joint_names": ["theta1", "d2", "d3"],
        "mode": FZc.MODE_FUZZY_PD, "kp": [100.0, 200.0, 300.0], "kd": [20.0, 25.0, 30.0],
        "dw1": [0.1, -0.2, 0.3], "dw2": [0.0, 0.5, -0.5], "saturated": [False, True, False],
        "effort_unsaturated": [1.0, 2.0, 3.0]})
    assert m.saturated == [False, True, False] and m.mode == "fuzzy_pd"


def test_round_trip_controller_state_and_diagnostics(local_bus):
    _round_trip(local_bus, CS, "rpp_controller/controller_state", {
        "joint_names": ["theta1"], "reference": {"positions": [1.0]}, "feedback": {"positions": [0.9]},
        "error": {"positions": [0.1]}, "output": {"effort": [5.0]}, "speed_scaling_factor": 1.0,
        "multi_dof_reference": {"transforms": [{"rotation": {"w": 1.0}}]}})
    _round_trip(local_bus, DA, "/diagnostics", {
        "status": [{"level": 1, "name": "rpp_controller: loop", "message": "ok",
                    "values": [{"key": "rate_hz", "value": "1000.0"}]}]})


# ----------------------------------------------------------------------------------------
# send_setpoint.py


def _run(args, env, timeout=30):
    return subprocess.run([sys.executable, str(SEND), "--topic"] + args, env=env, capture_output=True, text=True,
                          timeout=timeout)


@pytest.mark.parametrize("args,named", [
    ([], "--joints"),
    (["--joints", "theta1=abc"], "--joints"),
    (["--joints", "theta1"], "--joints"),
    (["--joints", "theta1=1,,d2=0"], "--joints"),
    (["--joints", "theta1=1,theta1=2"], "--joints"),
    (["--joints", "theta1=nan"], "--joints"),
    (["--joints", "theta1=1", "--duration", "-1"], "--duration"),
    (["--joints", "theta1=1", "--duration", "soon"], "--duration"),
    (["--joints", "theta1=1", "--duration", "2", "--via", "theta1=0.5"], "--via"),
    (["--joints", "theta1=1,d2=0", "--duration", "2", "--via", "theta1=0.5@1"], "--via"),
    (["--joints", "theta1=1", "--duration", "2", "--via", "theta1=0.5@-1"], "--via"),
    (["--joints", "theta1=1", "--duration", "3", "--via", "theta1=0.5@2", "--via", "theta1=0.6@1"], "--via"),
    (["--joints", "theta1=1", "--duration", "1", "--via", "theta1=0.5@1.5"], "--duration"),
    (["--joints", "theta1=1", "--tolerance", "-0.1"], "--tolerance"),
    (["--joints", "theta1=1", "--tolerance", "d9=0.1"], "--tolerance"),
    (["--joints", "theta1=1", "--timeout", "0"], "--timeout"),
    (["--joints", "theta1=1", "--settle-time", "-1"], "--settle-time"),
    (["--joints", "theta1=1", "--ns", "bad ns"], "--ns"),
    (["--file", "/nonexistent/exc.yaml"], "--file"),
    (["--file", str(SEND.parents[1] / "README.md")], "--file"),
    (["--file", str(SEND.parents[1] / "README.md"), "--joints", "theta1=1"], "--joints and --file"),
])
def test_send_setpoint_bad_arguments(args, named, ros_env):
    r = _run(args, ros_env)
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    assert named in r.stderr, r.stderr
    assert r.stdout == ""


def test_send_setpoint_help(ros_env):
    r = _run(["--help"], ros_env)
    assert r.returncode == 0 and "--joints" in r.stdout and "--settle-time" in r.stdout


def test_send_setpoint_no_controller(ros_env):
    t = time.monotonic()
    r = _run(["--joints", "d2=0.5", "--match-timeout", "1", "--timeout", "5"], ros_env)
    assert r.returncode == 1, r.stderr
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out["settled"] is False and "no subscriber matched" in out["error"]
    assert "backend cyclonedds" in r.stderr
    assert time.monotonic() - t < 20


class FakeArm:
    """A stand-in for rpp_controller + rpp_sim: takes joint_trajectory, moves each joint at
    a constant speed to (final target + bias), publishes joint_states at ~100 Hz with a
    plant-time stamp advancing 10 ms per sample. Joint order differs from the setpoint's and
    an extra joint is present, so matching by name is exercised."""

    def __init__(self, bus, names, q0, bias=None, speed=1.0, dt=0.01, extra=True, stamps=True):
        self.bus, self.names, self.speed, self.dt, self.stamps = bus, list(names), speed, dt, stamps
        self.q = dict(q0)
        self.bias = dict(bias or {})
        self.goal = None
        self.inbox = []
        self.received = []                # every JointTrajectory taken, in order
        self.t = 100.0                    # plant time
        self.extra = extra
        self.sub = bus.subscription("rpp_controller/joint_trajectory", JT, self.inbox, reliable=True, depth=10)
        self.pub = bus.publisher("joint_states", JS, reliable=True, depth=10)
        # as rpp_controller does: send_setpoint knows the controller's reader by this writer
        self.cstate = bus.publisher("rpp_controller/controller_state", CS, reliable=True, depth=10)
        self.published = 0

    def step(self):
        self.bus.spin_once(0.0)
        if self.inbox:
            self.received.extend(self.inbox)
            m = self.inbox[-1]
            self.inbox.clear()
            last = m.points[-1]
            self.goal = {n: last.positions[i] + self.bias.get(n, 0.0) for i, n in enumerate(m.joint_names)}
        if self.goal:
            for n, g in self.goal.items():
                if n in self.q:
                    d = g - self.q[n]
                    self.q[n] += max(-self.speed * self.dt, min(self.speed * self.dt, d))
        self.t += self.dt
        order = list(reversed(self.names)) + (["gripper"] if self.extra else [])
        stamp = float_to_time(self.t) if self.stamps else {"sec": 0, "nanosec": 0}
        self.pub.publish(header={"stamp": stamp, "frame_id": ""}, name=order,
                         position=[self.q.get(n, 0.0) for n in order],
                         velocity=[0.0] * len(order), effort=[0.0] * len(order))
        self.published += 1

    def run_until_exit(self, proc, limit_s):
        deadline = time.monotonic() + limit_s
        nxt = time.monotonic()
        while proc.returncode is None and time.monotonic() < deadline:
            self.step()
            nxt = max(nxt + self.dt, time.monotonic())     # late steps are not caught up in a burst:
            time.sleep(max(0.0, nxt - time.monotonic()))   # wall time per step is never < dt
        return proc.returncode


def _last_json(text):
    lines = [l for l in text.strip().splitlines() if l.startswith("{")]
    assert lines, f"no JSON line in output: {text!r}"
    return json.loads(lines[-1])


RECORDER_STANDIN = """
import sys, time
sys.path.insert(0, sys.argv[1])
from rpp_bus import Bus
b = Bus("recorder_standin", "/arm", backend="cyclonedds")
got = []
b.subscription("rpp_controller/joint_trajectory", "trajectory_msgs/msg/JointTrajectory", got,
               reliable=True, depth=10)
print("ready", flush=True)
deadline = time.monotonic() + 60
while time.monotonic() < deadline:
    b.spin_once(0.05)
    if got:
        print("received", len(got), flush=True)
        got.clear()
"""


def test_send_setpoint_waits_for_the_controllers_own_reader(local_bus, spawn):
    """A recorder's reader matches first (another process); the controller comes 1.5 s later.
    The setpoint is volatile: sent on the first match (as before this test), the controller
    never gets it. send_setpoint must wait for the reader in the participant that publishes
    controller_state, and then both get it."""
    rec = spawn([sys.executable, "-c", RECORDER_STANDIN, str(LAUNCH_SCRIPTS)], name="recorder_standin")
    deadline = time.monotonic() + 15
    while "ready" not in rec.stdout() and time.monotonic() < deadline:
        assert rec.popen.poll() is None, rec.log()
        time.sleep(0.05)
    proc = spawn([sys.executable, str(SEND), "--topic", "--ns", "/arm", "--joints", "theta1=0.1,d2=0.5,d3=1.0",
                  "--no-watch", "--match-timeout", "10", "--timeout", "15"], name="send_setpoint")
    # the old behaviour had sent to the recorder by now (its start, first match + 0.25 s)
    deadline = time.monotonic() + 2.5
    while "received" not in rec.stdout() and time.monotonic() < deadline:
        time.sleep(0.05)
    arm = FakeArm(local_bus("fake_arm", "/arm"), ["theta1", "d2", "d3"], {"theta1": 0.0, "d2": 0.0, "d3": 0.0})
    rc = arm.run_until_exit(proc, 30)
    for _ in range(50):                   # what is still in flight
        arm.step()
        time.sleep(0.01)
    assert rc == 0, proc.log()
    out = _last_json(proc.stdout())
    assert out["controller_matched"] is True and out["acknowledged"] is True, out
    assert len(arm.received) == 1, (len(arm.received), proc.log())
    assert list(arm.received[0].points[0].positions) == [0.1, 0.5, 1.0]
    deadline = time.monotonic() + 10
    while "received 1" not in rec.stdout() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert "received 1" in rec.stdout(), rec.log()


def test_send_setpoint_without_a_controller_state_writer_sends_after_the_match_timeout(local_bus, spawn):
    """A subscriber that is not an rpp_controller (no controller_state writer) still gets the
    setpoint, after --match-timeout, with a warning that says why it waited."""
    bus = local_bus("other", "/arm")
    got = []
    bus.subscription("rpp_controller/joint_trajectory", JT, got, reliable=True, depth=10)
    t0 = time.monotonic()
    proc = spawn([sys.executable, str(SEND), "--topic", "--ns", "/arm", "--joints", "theta1=0.1",
                  "--no-watch", "--match-timeout", "2", "--timeout", "15"], name="send_setpoint")
    deadline = time.monotonic() + 30
    while proc.popen.poll() is None and time.monotonic() < deadline:
        bus.spin_once(0.05)
    bus.spin_for(0.2)
    assert proc.popen.returncode == 0, proc.log()
    out = _last_json(proc.stdout())
    assert out["controller_matched"] is False and out["acknowledged"] is True, out
    assert "no subscriber of /arm/rpp_controller/joint_trajectory belongs to the node publishing" in proc.stderr()
    assert len(got) == 1
    assert time.monotonic() - t0 >= 2.0


@pytest.mark.parametrize("stamps", [True, False], ids=["plant_time", "wall_time"])
def test_send_setpoint_step_settles_on_fake_controller(local_bus, spawn, stamps):
    names = ["theta1", "d2", "d3"]
    bias = {"theta1": 0.0005, "d2": -0.001, "d3": 0.0}
    arm = FakeArm(local_bus("fake_arm", "/arm"), names, {n: 0.0 for n in names}, bias=bias, speed=1.0,
                  stamps=stamps)
    proc = spawn([sys.executable, str(SEND), "--topic", "--ns", "/arm", "--joints", "theta1=10deg,d2=0.5,d3=1.0",
                  "--timeout", "15"], name="send_setpoint")
    rc = arm.run_until_exit(proc, 40)
    assert rc == 0, proc.log()
    out = _last_json(proc.stdout())
    assert out["settled"] is True
    target = {"theta1": math.radians(10), "d2": 0.5, "d3": 1.0}
    for j in names:
        assert out["final_error"][j] == pytest.approx(-bias[j], abs=1e-9), out
    assert out["time_base"] == ("stamp" if stamps else "wall")
    # d3 travels 1.0 at 1.0/s: it enters the 0.002 band after ~0.998 s of plant time (+ reaction
    # lag); in wall time the fake's 10 ms steps may run late (a loaded machine): looser bounds
    slack = 1.0 if stamps else 2.5
    assert 0.9 < out["settling_time_s"] < 1.0 + 0.4 * slack, out
    assert 0.45 < out["iae"]["d3"] < 0.5 + 0.3 * slack, out      # ~0.5 for the ramp, plus the lag
    assert 0.01 < out["iae"]["theta1"] < 0.02 + 0.05 * slack, out
    assert out["samples"] > 50
    # what the controller received: one message, a step (one point at t=0), degrees converted
    assert len(arm.received) == 1
    m = arm.received[0]
    assert list(m.joint_names) == names and len(m.points) == 1
    assert time_to_float(m.points[0].time_from_start) == 0.0
    assert list(m.points[0].positions) == [pytest.approx(target[j], abs=1e-12) for j in names]
    assert "backend cyclonedds" in proc.stderr()


def test_send_setpoint_path_message_and_timeout(local_bus, spawn):
    """Via points and duration give a multi-point path; a joint that never reaches the band times out."""
    names = ["theta1", "d2"]
    arm = FakeArm(local_bus("fake_arm2", "/"), names, {n: 0.0 for n in names},
                  bias={"d2": 0.01}, speed=2.0, extra=False)
    proc = spawn([sys.executable, str(SEND), "--topic", "--joints", "theta1=0.2,d2=0.4", "--duration", "0.5",
                  "--via", "theta1=0.1,d2=0.2@0.2", "--via", "theta1=15deg,d2=0.3@0.4",
                  "--timeout", "2", "--tolerance", "0.001,theta1=0.05deg"], name="send_setpoint")
    rc = arm.run_until_exit(proc, 30)
    assert rc == 1, proc.log()
    out = _last_json(proc.stdout())
    assert out["settled"] is False and out["settling_time_s"] is None
    assert out["final_error"]["d2"] == pytest.approx(-0.01, abs=1e-9)
    assert out["final_error"]["theta1"] == pytest.approx(0.0, abs=1e-9)
    assert out["tolerance"] == {"theta1": pytest.approx(math.radians(0.05)), "d2": 0.001}
    assert len(arm.received) == 1, "fake controller got no trajectory"
    m = arm.received[0]
    assert list(m.joint_names) == names
    assert [list(p.positions) for p in m.points] == [
        [0.1, 0.2], [pytest.approx(math.radians(15)), 0.3], [0.2, 0.4]]
    assert [time_to_float(p.time_from_start) for p in m.points] == [
        pytest.approx(0.2), pytest.approx(0.4), pytest.approx(0.5)]


# ----------------------------------------------------------------------------------------
# monitor.py


def test_monitor_once_prints_a_snapshot(local_bus, spawn):
    bus = local_bus("fake_nodes", "/arm")
    names = ["theta1", "d2", "d3"]
    pubs = {
        "js": bus.publisher("joint_states", JS, reliable=True),
        "cs": bus.publisher("rpp_controller/controller_state", CS, reliable=True),
        "fz": bus.publisher("rpp_controller/fuzzy_state", FZ, reliable=True),
        "dg": bus.publisher("/diagnostics", DA, reliable=True),
    }
    proc = spawn([sys.executable, str(MONITOR), "--ns", "/arm", "--once", "--json", "--timeout", "15",
                  "--gather", "3"], name="monitor")
    deadline = time.monotonic() + 30
    i = 0
    while proc.returncode is None and time.monotonic() < deadline:
        pubs["js"].publish(header={"stamp": float_to_time(5.0 + i * 0.01)}, name=names,
                           position=[0.1, 0.2, 0.3], velocity=[0.0, 0.01, 0.02], effort=[1.5, 2.5, 3.5])
        pubs["cs"].publish(joint_names=names, reference={"positions": [0.11, 0.21, 0.31]},
                           error={"positions": [0.01, 0.01, 0.01]}, output={"effort": [1.5, 2.5, 3.5]})
        pubs["fz"].publish(joint_names=names, mode="fuzzy_pd", kp=[100.0, 200.0, 300.0], kd=[10.0, 20.0, 30.0],
                           dw1=[0.1, 0.2, 0.3], dw2=[0.4, 0.5, 0.6], saturated=[False, True, False])
        if i % 10 == 0:
            pubs["dg"].publish(status=[{"level": 0, "name": "rpp_controller: loop", "message": "ok",
                                        "values": [{"key": "rate_hz", "value": "999.8"},
                                                   {"key": "overruns", "value": "0"}]}])
        i += 1
        time.sleep(0.02)
    assert proc.wait(5) == 0, proc.log()
    snap = _last_json(proc.stdout())
    j = snap["joints"]
    assert list(j) == names
    assert j["d2"]["position"] == 0.2 and j["d3"]["effort"] == 3.5
    assert j["theta1"]["reference"] == 0.11 and j["theta1"]["error"] == 0.01
    assert j["d3"]["kp"] == 300.0 and j["d2"]["saturated"] is True and j["theta1"]["dw2"] == 0.4
    assert snap["mode"] == "fuzzy_pd"
    d = snap["diagnostics"]["rpp_controller: loop"]
    assert d["level"] == 0 and d["values"] == {"rate_hz": "999.8", "overruns": "0"}


def test_monitor_once_times_out_without_data(spawn):
    proc = spawn([sys.executable, str(MONITOR), "--once", "--timeout", "1"], name="monitor")
    assert proc.wait(30) == 1, proc.log()
    assert "no joint_states" in proc.stderr()
    assert "(no joint data yet)" in proc.stdout()


# ----------------------------------------------------------------------------------------
# backend selection, and the rclpy code path against a minimal stand-in of rclpy's API
# (rclpy itself is absent here; on a Jazzy machine the real one is used)

_RCLPY_STUB = {
    "rclpy/__init__.py": '''
CALLS = {"init": [], "node": []}
_TOPICS = {}
def init(*, args=None, context=None, domain_id=None, signal_handler_options=None):
    CALLS["init"].append({"domain_id": domain_id, "signals": signal_handler_options})
    context.ok = True
def create_node(node_name, *, context=None, namespace=None, **kw):
    from rclpy.node import Node
    CALLS["node"].append((node_name, namespace))
    return Node(node_name, namespace)
''',
    "rclpy/context.py": '''
class Context:
    ok = False
    def try_shutdown(self):
        self.ok = False
''',
    "rclpy/signals.py": '''
import enum
class SignalHandlerOptions(enum.Enum):
    NO = 0
    ALL = 1
''',
    "rclpy/qos.py": '''
import enum
class ReliabilityPolicy(enum.Enum):
    RELIABLE = 1
    BEST_EFFORT = 2
class DurabilityPolicy(enum.Enum):
    TRANSIENT_LOCAL = 1
    VOLATILE = 2
class HistoryPolicy(enum.Enum):
    KEEP_LAST = 1
class QoSProfile:
    def __init__(self, **kw):
        self.__dict__.update(kw)
''',
    "rclpy/node.py": '''
import rclpy
class _Pub:
    def __init__(self, cls, topic, qos):
        self.cls, self.topic, self.qos = cls, topic, qos
    def publish(self, msg):
        assert isinstance(msg, self.cls), (type(msg), self.cls)
        for s in rclpy._TOPICS.get(self.topic, []):
            s.pending.append(msg)
    def get_subscription_count(self):
        return len(rclpy._TOPICS.get(self.topic, []))
class _Sub:
    def __init__(self, cls, topic, cb, qos):
        self.cls, self.topic, self.callback, self.qos, self.pending = cls, topic, cb, qos, []
class Node:
    def __init__(self, name, namespace):
        self.name, self.namespace, self.subs = name, namespace, []
    def create_publisher(self, cls, topic, qos):
        return _Pub(cls, topic, qos)
    def create_subscription(self, cls, topic, cb, qos):
        s = _Sub(cls, topic, cb, qos)
        rclpy._TOPICS.setdefault(topic, []).append(s)
        self.subs.append(s)
        return s
    def count_publishers(self, topic):
        return 1
    def destroy_node(self):
        pass
''',
    "rclpy/executors.py": '''
class SingleThreadedExecutor:
    def __init__(self, *, context=None):
        self.nodes = []
    def add_node(self, node):
        self.nodes.append(node)
    def spin_once(self, timeout_sec=None):
        for n in self.nodes:
            for s in n.subs:
                if s.pending:
                    s.callback(s.pending.pop(0))
                    return
    def shutdown(self, timeout_sec=None):
        return True
''',
    "_msgstub.py": '''
def msg_class(name, fields):
    def __init__(self, **kw):
        for f, default in fields.items():
            setattr(self, f, kw.pop(f) if f in kw else default())
        assert not kw, kw
    return type(name, (), {"__init__": __init__, "__module__": "x.msg._" + name.lower()})
''',
    "builtin_interfaces/__init__.py": "",
    "builtin_interfaces/msg/__init__.py": '''
from _msgstub import msg_class
Time = msg_class("Time", {"sec": int, "nanosec": int})
Time.__module__ = "builtin_interfaces.msg._time"
''',
    "std_msgs/__init__.py": "",
    "std_msgs/msg/__init__.py": '''
from _msgstub import msg_class
from builtin_interfaces.msg import Time
Header = msg_class("Header", {"stamp": Time, "frame_id": str})
Header.__module__ = "std_msgs.msg._header"
''',
    "sensor_msgs/__init__.py": "",
    "sensor_msgs/msg/__init__.py": '''
from _msgstub import msg_class
from std_msgs.msg import Header
JointState = msg_class("JointState", {"header": Header, "name": list, "position": list,
                                      "velocity": list, "effort": list})
JointState.__module__ = "sensor_msgs.msg._joint_state"
''',
    "diagnostic_msgs/__init__.py": "",
    "diagnostic_msgs/msg/__init__.py": '''
from _msgstub import msg_class
KeyValue = msg_class("KeyValue", {"key": str, "value": str})
KeyValue.__module__ = "diagnostic_msgs.msg._key_value"
DiagnosticStatus = msg_class("DiagnosticStatus", {"level": bytes, "name": str, "message": str,
                                                  "hardware_id": str, "values": list})
DiagnosticStatus.__module__ = "diagnostic_msgs.msg._diagnostic_status"
''',
}

_RCLPY_PROBE = '''
import sys, json
sys.path.insert(0, %r)
import rclpy
from rpp_bus import Bus, to_dict
b = Bus("probe", "/arm", domain_id=7)
assert b.backend == "rclpy", b.backend
got = []
s = b.subscription("joint_states", "sensor_msgs/msg/JointState", got, reliable=False, depth=5)
p = b.publisher("rpp_controller/x", "sensor_msgs/msg/JointState", transient_local=True)
p2 = b.publisher("joint_states", "sensor_msgs/msg/JointState")
assert b.wait_for_matched(p2, 1.0) and not b.wait_for_matched(p, 0.1) and b.wait_for_matched(s, 0.1)
p2.publish(header={"stamp": {"sec": 3, "nanosec": 4}}, name=["d2"], position=[0.5])
p2.publish(name=["d3"], position=[1.0])
n = b.spin_once(0.1)
st = b.make("diagnostic_msgs/msg/DiagnosticStatus", level=2, values=[{"key": "k", "value": "v"}])
print(json.dumps({
    "n": n, "got": [to_dict(m) for m in got], "topic": p.topic, "sub_topic": s.topic,
    "init": [{"domain_id": c["domain_id"], "signals": str(c["signals"])} for c in rclpy.CALLS["init"]],
    "node": rclpy.CALLS["node"], "level": repr(st.level), "status": to_dict(st),
    "pub_qos": [p._handle[1].qos.reliability.name, p._handle[1].qos.durability.name, p._handle[1].qos.depth],
    "sub_qos": [s._handle[1].qos.reliability.name, s._handle[1].qos.depth]}))
b.close()
'''


def test_rclpy_backend_code_path_with_a_stand_in(tmp_path, ros_env):
    stub = tmp_path / "stub"
    for rel, text in _RCLPY_STUB.items():
        (stub / rel).parent.mkdir(parents=True, exist_ok=True)
        (stub / rel).write_text(text)
    env = dict(ros_env, PYTHONPATH=str(stub))
    env.pop("RPP_BUS_BACKEND")
    r = subprocess.run([sys.executable, "-c", _RCLPY_PROBE % str(LAUNCH_SCRIPTS)], env=env,
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out["n"] == 2
    assert out["got"][0]["header"]["stamp"] == {"sec": 3, "nanosec": 4} and out["got"][1]["position"] == [1.0]
    assert out["topic"] == "/arm/rpp_controller/x" and out["sub_topic"] == "/arm/joint_states"
    assert out["init"] == [{"domain_id": 7, "signals": "SignalHandlerOptions.NO"}]
    assert out["node"] == [["probe", "/arm"]]
    assert out["level"] == "b'\\x02'" and out["status"]["level"] == 2
    assert out["status"]["values"] == [{"key": "k", "value": "v"}]
    assert out["pub_qos"] == ["RELIABLE", "TRANSIENT_LOCAL", 10] and out["sub_qos"] == ["BEST_EFFORT", 5]

    # RPP_BUS_BACKEND=cyclonedds wins over an importable rclpy; without rclpy, auto falls back
    probe = ("import sys; sys.path.insert(0, %r)\nfrom rpp_bus import Bus\nb = Bus('p')\n"
             "print(b.backend, '|', b.fallback_reason)\nb.close()\n" % str(LAUNCH_SCRIPTS))
    r = subprocess.run([sys.executable, "-c", probe], env=dict(env, RPP_BUS_BACKEND="cyclonedds"),
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and r.stdout.startswith("cyclonedds | None"), r.stderr
    env.pop("PYTHONPATH")
    r = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith(("cyclonedds | rclpy not importable", "rclpy | None")), r.stdout
