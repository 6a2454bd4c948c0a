"""Bad input while the loop runs, and bad parameters at start-up.

* setpoints with NaN/Inf, unknown/duplicate joint names, wrong array lengths, out-of-limit
  targets, and a JointState with NaN from a rogue publisher on joint_states: each refused
  (diagnostics rejected_inputs + 1, last_rejection names the problem), the arm keeps its
  last good setpoint, nothing crashes, missed cycles reported;
* gains_file set at run time to a missing file or a file with a NaN gain, and invalid
  parameter values: refused with a reason, the old gains stay (fuzzy_state.kp unchanged);
  a valid gain file is taken (positive control);
* a bad --params-file: the node does not start (exit code 2, stderr names the parameter
  and the file).
"""
from __future__ import annotations

import math
import re
import subprocess
import time
import warnings

import pytest

pytest.importorskip("cyclonedds")

from node_util import (JOINTS, JS, JT, TARGET, TOL, TUNED_GAINS, Peer, assert_alive,  # noqa: E402
                       ordered, param_client, ros_cmd, trajectory)

CTRL = "/rpp_controller"
CTRL_DIAG = "/rpp_controller: control loop"


def _start(spawn, rust_bin, local_bus, name):
    # state topics at 100 Hz (state_publish_every 10) to keep the test process light
    ctrl = spawn(ros_cmd(rust_bin("rpp_controller"),
                         params={"diagnostics_period": 0.1, "state_publish_every": 10}), name="rpp_controller")
    sim = spawn(ros_cmd(rust_bin("rpp_sim")), name="rpp_sim")
    peer = Peer(local_bus(name))
    peer.listen_standard()
    pub = peer.bus.publisher("rpp_controller/joint_trajectory", JT, reliable=True)
    assert peer.bus.wait_for_matched(pub, 10.0), "controller's trajectory subscription not matched"
    peer.wait(lambda: peer.count("js") > 50 and peer.count("fz") > 5, 10.0, "states flowing")
    peer.spin(0.3)
    return ctrl, sim, peer, pub


def _diag(peer, after=-math.inf, timeout=3.0):
    return peer.wait_diag(CTRL_DIAG, lambda d: True, timeout, "a status", after=after)


def _refused(peer, count_before, pattern, timeout=3.0):
    """Wait for rejected_inputs > count_before with last_rejection matching ``pattern``."""
    rx = re.compile(pattern)
    d = peer.wait_diag(CTRL_DIAG, lambda d: d.num("rejected_inputs") > count_before
                       and rx.search(d.values.get("last_rejection", "")), timeout,
                       f"rejected_inputs > {count_before:.0f} with last_rejection ~ /{pattern}/")
    return d


# ----------------------------------------------------------------------------------------

BAD_SETPOINTS = [
    ("NaN", JOINTS, [math.nan, 0.5, 1.0], r"position of `theta1` = NaN is not finite"),
    ("Inf", JOINTS, [TARGET[0], math.inf, 1.0], r"position of `d2` = inf is not finite"),
    ("-Inf", JOINTS, [TARGET[0], 0.5, -math.inf], r"`d3` = -inf is not finite"),
    ("unknown joint", ["theta1", "d2", "elbow"], [0.1, 0.5, 1.0], r"unknown joint `elbow`"),
    ("too few positions", JOINTS, [0.1, 0.5], r"positions has 2 values for 3 joint_names"),
    ("too many positions", JOINTS, [0.1, 0.5, 1.0, 2.0], r"positions has 4 values for 3 joint_names"),
    ("out of limits", JOINTS, [0.1, 1.5, 1.0], r"`d2` = 1.5 is outside its limits \[0, 1\]"),
    ("below limit", JOINTS, [0.1, 0.5, 0.1], r"`d3` = 0.1 is outside its limits"),
    ("duplicate joint", ["theta1", "theta1", "d3"], [0.1, 0.2, 1.0], r"joint `theta1` named twice"),
    ("no joint names", [], [], r"joint_names is empty"),
]


