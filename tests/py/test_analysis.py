"""Tests of the bag analysis (analysis/): reading rosbag2 bags with ``rosbags``, the
step-response metrics, the plots and the PD vs fuzzy-PD comparison.

(a) the real ROS 2 Jazzy fixture bag (tests/fixtures/rosbag2-jazzy-mcap, or
    ../shared/fixtures/... beside the repository) decodes to what its publisher sent;
(b) synthetic bags written here with ``rosbags.rosbag2.Writer`` (MCAP, Jazzy typestore
    plus the custom rpp_msgs/FuzzyPdState) whose joint_states follow known analytic
    responses: e(t) = e0·exp(−t/τ) (PD run) and a second-order underdamped step response
    (fuzzy-PD run, under the namespace /arm); metrics against the closed forms, and the
    IAE against a diagnostics ``iae_<joint>`` computed by the controller's trapezoid rule;
(c) plot_run.py and compare_runs.py on those bags: PNGs and the Markdown table.
"""
from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import matplotlib  # noqa: E402,F401  (requirements.txt: a missing install fails here, loudly)
import rosbags  # noqa: E402,F401

REPO = Path(__file__).resolve().parents[2]
ANALYSIS = REPO / "analysis"
sys.path.insert(0, str(ANALYSIS))
import bagtools  # noqa: E402


def _fixture_dir() -> Path:
    for p in (os.environ.get("RPP_BAG_FIXTURE"), REPO / "tests" / "fixtures" / "rosbag2-jazzy-mcap",
              REPO.parent / "shared" / "fixtures" / "rosbag2-jazzy-mcap"):
        if p and (Path(p) / "metadata.yaml").is_file():
            return Path(p)
    return Path("/nonexistent")


FIXTURE = _fixture_dir()
PNG_SIG = b"\x89PNG\r\n\x1a\n"

# ----------------------------------------------------------------------------- (a) fixture


@pytest.fixture(scope="module")
def fixture_run():
    if not (FIXTURE / "metadata.yaml").is_file():
        pytest.skip("fixture bag rosbag2-jazzy-mcap not found (shared/fixtures)")
    return bagtools.load_run(FIXTURE)


def test_fixture_counts(fixture_run):
    r = fixture_run
    assert {t: i.count for t, i in r.topics.items()} == {
        "/joint_states": 200, "/joint_commands": 200, "/rpp_controller/joint_trajectory": 1,
        "/diagnostics": 2, "/clock": 200}
    assert r.count("joint_states") == 200 and r.count("joint_commands") == 200
    assert r.count("rpp_controller/joint_trajectory") == 1 and r.count("/diagnostics") == 2
    assert r.count("/clock") == 200
    # only standard types in the bag: nothing taken from it (the custom types come from the repo)
    assert "bag" not in r.type_sources.values()
    for info in r.topics.values():         # log times in order
        assert np.all(np.diff(info.log_ns) >= 0)


def test_fixture_values(fixture_run):
    r = fixture_run
    js, jc = r.joint_states, r.joint_commands
    assert js.names == ["theta1", "d2", "d3"]
    k = np.arange(200)
    np.testing.assert_allclose(js.col("position", "theta1"), math.radians(30) - k * 1e-3, rtol=0, atol=1e-12)
    np.testing.assert_allclose(js.col("position", "d2"), 0.1 + k * 1e-3, rtol=0, atol=1e-12)
    np.testing.assert_allclose(js.col("position", "d3"), 0.5 + 2 * k * 1e-3, rtol=0, atol=1e-12)
    assert js.position[57].tolist() == [math.radians(30) - 57e-3, 0.1 + 57e-3, 0.5 + 57 * 2e-3]
    np.testing.assert_array_equal(js.velocity, np.tile([0.1, 0.2, 0.3], (200, 1)))
    np.testing.assert_array_equal(js.effort, np.tile([1.5, 49.05, 0.25], (200, 1)))
    np.testing.assert_array_equal(jc.col("effort", "theta1"), k.astype(float))
    np.testing.assert_array_equal(jc.col("effort", "d2"), np.full(200, 49.05))
    np.testing.assert_array_equal(jc.col("effort", "d3"), -k.astype(float))
    assert np.isnan(jc.position).all()     # effort-only commands
    # stamps: increasing, commands answer the state with the same stamp, /clock = the publish stamps
    assert np.all(np.diff(js.stamp_ns) > 0)
    np.testing.assert_array_equal(jc.stamp_ns, js.stamp_ns)
    np.testing.assert_array_equal(r.clock_ns, js.stamp_ns)
    # the setpoint: one point, 10°, 0.5, 1.0, time_from_start 0, stamped like the 11th state
    (sp,) = r.setpoints
    assert sp.joint_names == ["theta1", "d2", "d3"] and sp.is_step and sp.times_s == [0.0]
    assert sp.target == pytest.approx({"theta1": math.radians(10), "d2": 0.5, "d3": 1.0}, abs=1e-15)
    assert sp.stamp_ns == js.stamp_ns[10] and sp.start_ns == js.stamp_ns[10] and sp.start_source == "header"
    # diagnostics: two arrays with one OK status each
    assert len(r.diagnostics) == 2
    for d in r.diagnostics:
        assert d.name == "rpp_controller: loop" and d.level == 0 and d.message == "ok"
        assert d.values == {"rate_hz": "1000.0", "missed_cycles": "0"}
    assert r.controller_status_name() == "rpp_controller: loop"
    lp = bagtools.loop_stats(r)
    assert lp["rate_hz"] == 1000.0 and lp["missed_cycles"] == 0.0 and lp["jitter_p99_us"] is None


