"""ros2_control-compatible commands (``command_interface:=float64_multi_array``).

A robot under ros2_control takes efforts from ``effort_controllers/JointGroupEffortController``
(``std_msgs/Float64MultiArray`` on ``<controller>/commands``, entries in the order of the
controller's ``joints``) and publishes ``joint_states`` from ``joint_state_broadcaster``
(``sensor_msgs/JointState``, names in the hardware's order). The peer here speaks exactly
those two topics.

(a) the peer is the hardware: it publishes a fixed state (names in its own order) and reads
    ``/effort_controller/commands``; a second controller with the default ``joint_state``
    interface gets the same states and setpoint. Entry k of the array must equal that
    controller's effort for ``joints[k]`` (an order or mapping error cannot pass).
(b) closed loop on ros2_control's topics only: ``rpp_sim`` reads the array too; Table 4's
    step settles; malformed arrays from a third party are refused with a reason, counted,
    and change nothing.
(c) bad ``command_interface`` / ``joints`` values stop the node at start with a message
    that names the parameter.

Run: python3 -m pytest -q tests/py/test_ros2_control.py   (cargo build --workspace first)
"""
from __future__ import annotations

import math
import subprocess
import time

import pytest

pytest.importorskip("cyclonedds")

from node_util import (CS, INFO_LOG, JOINTS, JS, JT, TARGET, TOL, Peer, assert_alive, by_name,  # noqa: E402
                       ros_cmd, trajectory, with_env)

FA = "std_msgs/msg/Float64MultiArray"
HW_ORDER = ["d3", "theta1", "d2"]        # the hardware's (joint_state_broadcaster's) order
CMD_JOINTS = ["d2", "d3", "theta1"]      # the JointGroupEffortController's `joints`
CMD_TOPIC = "/effort_controller/commands"
ARRAY = {"command_interface": "float64_multi_array", "joints": CMD_JOINTS}


def _traj_pub(peer, topic):
    pub = peer.bus.publisher(topic, JT, reliable=True, depth=10)
    assert peer.bus.wait_for_matched(pub, 10.0), f"no subscriber on {topic} within 10 s"
    peer.spin(0.3)
    return pub


def _js(peer, q, v):
    """A joint_state_broadcaster message: names in the hardware's order, stamped now."""
    now = time.time()
    sec = int(now)
    return peer.bus.make(JS, header={"stamp": {"sec": sec, "nanosec": int((now - sec) * 1e9)}, "frame_id": ""},
                         name=HW_ORDER, position=[q[JOINTS.index(n)] for n in HW_ORDER],
                         velocity=[v[JOINTS.index(n)] for n in HW_ORDER], effort=[])