def test_bad_setpoints_and_states_refused(spawn, rust_bin, local_bus):
    ctrl, sim, peer, pub = _start(spawn, rust_bin, local_bus, "bad_setpoints")
    pub.publish(peer.bus.make(JT, **trajectory(JOINTS, TARGET)))
    peer.wait_settled(TARGET, 10.0)
    d0 = _diag(peer, after=time.monotonic())
    count = d0.num("rejected_inputs")
    cycles0, missed0 = d0.num("cycles"), d0.num("missed_cycles")
    seen = []
    for what, names, pos, pattern in BAD_SETPOINTS:
        fields = trajectory(names, pos)
        if not names:
            fields["points"] = [{"positions": [], "time_from_start": {"sec": 0, "nanosec": 0}}]
        pub.publish(peer.bus.make(JT, **fields))
        d = _refused(peer, count, pattern)
        assert d.num("rejected_inputs") == count + 1, f"{what}: {d.values['rejected_inputs']} after {count}"
        count = d.num("rejected_inputs")
        seen.append((what, d.values["last_rejection"]))

    # a rogue publisher: a JointState with NaN on joint_states (newer stamp than the sim's)
    rogue = peer.bus.publisher("joint_states", JS, reliable=True)
    assert peer.bus.wait_for_matched(rogue, 5.0)
    peer.spin(0.3)
    now = time.time()
    rogue.publish(peer.bus.make(JS, header={"stamp": {"sec": int(now) + 10, "nanosec": 0}, "frame_id": ""},
                                name=JOINTS, position=[math.nan, 0.5, 1.0], velocity=[0.0, 0.0, 0.0],
                                effort=[]))
    d = _refused(peer, count, r"joint_states: `theta1` has non-finite position NaN")
    seen.append(("NaN joint state", d.values["last_rejection"]))
    count = d.num("rejected_inputs")
    rogue.publish(peer.bus.make(JS, header={"stamp": {"sec": int(now) + 11, "nanosec": 0}, "frame_id": ""},
                                name=JOINTS, position=[TARGET[0], 0.5, 1.0], velocity=[0.0, math.inf, 0.0],
                                effort=[]))
    d = _refused(peer, count, r"joint_states: `d2` has non-finite .*velocity inf")
    seen.append(("Inf velocity joint state", d.values["last_rejection"]))

    # still holding the last good setpoint, still running
    peer.spin(0.5)
    q = peer.positions()
    assert all(abs(a - b) < TOL for a, b in zip(q, TARGET)), f"arm left the good setpoint: {q}"
    cs = peer.last("cs")
    ref = ordered(cs.joint_names, cs.reference.positions)
    assert all(abs(r - t) < 1e-12 for r, t in zip(ref, TARGET)), f"reference changed: {ref}"
    d1 = _diag(peer, after=time.monotonic())
    assert d1.values["watchdog"] == "ok", d1.values
    cycles, missed = d1.num("cycles") - cycles0, d1.num("missed_cycles") - missed0
    print("\n[bad input] refusals (last_rejection):")
    for what, r in seen:
        print(f"    {what:>24}: {r}")
    ratio = missed / max(cycles, 1)
    print(f"[bad input] during the bad inputs: {missed:.0f} missed of {cycles:.0f} cycles "
          f"({100 * ratio:.3f} %); since start {d1.values['missed_cycles']} of {d1.values['cycles']}; "
          f"jitter p99 {d1.values.get('jitter_p99_us')} us, max {d1.values.get('jitter_max_us')} us")
    if ratio > 0.001:
        warnings.warn(f"missed cycles {100 * ratio:.3f} % > 0.1 % during the bad-input phase "
                      f"(shared, loaded machine?)")
    assert_alive(ctrl, sim)


# ----------------------------------------------------------------------------------------

def _kp(peer):
    m = peer.last("fz")
    return ordered(m.joint_names, m.kp)


def _write_gains(tmp_path, name, kp_base_text):
    text = TUNED_GAINS.read_text()
    new, n = re.subn(r"kp_base: \[[^\]]*\]", f"kp_base: {kp_base_text}", text)
    assert n == 1
    p = tmp_path / name
    p.write_text(new)
    return p