def test_fixture_metrics(fixture_run):
    """Metrics on a bag the project did not write: IAE = trapezoid over the stamps from the setpoint."""
    r = fixture_run
    m = bagtools.step_metrics(r)
    js = r.joint_states
    t = (js.stamp_ns[10:] - js.stamp_ns[10]) * 1e-9
    for j, target in (("theta1", math.radians(10)), ("d2", 0.5), ("d3", 1.0)):
        e = js.col("position", j)[10:] - target
        jm = m["joints"][j]
        assert jm["iae"] == pytest.approx(float(np.sum(0.5 * (np.abs(e[1:]) + np.abs(e[:-1])) * np.diff(t))), rel=1e-12)
        assert jm["initial_position"] == js.col("position", j)[10]
        assert jm["settling_time_s"] is None           # never gets there
        assert jm["overshoot_pct"] == 0.0
        assert jm["final_error"] == pytest.approx(e[-1], abs=1e-15)
        assert jm["effort_source"] == "/joint_commands"
    assert m["joints"]["theta1"]["peak_effort"] == 199.0 and m["joints"]["d2"]["peak_effort"] == 49.05
    assert m["joints"]["d2"]["rms_effort"] == pytest.approx(49.05, rel=1e-12)
    assert m["iae_theta1_deg_s"] == pytest.approx(math.degrees(m["joints"]["theta1"]["iae"]))
    assert m["samples"] == 190