def test_array_equals_joint_state_commands(spawn, rust_bin, local_bus, ros_env):
    exe = rust_bin("rpp_controller")
    common = ["-r", "joint_states:=/joint_states"]
    params = {"state_timeout": 0.5}
    spawn(ros_cmd(exe, "-r", "__ns:=/a", *common, params=params), name="ctl_joint_state",
          env=with_env(ros_env, RUST_LOG=INFO_LOG))
    fa = spawn(ros_cmd(exe, "-r", "__ns:=/b", *common, "-r", f"joint_commands:={CMD_TOPIC}",
                       params={**params, **ARRAY}), name="ctl_array", env=with_env(ros_env, RUST_LOG=INFO_LOG))
    peer = Peer(local_bus("hardware"))
    peer.listen("a", "/a/joint_commands", JS)
    peer.listen("b", CMD_TOPIC, FA)
    states = peer.bus.publisher("/joint_states", JS, reliable=False, depth=10)
    pubs = [_traj_pub(peer, f"/{ns}/rpp_controller/joint_trajectory") for ns in ("a", "b")]
    # near the target, moving a little: efforts unsaturated, distinct per joint, with C(q, q̇) q̇ in them
    q = [TARGET[0] + 0.01, TARGET[1] - 0.02, TARGET[2] + 0.015]
    v = [0.05, -0.03, 0.02]

    def pump(seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            states.publish(_js(peer, q, v))
            peer.spin(0.002)
    pump(1.0)
    assert peer.count("a") > 20 and peer.count("b") > 20, peer.summary()
    for p in pubs:
        p.publish(peer.bus.make(JT, **trajectory(JOINTS, TARGET)))
    pump(1.0)
    peer.clear()
    pump(0.5)
    a = [by_name(list(m.name), list(m.effort)) for _, m in peer.rec["a"]]
    b = [list(m.data) for _, m in peer.rec["b"]]
    assert len(a) > 20 and len(b) > 20, peer.summary()
    assert all(len(x) == 3 for x in b), f"array lengths {sorted({len(x) for x in b})}"
    # constant state and setpoint: every command of each controller is the same
    for k in range(3):
        assert max(x[k] for x in b) - min(x[k] for x in b) < 1e-9, [x[k] for x in b[-5:]]
    ref, arr = a[-1], b[-1]
    print(f"\n[ros2_control] joint_state {ref}  array {dict(zip(CMD_JOINTS, arr))}")
    assert len({round(x, 6) for x in ref.values()}) == 3, f"efforts not distinct: {ref}"
    assert all(abs(x) > 1e-3 for x in ref.values()), ref
    for k, name in enumerate(CMD_JOINTS):
        assert math.isclose(arr[k], ref[name], rel_tol=1e-9, abs_tol=1e-9), \
            f"data[{k}] = {arr[k]} but the effort of {name} is {ref[name]} (joints {CMD_JOINTS})"
    assert_alive(fa)


def test_closed_loop_on_ros2_control_topics(spawn, rust_bin, local_bus, ros_env):
    remap = ["-r", f"joint_commands:={CMD_TOPIC}"]
    env = with_env(ros_env, RUST_LOG=INFO_LOG)
    ctrl = spawn(ros_cmd(rust_bin("rpp_controller"), *remap, params={"state_timeout": 0.5, **ARRAY}),
                 name="rpp_controller", env=env)
    sim = spawn(ros_cmd(rust_bin("rpp_sim"), *remap, params={**ARRAY, "diagnostics_period": 0.2}),
                name="rpp_sim", env=env)
    peer = Peer(local_bus("user"))
    peer.listen("js", "joint_states", JS)
    peer.listen("cmd", CMD_TOPIC, FA)
    peer.listen("cs", "rpp_controller/controller_state", CS)
    peer.listen_diagnostics()
    pub = _traj_pub(peer, "rpp_controller/joint_trajectory")
    peer.wait(lambda: peer.count("js") > 50 and peer.count("cmd") > 50, 10.0, "joint_states and commands to flow")
    t0 = time.monotonic()
    pub.publish(peer.bus.make(JT, **trajectory(JOINTS, TARGET)))
    t_in = peer.wait_settled(TARGET, timeout=10.0)
    print(f"\n[ros2_control loop] settled within {TOL} after {t_in - t0:.3f} s")
    # the array is the controller's output in the order of `joints`
    peer.spin(0.2)
    cs = peer.last("cs")
    out = by_name(list(cs.joint_names), list(cs.output.effort))
    last = list(peer.last("cmd").data)
    assert len(last) == 3
    for k, name in enumerate(CMD_JOINTS):
        assert abs(last[k] - out[name]) < 0.05 * max(1.0, abs(out[name])), (last, out)

    # a third party sends malformed arrays: refused with a reason, counted, the loop goes on
    bad = peer.bus.publisher(CMD_TOPIC, FA, reliable=True, depth=10)
    assert peer.bus.wait_for_matched(bad, 10.0)
    peer.spin(0.3)
    for data in ([1.0, 2.0], [0.0, float("nan"), 0.0]):
        bad.publish(peer.bus.make(FA, layout={"dim": [], "data_offset": 0}, data=data))
    peer.wait(lambda: "has 2 values, needs 3" in sim.stderr() and "is not finite" in sim.stderr(), 5.0,
              "the sim to refuse both arrays", on_fail=lambda: sim.stderr()[-1500:])
    d = peer.wait_diag("/rpp_sim: plant", lambda d: int(d.values.get("rejected_inputs", "0")) >= 2, 5.0,
                       "rejected_inputs >= 2")
    assert "joint_commands" in d.values.get("last_rejection", ""), d.values
    peer.clear("js")
    peer.wait_settled(TARGET, timeout=5.0, hold=0.5)
    assert_alive(ctrl, sim)


CASES = [
    ("rpp_controller", {"command_interface": "effort_array"}, "command_interface"),
    ("rpp_controller", {"joints": ["theta1", "d2", "theta1"]}, "listed twice"),
    ("rpp_controller", {"joints": ["theta1", "d2", "wrist"]}, "`wrist` is not one of joint_names"),
    ("rpp_controller", {"joints": ["theta1", "d2"]}, "joints"),
    ("rpp_sim", {"command_interface": "float64_multi_array", "use_sim_time": True}, "lockstep"),
    ("rpp_sim", {"joints": ["d2", "d2", "d3"]}, "listed twice"),
]


@pytest.mark.parametrize("exe,params,text", CASES, ids=[f"{e}-{t.split()[0]}" for e, _, t in CASES])
def test_bad_interface_parameters_refused_at_start(rust_bin, ros_env, exe, params, text):
    r = subprocess.run(ros_cmd(rust_bin(exe), params=params), env=ros_env, capture_output=True, text=True,
                       timeout=20)
    last = r.stderr.strip().splitlines()[-1] if r.stderr.strip() else ""
    print(f"\n[{exe} {params}] rc {r.returncode}: {last}")
    assert r.returncode == 2, f"rc {r.returncode}; stderr {r.stderr[-1500:]}"
    assert text in r.stderr, f"stderr does not say {text!r}: {r.stderr[-1500:]}"
    name = next(iter(params))
    assert name in r.stderr, f"stderr does not name {name}: {last}"