def test_bad_gain_files_and_parameters_refused(spawn, rust_bin, local_bus, domain_id, tmp_path):
    ctrl, sim, peer, pub = _start(spawn, rust_bin, local_bus, "bad_gains")
    pub.publish(peer.bus.make(JT, **trajectory(JOINTS, TARGET)))
    peer.wait_settled(TARGET, 10.0)
    kp0 = _kp(peer)
    count = _diag(peer, after=time.monotonic()).num("rejected_inputs")
    missing = tmp_path / "no_such_gains.yaml"
    nan_file = _write_gains(tmp_path, "nan_gains.yaml", "[.nan, 150.0, 150.0]")
    neg_file = _write_gains(tmp_path, "neg_gains.yaml", "[150.0, -3.0, 150.0]")
    good_file = _write_gains(tmp_path, "good_gains.yaml", "[100.0, 100.0, 100.0]")
    refusals = []
    with param_client(CTRL, domain_id) as pc:
        before = pc.get_parameters(["gains_file", "fuzzy_pd.kp_base", "mode", "state_timeout", "pd.kd"])
        cases = [
            ("gains_file (missing)", {"gains_file": str(missing)}, [str(missing), "cannot read"]),
            ("gains_file (NaN gain)", {"gains_file": str(nan_file)}, [str(nan_file), "fuzzy_pd.kp_base", "not finite"]),
            ("gains_file (negative)", {"gains_file": str(neg_file)}, [str(neg_file), "fuzzy_pd.kp_base"]),
            ("mode", {"mode": "banana"}, ["mode", "banana"]),
            ("state_timeout", {"state_timeout": -1.0}, ["state_timeout"]),
            ("fuzzy_pd.kp_base NaN", {"fuzzy_pd.kp_base": [math.nan, 150.0, 150.0]}, ["fuzzy_pd.kp_base", "not finite"]),
            ("pd.kd length", {"pd.kd": [1.0, 2.0]}, ["pd.kd", "3"]),
            ("pd.kd type", {"pd.kd": "high"}, ["pd.kd"]),
            ("unknown parameter", {"no_such_parameter": 1.0}, ["no_such_parameter"]),
            ("read-only model", {"model": "paper"}, ["model", "read-only"]),
        ]
        for what, change, words in cases:
            res = pc.set_parameters(change)
            assert len(res) == 1 and not res[0]["successful"], f"{what}: {res}"
            reason = res[0]["reason"]
            missing_words = [w for w in words if w not in reason]
            assert not missing_words, f"{what}: reason {reason!r} lacks {missing_words}"
            refusals.append((what, reason))
        after = pc.get_parameters(["gains_file", "fuzzy_pd.kp_base", "mode", "state_timeout", "pd.kd"])
        assert after == before, f"parameters changed by refused sets: {before} -> {after}"
        n_validated = sum(1 for _, r in refusals if not r.startswith(("Cannot change type", "Setting undeclared")))
        d = peer.wait_diag(CTRL_DIAG, lambda d: d.num("rejected_inputs") >= count + n_validated, 3.0,
                           f"rejected_inputs >= {count + n_validated:.0f}")
        assert "parameter" in d.values.get("last_rejection", ""), d.values
        print("\n[bad params] refused with:")
        for what, r in refusals:
            print(f"    {what:>22}: {r}")
        print(f"[bad params] diagnostics rejected_inputs {count:.0f} -> {d.values['rejected_inputs']} "
              f"(last_rejection {d.values.get('last_rejection')!r})")
        peer.spin(0.3)
        kp1 = _kp(peer)
        # (the scheduled K_P still moves by ~0.1 with the residual error; a gain change moves it by tens)
        assert all(abs(a - b) < 1.0 for a, b in zip(kp0, kp1)), \
            f"fuzzy_state kp changed after refused changes: {kp0} -> {kp1}"

        # positive control: a valid gain file is taken and changes the scheduled K_P
        res = pc.set_parameters({"gains_file": str(good_file)})
        assert res[0]["successful"], res
        peer.wait(lambda: all(abs((b - a) + 50.0) < 1.0 for a, b in zip(kp0, _kp(peer))), 3.0,
                  f"kp to drop by 50 from {kp0} after the good gain file")
        assert pc.get_parameters(["gains_file"])[0] == str(good_file)
    q = peer.positions()
    assert all(abs(a - b) < TOL for a, b in zip(q, TARGET)), q
    assert_alive(ctrl, sim)


# ----------------------------------------------------------------------------------------
# bad --params-file at start-up