def test_fixture_plot_run(fixture_run, tmp_path):
    out = tmp_path / "fx"
    res = subprocess.run([sys.executable, str(ANALYSIS / "plot_run.py"), str(FIXTURE), "--out", str(out)],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    for name in ("position.png", "velocity.png", "effort.png"):
        _check_png(out / name)
    assert not (out / "fuzzy_gains.png").exists()     # no fuzzy_state in that bag
    assert json.loads((out / "metrics.json").read_text())["joints"]["d3"]["target"] == 1.0


# ----------------------------------------------------------------------------- (b) synthetic bags

JOINTS = ["theta1", "d2", "d3"]
Q0 = {"theta1": math.radians(30), "d2": 0.1, "d3": 0.5}
QT = {"theta1": math.radians(10), "d2": 0.5, "d3": 1.0}
GAIN = {"theta1": 40.0, "d2": 300.0, "d3": 150.0}    # u = −GAIN·e: peak/RMS effort in closed form
G_APPLIED = {"theta1": 1.5, "d2": 49.05, "d3": 0.25}  # joint_states effort (must not be used)
DT_NS = 1_000_000
N_PRE = 100             # samples before the setpoint
N_POST = 3000           # samples from the setpoint on (t = 0 … 2.999 s)
BASE_NS = 1_700_000_000 * 1_000_000_000 + 123_456_789
TAU = {"theta1": 0.15, "d2": 0.2, "d3": 0.3}
ZETA = {"theta1": 0.5, "d2": 0.3, "d3": 0.7}
WN = {"theta1": 12.0, "d2": 10.0, "d3": 8.0}
LOOP = {"jitter_p50_us": "3.20", "jitter_p99_us": "12.50", "latency_p50_us": "45.00", "latency_p99_us": "120.00"}
LOOP_FZ = {"jitter_p50_us": "4.10", "jitter_p99_us": "15.75", "latency_p50_us": "52.25", "latency_p99_us": "133.50"}


def f_exp(j, t):
    """e(t)/e0 and its derivative: first order."""
    f = np.exp(-t / TAU[j])
    return f, -f / TAU[j]


def f_under(j, t):
    """e(t)/e0 and its derivative: the standard second-order step response (ζ < 1)."""
    z, wn = ZETA[j], WN[j]
    s = math.sqrt(1 - z * z)
    wd = wn * s
    env = np.exp(-z * wn * t)
    return env * (np.cos(wd * t) + z / s * np.sin(wd * t)), -wn / s * env * np.sin(wd * t)


def controller_iae(stamps_ns, abs_e):
    """The controller's rule (src/node/loop_core.rs), written out sample by sample."""
    iae, prev = 0.0, None
    for t, a in zip(stamps_ns, abs_e):
        if prev is not None and t > prev[0]:
            iae += (a + prev[1]) * (0.5 * (t - prev[0]) * 1e-9)
        prev = (t, a)
    return iae


def write_bag(path: Path, shape, ns: str = "", mode: str = "pd", cs_every: int = 1, loop=LOOP):
    """A run as the nodes would record it; returns the expected per-joint values."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    ts, _ = bagtools.make_typestore()          # Jazzy + control_msgs + rpp_msgs from the .msg text
    T = ts.types
    Time, Duration = T["builtin_interfaces/msg/Time"], T["builtin_interfaces/msg/Duration"]
    Header = T["std_msgs/msg/Header"]
    JointState = T["sensor_msgs/msg/JointState"]
    JTP = T["trajectory_msgs/msg/JointTrajectoryPoint"]
    MDP = T["trajectory_msgs/msg/MultiDOFJointTrajectoryPoint"]
    JT = T["trajectory_msgs/msg/JointTrajectory"]
    CS = T["control_msgs/msg/JointTrajectoryControllerState"]
    FZ = T["rpp_msgs/msg/FuzzyPdState"]
    DA, DS, KV = (T["diagnostic_msgs/msg/DiagnosticArray"], T["diagnostic_msgs/msg/DiagnosticStatus"],
                  T["diagnostic_msgs/msg/KeyValue"])
    Clock = T["rosgraph_msgs/msg/Clock"]

    def tm(ns_):
        return Time(sec=ns_ // 1_000_000_000, nanosec=ns_ % 1_000_000_000)

    def hdr(ns_):
        return Header(stamp=tm(ns_), frame_id="")

    def arr(xs):
        return np.asarray(xs, dtype=np.float64)

    def jtp(pos=(), vel=(), eff=()):
        return JTP(positions=arr(pos), velocities=arr(vel), accelerations=arr([]), effort=arr(eff),
                   time_from_start=Duration(sec=0, nanosec=0))

    def mdp():
        return MDP(transforms=[], velocities=[], accelerations=[], time_from_start=Duration(sec=0, nanosec=0))

    pre = (ns.rstrip("/") + "/") if ns else "/"
    fqn = f"{pre}rpp_controller"
    n = N_PRE + N_POST
    stamps = BASE_NS + np.arange(n, dtype=np.int64) * DT_NS
    t = (np.arange(n) - N_PRE) * 1e-3
    tp = np.clip(t, 0.0, None)
    pos, vel = {}, {}
    for j in JOINTS:
        f, df = shape(j, tp)
        e0 = Q0[j] - QT[j]
        pos[j] = np.where(t < 0, Q0[j], QT[j] + e0 * f)
        vel[j] = np.where(t < 0, 0.0, e0 * df)
    err = {j: pos[j] - QT[j] for j in JOINTS}
    effort = {j: np.where(t < 0, 0.0, -GAIN[j] * err[j]) for j in JOINTS}

    msgs = []   # (log_ns, topic, msgtype, msg)

    def add(log_ns, topic, msgtype, msg):
        msgs.append((int(log_ns), topic, msgtype, msg))

    cmd_order = ["d2", "d3", "theta1"]     # other orders than joint_states: matched by name
    fz_order = ["d3", "theta1", "d2"]
    running_iae = {j: 0.0 for j in JOINTS}
    diag_iae = {}
    for k in range(n):
        s = int(stamps[k])
        add(s + 100_000, pre + "joint_states", "sensor_msgs/msg/JointState",
            JointState(header=hdr(s), name=JOINTS, position=arr([pos[j][k] for j in JOINTS]),
                       velocity=arr([vel[j][k] for j in JOINTS]), effort=arr([G_APPLIED[j] for j in JOINTS])))
        add(s + 100_000, "/clock", "rosgraph_msgs/msg/Clock", Clock(clock=tm(s)))
        add(s + 200_000, pre + "joint_commands", "sensor_msgs/msg/JointState",
            JointState(header=hdr(s), name=cmd_order, position=arr([]), velocity=arr([]),
                       effort=arr([effort[j][k] for j in cmd_order])))
        active = k >= N_PRE
        ref = [QT[j] if active else Q0[j] for j in JOINTS]
        if k % cs_every == 0:
            add(s + 300_000, pre + "rpp_controller/controller_state", "control_msgs/msg/JointTrajectoryControllerState",
                CS(header=hdr(s), joint_names=JOINTS, reference=jtp(ref, [0.0] * 3),
                   feedback=jtp([pos[j][k] for j in JOINTS], [vel[j][k] for j in JOINTS]),
                   error=jtp([err[j][k] if active else 0.0 for j in JOINTS]),
                   output=jtp(eff=[effort[j][k] for j in JOINTS]),
                   multi_dof_joint_names=[], multi_dof_reference=mdp(), multi_dof_feedback=mdp(),
                   multi_dof_error=mdp(), multi_dof_output=mdp(), speed_scaling_factor=1.0))
        dw1 = [float(min(1.0, abs(err[j][k]) / abs(Q0[j] - QT[j]))) if (active and mode == "fuzzy_pd") else 0.0
               for j in fz_order]
        dw2 = [1.0 - d if mode == "fuzzy_pd" else 0.0 for d in dw1]
        add(s + 300_000, pre + "rpp_controller/fuzzy_state", "rpp_msgs/msg/FuzzyPdState",
            FZ(header=hdr(s), joint_names=fz_order, mode=mode,
               kp=arr([100.0 + 50.0 * d for d in dw1]), kd=arr([20.0 + 5.0 * d for d in dw2]),
               dw1=arr(dw1), dw2=arr(dw2), saturated=np.array([False, k == N_PRE, False]),
               effort_unsaturated=arr([effort[j][k] for j in fz_order])))
        if k == N_PRE - 1:   # the setpoint arrives between two states; header stamp 0 (as send_setpoint.py)
            add(s + 500_000, pre + "rpp_controller/joint_trajectory", "trajectory_msgs/msg/JointTrajectory",
                JT(header=hdr(0), joint_names=JOINTS, points=[jtp([QT[j] for j in JOINTS])]))
        # controller diagnostics, once a second and after the last state: the running IAE
        last = k == n - 1
        if active:
            if k > N_PRE:
                for j in JOINTS:
                    running_iae[j] += (abs(err[j][k]) + abs(err[j][k - 1])) * (0.5 * (stamps[k] - stamps[k - 1]) * 1e-9)
            else:
                running_iae = {j: 0.0 for j in JOINTS}
        if (k % 1000 == 500) or last:
            vals = [KV(key="mode", value=mode), KV(key="rate_hz", value="1000.0"),
                    KV(key="cycles", value=str(k + 1)), KV(key="missed_cycles", value="0")]
            vals += [KV(key=key, value=v) for key, v in loop.items()]
            vals += [KV(key=f"iae_{j}", value=repr(float(running_iae[j]))) for j in JOINTS]
            add(s + 400_000, "/diagnostics", "diagnostic_msgs/msg/DiagnosticArray",
                DA(header=hdr(s), status=[DS(level=0, name=f"{fqn}: control loop", message="running",
                                             hardware_id="rpp_arm", values=vals)]))
            add(s + 450_000, "/diagnostics", "diagnostic_msgs/msg/DiagnosticArray",
                DA(header=hdr(s), status=[DS(level=0, name=f"{pre}rpp_sim: plant", message="ok", hardware_id="rpp_arm",
                                             values=[KV(key="cycles", value="1"), KV(key="iae_theta1", value="99")])]))
            if last:
                diag_iae = dict(running_iae)

    msgs.sort(key=lambda m: m[0])
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conns = {}
        for log_ns, topic, msgtype, msg in msgs:
            if topic not in conns:
                conns[topic] = w.add_connection(topic, msgtype, typestore=ts)
            w.write(conns[topic], log_ns, ts.serialize_cdr(msg, msgtype))
    post = slice(N_PRE, n)
    # the controller's rule applied independently of bagtools (sample by sample, pure Python)
    ctrl = {j: controller_iae([int(x) for x in stamps[post]], [abs(float(x)) for x in err[j][post]]) for j in JOINTS}
    assert ctrl == pytest.approx(diag_iae, rel=1e-12)
    return {"stamps": stamps, "t": t, "pos": pos, "vel": vel, "err": err, "effort": effort,
            "diag_iae": diag_iae, "T": (N_POST - 1) * 1e-3, "setpoint_stamp": int(stamps[N_PRE])}


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    d = tmp_path_factory.mktemp("bags")
    pd_bag, fz_bag = d / "pd_exp", d / "fuzzy_under"
    exp_pd = write_bag(pd_bag, f_exp, ns="", mode="pd", cs_every=1, loop=LOOP)
    exp_fz = write_bag(fz_bag, f_under, ns="/arm", mode="fuzzy_pd", cs_every=10, loop=LOOP_FZ)
    return {"pd": pd_bag, "fuzzy": fz_bag, "exp_pd": exp_pd, "exp_fz": exp_fz, "dir": d}


def expected_exp(j, T):
    e0, tau = abs(Q0[j] - QT[j]), TAU[j]
    return {
        "iae": e0 * tau * (1 - math.exp(-T / tau)),
        "settling_time_s": tau * math.log(50.0),
        "overshoot_pct": 0.0,
        "peak_effort": GAIN[j] * e0,
        "rms_effort": GAIN[j] * e0 * math.sqrt(tau / (2 * T) * (1 - math.exp(-2 * T / tau))),
        "final_error": (Q0[j] - QT[j]) * math.exp(-T / tau),
    }


def expected_under(j, T):
    """Overshoot in closed form; IAE, RMS and settling time from the analytic e(t) on a 1 µs grid."""
    z = ZETA[j]
    e0 = abs(Q0[j] - QT[j])
    tt = np.linspace(0.0, T, int(round(T * 1e6)) + 1)
    f, _ = f_under(j, tt)
    a = np.abs(f)
    dt = tt[1] - tt[0]
    iae = e0 * float(np.sum(0.5 * (a[1:] + a[:-1])) * dt)
    rms = GAIN[j] * e0 * math.sqrt(float(np.sum(0.5 * (f[1:] ** 2 + f[:-1] ** 2)) * dt) / T)
    last_out = int(np.nonzero(a > 0.02)[0][-1])
    return {
        "iae": iae,
        "settling_time_s": float(tt[last_out]),
        "overshoot_pct": 100.0 * math.exp(-math.pi * z / math.sqrt(1 - z * z)),
        "peak_effort": GAIN[j] * e0,
        "rms_effort": rms,
        "final_error": float((Q0[j] - QT[j]) * f_under(j, np.array([T]))[0][0]),
    }


def check_metrics(m, expected_fn, T):
    for j in JOINTS:
        jm, ex = m["joints"][j], expected_fn(j, T)
        assert jm["iae"] == pytest.approx(ex["iae"], rel=2e-5), j
        assert jm["settling_time_s"] == pytest.approx(ex["settling_time_s"], abs=5e-6), j
        assert jm["overshoot_pct"] == pytest.approx(ex["overshoot_pct"], abs=5e-4), j
        assert jm["peak_effort"] == pytest.approx(ex["peak_effort"], rel=1e-12), j
        assert jm["rms_effort"] == pytest.approx(ex["rms_effort"], rel=2e-5), j
        assert jm["final_error"] == pytest.approx(ex["final_error"], rel=1e-9, abs=1e-15), j
        assert jm["effort_source"].endswith("/joint_commands")
        assert jm["initial_position"] == pytest.approx(Q0[j], abs=1e-15)
        assert jm["step"] == pytest.approx(QT[j] - Q0[j], abs=1e-15)
    assert m["joints"]["theta1"]["iae_deg_s"] == pytest.approx(math.degrees(m["joints"]["theta1"]["iae"]), rel=1e-12)
    assert m["iae_theta1_deg_s"] == m["joints"]["theta1"]["iae_deg_s"]
    assert "iae_deg_s" not in m["joints"]["d2"]


def test_synthetic_load(bags):
    r = bagtools.load_run(bags["pd"])
    assert r.type_sources == {"rpp_msgs/msg/FuzzyPdState": "bag",
                              "control_msgs/msg/JointTrajectoryControllerState": "bag"}
    n = N_PRE + N_POST
    assert r.count("joint_states") == n and r.count("joint_commands") == n and r.count("/clock") == n
    assert r.count("rpp_controller/fuzzy_state") == n and r.count("rpp_controller/controller_state") == n
    assert r.count("rpp_controller/joint_trajectory") == 1 and r.count("/diagnostics") == 2 * 4
    ex = bags["exp_pd"]
    np.testing.assert_array_equal(r.joint_states.stamp_ns, ex["stamps"])
    np.testing.assert_array_equal(r.joint_states.log_ns, ex["stamps"] + 100_000)
    for j in JOINTS:
        np.testing.assert_array_equal(r.joint_states.col("position", j), ex["pos"][j])
        np.testing.assert_array_equal(r.joint_states.col("velocity", j), ex["vel"][j])
        np.testing.assert_array_equal(r.joint_commands.col("effort", j), ex["effort"][j])  # by name
    assert r.joint_commands.names == ["d2", "d3", "theta1"]
    # fuzzy gains, matched by name (published in the order d3, theta1, d2)
    fz = r.fuzzy
    assert fz.names == ["d3", "theta1", "d2"] and set(fz.mode) == {"pd"}
    np.testing.assert_array_equal(fz.col("kp", "theta1"), np.full(n, 100.0))
    np.testing.assert_array_equal(fz.col("saturated", "theta1"), (np.arange(n) == N_PRE).astype(float))
    np.testing.assert_array_equal(fz.col("effort_unsaturated", "d2"), ex["effort"]["d2"])
    # controller_state and the setpoint's start (found from the reference, exactly the state at the switch)
    cs = r.controller_state
    np.testing.assert_array_equal(cs.col("reference_position", "d3")[N_PRE:], np.full(N_POST, QT["d3"]))
    np.testing.assert_array_equal(cs.col("output_effort", "theta1"), ex["effort"]["theta1"])
    assert (cs.speed_scaling_factor == 1.0).all()
    (sp,) = r.setpoints
    assert sp.stamp_ns == 0 and sp.is_step
    assert sp.start_ns == ex["setpoint_stamp"] and sp.start_source == "controller_state"
    # without controller_state: the first joint state logged after the setpoint — the same one
    r.controller_state = None
    bagtools._resolve_start(r, 0)
    assert sp.start_ns == ex["setpoint_stamp"] and sp.start_source == "log_time"
    # diagnostics: the controller's status is picked, not the sim's
    assert r.controller_status_name() == "/rpp_controller: control loop"
    last = r.diagnostics_last()
    assert last["/rpp_sim: plant"]["iae_theta1"] == "99"
    assert float(last["/rpp_controller: control loop"]["iae_d2"]) == ex["diag_iae"]["d2"]


def test_vendored_types_register():
    """Without a bag the custom types come from the repository's .msg text."""
    ts, src = bagtools.make_typestore()
    assert src == {"rpp_msgs/msg/FuzzyPdState": "repo", "control_msgs/msg/JointTrajectoryControllerState": "repo"}
    fields = list(ts.types["control_msgs/msg/JointTrajectoryControllerState"].__dataclass_fields__)
    assert fields[:12] == ["header", "joint_names", "reference", "feedback", "error", "output",
                           "multi_dof_joint_names", "multi_dof_reference", "multi_dof_feedback",
                           "multi_dof_error", "multi_dof_output", "speed_scaling_factor"]
    assert ts.types["rpp_msgs/msg/FuzzyPdState"].MODE_FUZZY_PD == "fuzzy_pd"


def test_metrics_exponential(bags):
    """e(t) = e0·exp(−t/τ): IAE = e0·τ(1 − e^{−T/τ}), t_s = τ·ln 50, no overshoot."""
    r = bagtools.load_run(bags["pd"])
    m = bagtools.step_metrics(r)
    T = bags["exp_pd"]["T"]
    assert m["window_s"] == pytest.approx(T, abs=1e-12) and m["samples"] == N_POST
    check_metrics(m, expected_exp, T)
    for j in JOINTS:   # controller_state every cycle: its error gives the same integral
        assert m["joints"][j]["iae_tracking"] == pytest.approx(m["joints"][j]["iae"], rel=1e-12)
    assert m["loop"]["jitter_p50_us"] == 3.2 and m["loop"]["latency_p99_us"] == 120.0
    assert m["loop"]["mode"] == "pd" and m["loop"]["missed_cycles"] == 0.0 and m["loop"]["cycles"] == N_PRE + N_POST


def test_metrics_underdamped_namespaced(bags):
    """Second-order response, under /arm, controller_state every 10th cycle."""
    r = bagtools.load_run(bags["fuzzy"], ns="/arm")
    assert r.resolved["joint_states"] == "/arm/joint_states" and r.resolved["/diagnostics"] == "/diagnostics"
    sp = r.setpoints[0]
    assert sp.start_ns == bags["exp_fz"]["setpoint_stamp"] and sp.start_source == "controller_state"
    m = bagtools.step_metrics(r)
    check_metrics(m, expected_under, bags["exp_fz"]["T"])
    assert m["joints"]["theta1"]["overshoot_pct"] == pytest.approx(16.303, abs=1e-3)
    assert m["loop"]["status"] == "/arm/rpp_controller: control loop" and m["loop"]["mode"] == "fuzzy_pd"
    # suffix matching finds the same topics without --ns; a wrong namespace finds none
    r2 = bagtools.load_run(bags["fuzzy"])
    assert r2.resolved["joint_states"] == "/arm/joint_states"
    assert bagtools.load_run(bags["fuzzy"], ns="/other").joint_states is None
    fz = r.fuzzy
    assert set(fz.mode) == {"fuzzy_pd"}
    d = fz.col("dw1", "d2")
    np.testing.assert_allclose(fz.col("kp", "d2"), 100.0 + 50.0 * d, rtol=1e-15)
    np.testing.assert_allclose(fz.col("dw2", "d2")[N_PRE:], 1.0 - d[N_PRE:], rtol=1e-15)


@pytest.mark.parametrize("which", ["pd", "fuzzy"])
def test_iae_matches_controller_diagnostics(bags, which):
    """The bag's IAE agrees with the diagnostics iae_<joint> (the controller's trapezoid rule) within 1 %."""
    r = bagtools.load_run(bags[which])
    m = bagtools.step_metrics(r)
    ex = bags["exp_pd" if which == "pd" else "exp_fz"]
    for j in JOINTS:
        jm = m["joints"][j]
        assert jm["controller_iae"] == ex["diag_iae"][j]
        assert abs(jm["iae_rel_diff"]) < 0.01
        assert abs(jm["iae"] - jm["controller_iae"]) <= 0.01 * jm["controller_iae"]
        assert jm["iae"] == pytest.approx(jm["controller_iae"], rel=1e-9)   # the same rule, in fact


def test_metric_helpers():
    t = np.array([0.0, 0.1, 0.2, 0.3, 0.4])
    e = np.array([1.0, 0.5, 0.03, -0.01, 0.005])
    assert bagtools.settling_time(t, e, 0.02) == pytest.approx(0.2 + 0.1 * (0.03 - 0.02) / (0.03 - 0.01))
    assert bagtools.settling_time(t, np.array([1.0, 0.5, 0.0, 0.0, 0.5]), 0.02) is None
    assert bagtools.settling_time(t, np.zeros(5), 0.02) == 0.0
    assert bagtools.iae_trapezoid(np.array([0, 500_000_000, 1_000_000_000]), np.array([1.0, -1.0, 0.0])) == 0.75
    with pytest.raises(ValueError, match="ambiguous"):
        bagtools.resolve_topic(["/a/joint_states", "/b/joint_states"], "joint_states")
    assert bagtools.resolve_topic(["/a/joint_states", "/b/joint_states"], "joint_states", "/b") == "/b/joint_states"
    assert bagtools.resolve_topic(["/joint_states", "/b/joint_states"], "joint_states") == "/joint_states"


def _start_of(js_ms, cs_ms, ref_at_ms, sp_log_ms):
    """Resolve one step setpoint on a hand-made run: joint_states stamped (and logged) at
    ``js_ms``, controller_state at ``cs_ms`` whose reference is the target from ``ref_at_ms``
    on, the setpoint logged at ``sp_log_ms``. Returns (start in ms, its source)."""
    ms = 1_000_000
    js_ns = np.array(js_ms, dtype=np.int64) * ms
    cs_ns = np.array(cs_ms, dtype=np.int64) * ms
    n = len(cs_ns)
    ref = np.where((cs_ns >= ref_at_ms * ms)[:, None], 0.5, 0.0) * np.ones((n, 1))
    nan = np.full((n, 1), np.nan)
    z = np.zeros((len(js_ns), 1))
    run = bagtools.Run(
        path=Path("/nonexistent"), ns="", topics={}, resolved={},
        joint_states=bagtools.JointSeries("/joint_states", ["j"], js_ns, js_ns, z, z, z),
        joint_commands=None,
        setpoints=[bagtools.Setpoint(0, sp_log_ms * ms, ["j"], [0.0], [[0.5]])],
        fuzzy=None,
        controller_state=bagtools.ControllerStateSeries(
            "/rpp_controller/controller_state", ["j"], cs_ns, cs_ns, ref, nan, nan, nan, nan,
            np.ones(n)),
        diagnostics=[], clock_ns=None, clock_log_ns=None)
    bagtools._resolve_start(run, 0)
    sp = run.setpoints[0]
    return sp.start_ns / ms, sp.start_source


def test_resolve_start_decimated_and_lost_states():
    """A controller_state sample at 15 ms whose reference is the target, the previous one at
    5 ms: the start lies in (5, 15]. Logged after the state of 11 ms, the start is the first
    joint state at or after it. When the joint state the controller answered at 15 ms never
    reached the recorder (a lossy link, CI's two-host test at 10 % loss) and the setpoint was
    logged after the last one recorded, the start is the controller_state stamp itself (this
    used to index past the candidates and raise IndexError)."""
    js = list(range(1, 21))
    assert _start_of(js, [5, 15, 25], 15, 11.5) == (12.0, "controller_state")
    assert _start_of(js, [5, 15, 25], 15, 1.0) == (6.0, "controller_state")
    lost = [t for t in js if t != 15]
    assert _start_of(lost, [5, 15, 25], 15, 14.5) == (15.0, "controller_state")
    assert _start_of(lost, [5, 15, 25], 15, 13.5) == (14.0, "controller_state")


# ----------------------------------------------------------------------------- (c) scripts


def _check_png(p: Path, min_size: int = 15_000):
    assert p.is_file(), p
    data = p.read_bytes()
    assert data[:8] == PNG_SIG, p
    assert len(data) > min_size, (p, len(data))
    w, h = int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
    assert w >= 400 and h >= 300, (p, w, h)


def _run(script, *args):
    res = subprocess.run([sys.executable, str(ANALYSIS / script), *map(str, args)],
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stdout + res.stderr
    return res


def test_plot_run_script(bags, tmp_path):
    out = tmp_path / "fz_plots"
    res = _run("plot_run.py", bags["fuzzy"], "--out", out, "--ns", "/arm")
    for name in ("position.png", "velocity.png", "effort.png", "fuzzy_gains.png"):
        _check_png(out / name)
        assert str(out / name) in res.stdout
    m = json.loads((out / "metrics.json").read_text())
    check_metrics(m, expected_under, bags["exp_fz"]["T"])
    assert m["files"] == ["position.png", "velocity.png", "effort.png", "fuzzy_gains.png"]
    assert re.search(r"theta1: IAE [0-9.]+ rad·s", res.stdout)
    # the default output directory sits beside the bag
    _run("plot_run.py", bags["pd"])
    _check_png(bags["dir"] / "pd_exp_plots" / "fuzzy_gains.png")


def _md_rows(md: str):
    rows = {}
    for line in md.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 8 and cells[0] in JOINTS:
            rows[(cells[0], cells[1])] = cells
    return rows


def _num(cell: str) -> float:
    return float(cell.split()[0])


def test_compare_runs_script(bags, tmp_path):
    out = tmp_path / "cmp"
    res = _run("compare_runs.py", "--pd", bags["pd"], "--fuzzy", bags["fuzzy"], "--out", out)
    for name in ("fig4_position.png", "fig5_effort.png", "fig6_velocity.png"):
        _check_png(out / name)
        assert str(out / name) in res.stdout
    md = (out / "comparison.md").read_text()
    rows = _md_rows(md)
    T_pd, T_fz = bags["exp_pd"]["T"], bags["exp_fz"]["T"]
    for label, fn, T in (("optimal PD", expected_exp, T_pd), ("optimal fuzzy PD", expected_under, T_fz)):
        for j in JOINTS:
            cells = rows[(j, label)]
            ex = fn(j, T)
            # 4 significant digits in the table
            assert _num(cells[2]) == pytest.approx(ex["iae"], rel=6e-4), (j, label, cells)
            assert _num(cells[3]) == pytest.approx(ex["settling_time_s"], rel=6e-4, abs=1e-4), (j, label, cells)
            assert _num(cells[4]) == pytest.approx(ex["overshoot_pct"], rel=6e-4, abs=1e-3), (j, label, cells)
            assert _num(cells[5]) == pytest.approx(ex["peak_effort"], rel=6e-4), (j, label, cells)
            assert _num(cells[6]) == pytest.approx(ex["rms_effort"], rel=6e-4), (j, label, cells)
            unit = "N·m" if j == "theta1" else "N"
            assert cells[5].endswith(unit) and cells[6].endswith(unit)
        deg = re.search(r"\(([0-9.]+) deg·s\)", rows[("theta1", label)][2])
        assert float(deg.group(1)) == pytest.approx(math.degrees(fn("theta1", T)["iae"]), rel=6e-4)
    # loop figures per run
    assert re.search(r"\| optimal PD \| pd \| 3\.2 \| 12\.5 \| 45 \| 120 \| 0 \| 3100 \|", md), md
    assert re.search(r"\| optimal fuzzy PD \| fuzzy_pd \| 4\.1 \| 15\.75 \| 52\.25 \| 133\.5 \| 0 \| 3100 \|", md), md
    # IAE cross-check section
    assert "iae_<joint>" in md and re.search(r"\| optimal PD \| theta1 \| [0-9.]+ \| [0-9.]+ \| -?0\.000 \|", md), md
    cj = json.loads((out / "comparison.json").read_text())
    assert cj["labels"] == ["optimal PD", "optimal fuzzy PD"]
    assert cj["pd"]["joints"]["d3"]["iae"] == pytest.approx(expected_exp("d3", T_pd)["iae"], rel=2e-5)
    assert cj["fuzzy_pd"]["joints"]["d3"]["overshoot_pct"] == pytest.approx(expected_under("d3", T_fz)["overshoot_pct"],
                                                                            abs=2e-3)
    assert cj["fuzzy_pd"]["ns"] == ""       # found by suffix, no --ns given


def test_scripts_fail_cleanly(tmp_path):
    res = subprocess.run([sys.executable, str(ANALYSIS / "plot_run.py"), str(tmp_path / "nope")],
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 2 and "not a rosbag2 directory" in res.stderr
    res = subprocess.run([sys.executable, str(ANALYSIS / "compare_runs.py"), "--pd", str(tmp_path),
                          "--fuzzy", str(tmp_path), "--out", str(tmp_path / "o")],
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 1 and "compare_runs:" in res.stderr


def test_compare_modes_script(bags, tmp_path):
    """analysis/compare_modes.py (demo_payload.sh's comparison) on the two synthetic runs:
    comparison.json carries the closed-form metrics of each, the d2 figure is drawn, no
    estimates figure without adaptive_state, and a malformed --run is refused by name."""
    out = tmp_path / "modes"
    res = _run("compare_modes.py", "--run", f"pd={bags['pd']}", "--run", f"fuzzy_pd={bags['fuzzy']}",
               "--out", out, "--payload-kg", "5")
    _check_png(out / "d2.png")
    assert not (out / "estimates.png").exists()
    assert str(out / "comparison.md") in res.stdout
    j = json.loads((out / "comparison.json").read_text())
    assert j["payload_kg"] == 5.0
    check_metrics(j["runs"]["pd"]["metrics"], expected_exp, bags["exp_pd"]["T"])
    check_metrics(j["runs"]["fuzzy_pd"]["metrics"], expected_under, bags["exp_fz"]["T"])
    md = (out / "comparison.md").read_text()
    assert "| pd | d2 |" in md and "| fuzzy_pd | theta1 |" in md
    bad = subprocess.run([sys.executable, str(ANALYSIS / "compare_modes.py"), "--run", str(bags["pd"])],
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "--run wants LABEL=BAG" in bad.stderr