BAD_FILES = {
    "negative_timeout": ("/**:\n  ros__parameters:\n    state_timeout: -1.0\n", "state_timeout"),
    "wrong_type": ("/**:\n  ros__parameters:\n    state_timeout: \"soon\"\n", "state_timeout"),
    "nan_gain": ("rpp_controller:\n  ros__parameters:\n    fuzzy_pd:\n      kp_base: [.nan, 150.0, 150.0]\n",
                 "fuzzy_pd.kp_base"),
    "unknown_mode": ("/**:\n  ros__parameters:\n    mode: banana\n", "mode"),
    "bad_rate": ("/**:\n  ros__parameters:\n    rate_hz: 0.0\n", "rate_hz"),
    "yaml_syntax": ("/**:\n  ros__parameters:\n    state_timeout: [0.1\n", None),
    "empty_array": ("/**:\n  ros__parameters:\n    pd.kp: []\n", "pd.kp"),
}


def _run_bad(rust_bin, ros_env, tmp_path, case, exe="rpp_controller"):
    text, param = BAD_FILES[case]
    f = tmp_path / f"{case}.yaml"
    f.write_text(text)
    r = subprocess.run(ros_cmd(rust_bin(exe), "--params-file", str(f)), env=ros_env,
                       capture_output=True, text=True, timeout=20)
    return f, param, r


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_bad_params_file_refused_at_start(rust_bin, ros_env, tmp_path, case):
    f, param, r = _run_bad(rust_bin, ros_env, tmp_path, case)
    err = r.stderr.strip().splitlines()[-1] if r.stderr.strip() else ""
    print(f"\n[params-file {case}] rc {r.returncode}: {err}")
    assert r.returncode == 2, f"rc {r.returncode}; stderr {r.stderr[-2000:]}"
    if param:
        assert param in r.stderr, f"stderr does not name {param}: {err}"


FILE_NAMED_OK = {"yaml_syntax", "empty_array"}


@pytest.mark.parametrize("case", sorted(set(BAD_FILES) - FILE_NAMED_OK))
def test_bad_params_file_error_names_the_file(rust_bin, ros_env, tmp_path, case):
    f, param, r = _run_bad(rust_bin, ros_env, tmp_path, case)
    assert r.returncode == 2
    assert str(f) in r.stderr or f.name in r.stderr, f"stderr does not name {f}: {r.stderr.strip()[-500:]}"


@pytest.mark.parametrize("case", sorted(FILE_NAMED_OK) + ["missing"])
def test_bad_params_file_names_the_file(rust_bin, ros_env, tmp_path, case):
    if case == "missing":
        f = tmp_path / "no_such_params.yaml"
        r = subprocess.run(ros_cmd(rust_bin("rpp_controller"), "--params-file", str(f)), env=ros_env,
                           capture_output=True, text=True, timeout=20)
    else:
        f, _, r = _run_bad(rust_bin, ros_env, tmp_path, case)
    assert r.returncode == 2, r.stderr[-1000:]
    assert str(f) in r.stderr, r.stderr[-1000:]


def test_bad_params_file_sim(rust_bin, ros_env, tmp_path):
    f = tmp_path / "sim_bad.yaml"
    f.write_text("/**:\n  ros__parameters:\n    initial_position: [0.0, 5.0, 0.5]\n")
    r = subprocess.run(ros_cmd(rust_bin("rpp_sim"), "--params-file", str(f)), env=ros_env,
                       capture_output=True, text=True, timeout=20)
    print(f"\n[params-file sim] rc {r.returncode}: {r.stderr.strip().splitlines()[-1] if r.stderr.strip() else ''}")
    assert r.returncode == 2 and "initial_position" in r.stderr, r.stderr[-1000:]


def test_gains_file_updates_parameter_values(spawn, rust_bin, local_bus, domain_id, tmp_path):
    ctrl = spawn(ros_cmd(rust_bin("rpp_controller")), name="rpp_controller")
    good_file = _write_gains(tmp_path, "good_gains.yaml", "[100.0, 100.0, 100.0]")
    with param_client(CTRL, domain_id) as pc:
        assert pc.get_parameters(["fuzzy_pd.kp_base"])[0] == [150.0, 150.0, 150.0]
        res = pc.set_parameters({"gains_file": str(good_file)})
        assert res[0]["successful"], res
        assert pc.get_parameters(["gains_file"])[0] == str(good_file)
        assert pc.get_parameters(["fuzzy_pd.kp_base"])[0] == [100.0, 100.0, 100.0]
    assert_alive(ctrl)
