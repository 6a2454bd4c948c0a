"""ROS command-line arguments as ros2 run / ros2 launch pass them (bus.md, "Command line"):
``-p name:=value``, ``--params-file`` (``/**`` and node-name keys), ``-r __ns:=``,
``-r __node:=``, ``-r from:=to``, and the exact launch form
``EXE --ros-args -r __node:=x --params-file FILE`` with ``/**: {ros__parameters: {...}}``.
"""
from __future__ import annotations

import time

import pytest

pytest.importorskip("cyclonedds")

from node_util import (CS, FZ, JOINTS, JS, JT, TARGET, Peer, assert_alive, ordered,  # noqa: E402
                       param_client, ros_cmd, trajectory)

DIAG = {"diagnostics_period": 0.1}


def _ctrl(spawn, rust_bin, *args, params=None, name="rpp_controller"):
    p = dict(DIAG)
    p.update(params or {})
    return spawn(ros_cmd(rust_bin("rpp_controller"), *args, params=p), name=name)


def _sim(spawn, rust_bin, *args, params=None, name="rpp_sim"):
    p = dict(DIAG)
    p.update(params or {})
    return spawn(ros_cmd(rust_bin("rpp_sim"), *args, params=p), name=name)


def _diag(peer, name, pred=lambda d: True, timeout=10.0, what="a status"):
    return peer.wait_diag(name, pred, timeout, what)


# ----------------------------------------------------------------------------------------

@pytest.mark.parametrize("value", [0.2, 0.35])
def test_p_state_timeout(spawn, rust_bin, local_bus, domain_id, value):
    ctrl = _ctrl(spawn, rust_bin, params={"state_timeout": value})
    peer = Peer(local_bus("p_arg"))
    peer.listen_diagnostics()
    d = _diag(peer, "/rpp_controller: control loop")
    assert d.values["state_timeout_s"] == str(value), d.values
    with param_client("/rpp_controller", domain_id) as pc:
        assert pc.get_parameters(["state_timeout"]) == [value]
    assert_alive(ctrl)


def _params_file(tmp_path, key, body):
    f = tmp_path / "params.yaml"
    f.write_text(f"{key}:\n  ros__parameters:\n" + "".join(f"    {k}: {v}\n" for k, v in body.items()))
    return f




@pytest.mark.parametrize("key,applies", [("/**", True), ("rpp_controller", True), ("/rpp_controller", True),
                                         ("/*", True),
                                         ("other_node", False)])
def test_params_file_keys(spawn, rust_bin, local_bus, domain_id, tmp_path, key, applies):
    f = _params_file(tmp_path, key, {"mode": "pd", "state_timeout": 0.3})
    ctrl = _ctrl(spawn, rust_bin, "--params-file", f)
    sim = _sim(spawn, rust_bin)
    peer = Peer(local_bus("params_file"))
    peer.listen("fz", "rpp_controller/fuzzy_state", FZ)
    peer.listen_diagnostics()
    peer.wait(lambda: peer.count("fz") > 10 or ctrl.popen.poll() is not None, 10.0, "fuzzy_state")
    assert_alive(ctrl)
    mode = peer.last("fz").mode
    d = _diag(peer, "/rpp_controller: control loop")
    print(f"\n[params-file key {key!r}] fuzzy_state mode {mode}, diagnostics mode {d.values['mode']}, "
          f"state_timeout_s {d.values['state_timeout_s']}")
    if applies:
        assert mode == "pd" and d.values["mode"] == "pd" and d.values["state_timeout_s"] == "0.3", d.values
    else:
        assert mode == "fuzzy_pd" and d.values["state_timeout_s"] != "0.3", d.values
    with param_client("/rpp_controller", domain_id) as pc:
        assert pc.get_parameters(["mode"]) == ["pd" if applies else "fuzzy_pd"]
    assert_alive(ctrl, sim)


def test_params_file_multi_node(spawn, rust_bin, local_bus, tmp_path):
    """One file, a section per node, given to both (as a launch file often does)."""
    f = tmp_path / "arm.yaml"
    f.write_text("rpp_controller:\n  ros__parameters:\n    mode: pd\n    diagnostics_period: 0.1\n"
                 "rpp_sim:\n  ros__parameters:\n    command_timeout: 0.4\n    diagnostics_period: 0.1\n")
    ctrl = spawn(ros_cmd(rust_bin("rpp_controller"), "--params-file", f), name="rpp_controller")
    sim = spawn(ros_cmd(rust_bin("rpp_sim"), "--params-file", f), name="rpp_sim")
    peer = Peer(local_bus("multi"))
    peer.listen_diagnostics()
    d = _diag(peer, "/rpp_controller: control loop", lambda d: d.values["watchdog"] == "ok", what="watchdog ok")
    assert d.values["mode"] == "pd", d.values
    _diag(peer, "/rpp_sim: plant", lambda d: d.values["watchdog"] == "ok", what="watchdog ok")
    assert_alive(ctrl, sim)


def test_p_overrides_params_file(spawn, rust_bin, local_bus, tmp_path):
    f = _params_file(tmp_path, "/**", {"mode": "pd", "state_timeout": 0.3})
    ctrl = _ctrl(spawn, rust_bin, "--params-file", f, params={"state_timeout": 0.4})
    peer = Peer(local_bus("p_over"))
    peer.listen_diagnostics()
    d = _diag(peer, "/rpp_controller: control loop")
    assert d.values["mode"] == "pd" and d.values["state_timeout_s"] == "0.4", d.values
    assert_alive(ctrl)


# ----------------------------------------------------------------------------------------

def test_namespace_arm(spawn, rust_bin, local_bus):
    ctrl = _ctrl(spawn, rust_bin, "-r", "__ns:=/arm")
    sim = _sim(spawn, rust_bin, "-r", "__ns:=/arm")
    peer = Peer(local_bus("ns_arm", namespace="/arm"))
    peer.listen("js", "joint_states", JS)
    peer.listen("cmd", "joint_commands", JS)
    peer.listen("cs", "rpp_controller/controller_state", CS)
    peer.listen_diagnostics()
    root = Peer(local_bus("ns_root", namespace="/"))
    root.listen("js", "joint_states", JS)
    root.listen("cmd", "joint_commands", JS)
    assert peer.subs["js"].dds_topic == "rt/arm/joint_states"
    peer.wait(lambda: peer.count("js") > 50 and peer.count("cmd") > 50 and peer.count("cs") > 50, 10.0,
              "joint_states, joint_commands and controller_state under /arm")
    d = _diag(peer, "/arm/rpp_controller: control loop", lambda d: d.values["watchdog"] == "ok",
              what="watchdog ok")
    _diag(peer, "/arm/rpp_sim: plant", lambda d: d.values["watchdog"] == "ok", what="watchdog ok")
    pub = peer.bus.publisher("rpp_controller/joint_trajectory", JT, reliable=True)
    assert pub.dds_topic == "rt/arm/rpp_controller/joint_trajectory"
    assert peer.bus.wait_for_matched(pub, 10.0)
    peer.spin(0.3)
    pub.publish(peer.bus.make(JT, **trajectory(JOINTS, TARGET)))
    peer.wait_settled(TARGET, 10.0)
    root.spin(0.1)
    assert root.count("js") == 0 and root.count("cmd") == 0, "traffic on the root namespace"
    assert root.subs["js"].matched_count() == 0
    print(f"\n[ns /arm] {peer.count('js')} states, {peer.count('cmd')} commands under rt/arm/...; "
          f"root namespace: {root.count('js')} states; status {d.name!r}")
    assert_alive(ctrl, sim)


def test_namespace_mismatch_not_heard(spawn, rust_bin, local_bus):
    ctrl = _ctrl(spawn, rust_bin, "-r", "__ns:=/arm")
    sim = _sim(spawn, rust_bin, "-r", "__ns:=/other")
    arm = Peer(local_bus("ns_arm2", namespace="/arm"))
    arm.listen("js", "joint_states", JS)
    arm.listen("cmd", "joint_commands", JS)
    arm.listen_diagnostics()
    other = Peer(local_bus("ns_other", namespace="/other"))
    other.listen("js", "joint_states", JS)
    other.wait(lambda: other.count("js") > 50, 10.0, "the sim's states under /other")
    _diag(arm, "/other/rpp_sim: plant")
    t = time.monotonic()
    d = arm.wait_diag("/arm/rpp_controller: control loop", lambda d: True, 5.0, "a status", after=t + 0.5)
    arm.spin(0.2)
    print(f"\n[ns mismatch] controller /arm: watchdog {d.values['watchdog']}, commands_sent "
          f"{d.values['commands_sent']}, cycles {d.values['cycles']}; /arm/joint_states {arm.count('js')}, "
          f"/other/joint_states {other.count('js')}")
    assert d.values["watchdog"] == "stale" and d.values["commands_sent"] == "0", d.values
    assert arm.count("js") == 0 and arm.count("cmd") == 0
    sim_d = arm.diag_last("/other/rpp_sim: plant")
    assert sim_d.values["watchdog"].startswith("command timeout"), sim_d.values
    assert_alive(ctrl, sim)


def test_node_name_remap(spawn, rust_bin, local_bus, domain_id):
    ctrl = _ctrl(spawn, rust_bin, "-r", "__ns:=/arm", "-r", "__node:=ctrl_a")
    sim = _sim(spawn, rust_bin, "-r", "__ns:=/arm")
    peer = Peer(local_bus("node_remap", namespace="/arm"))
    peer.listen("cs", "ctrl_a/controller_state", CS)
    peer.listen("fz", "ctrl_a/fuzzy_state", FZ)
    peer.listen("cs_default", "rpp_controller/controller_state", CS)
    peer.listen_diagnostics()
    d = _diag(peer, "/arm/ctrl_a: control loop", lambda d: d.values["watchdog"] == "ok", what="watchdog ok")
    pub = peer.bus.publisher("ctrl_a/joint_trajectory", JT, reliable=True)
    old = peer.bus.publisher("rpp_controller/joint_trajectory", JT, reliable=True)
    assert pub.dds_topic == "rt/arm/ctrl_a/joint_trajectory"
    assert peer.bus.wait_for_matched(pub, 10.0), "nobody on /arm/ctrl_a/joint_trajectory"
    peer.spin(0.3)
    assert old.matched_count() == 0, "the default node name's trajectory topic is still subscribed"
    pub.publish(peer.bus.make(JT, **trajectory(JOINTS, TARGET)))

    def ref_is_target():
        m = peer.last("cs")
        return m is not None and all(abs(a - b) < 1e-12 for a, b in
                                     zip(ordered(m.joint_names, m.reference.positions), TARGET))
    peer.wait(ref_is_target, 5.0, "controller_state reference == target on ctrl_a/controller_state")
    assert peer.count("cs_default") == 0
    names = sorted({x.name for x in peer.diags})
    assert "/arm/rpp_controller: control loop" not in names, names
    with param_client("/arm/ctrl_a", domain_id) as pc:
        assert pc.get_parameters(["mode"]) == ["fuzzy_pd"]
    print(f"\n[__node:=ctrl_a] status names {names}; {peer.count('cs')} states on ctrl_a/controller_state")
    assert_alive(ctrl, sim)


def test_topic_remap(spawn, rust_bin, local_bus):
    ctrl = _ctrl(spawn, rust_bin, "-r", "joint_commands:=effort_cmd")
    sim = _sim(spawn, rust_bin, "-r", "joint_commands:=effort_cmd")
    peer = Peer(local_bus("topic_remap"))
    peer.listen("cmd", "effort_cmd", JS)
    peer.listen("cmd_default", "joint_commands", JS)
    peer.listen_diagnostics()
    peer.wait(lambda: peer.count("cmd") > 50, 10.0, "commands on /effort_cmd")
    _diag(peer, "/rpp_sim: plant", lambda d: d.values["watchdog"] == "ok", what="sim commanded")
    assert peer.count("cmd_default") == 0
    assert_alive(ctrl, sim)


# ----------------------------------------------------------------------------------------

def test_launch_form(spawn, rust_bin, local_bus, domain_id, tmp_path):
    """What launch_ros' Node(executable=..., name='x', parameters=[{...}]) runs."""
    fc = tmp_path / "launch_params_ctrl"
    fc.write_text("/**:\n  ros__parameters:\n    mode: pd\n    state_timeout: 0.3\n    diagnostics_period: 0.1\n")
    fs = tmp_path / "launch_params_sim"
    fs.write_text("/**:\n  ros__parameters:\n    command_timeout: 0.4\n    diagnostics_period: 0.1\n")
    ctrl = spawn([str(rust_bin("rpp_controller")), "--ros-args", "-r", "__node:=x", "--params-file", str(fc)],
                 name="ctrl_x")
    sim = spawn([str(rust_bin("rpp_sim")), "--ros-args", "-r", "__node:=plant", "--params-file", str(fs)],
                name="sim_plant")
    peer = Peer(local_bus("launch"))
    peer.listen("fz", "x/fuzzy_state", FZ)
    peer.listen_diagnostics()
    d = _diag(peer, "/x: control loop", lambda d: d.values["watchdog"] == "ok", what="watchdog ok")
    _diag(peer, "/plant: plant", lambda d: d.values["watchdog"] == "ok", what="watchdog ok")
    peer.wait(lambda: peer.count("fz") > 10, 5.0, "x/fuzzy_state")
    assert d.values["mode"] == "pd" and d.values["state_timeout_s"] == "0.3", d.values
    assert peer.last("fz").mode == "pd"
    pub = peer.bus.publisher("x/joint_trajectory", JT, reliable=True)
    assert peer.bus.wait_for_matched(pub, 10.0)
    with param_client("/x", domain_id) as pc:
        assert pc.get_parameters(["mode", "state_timeout"]) == ["pd", 0.3]
    with param_client("/plant", domain_id) as pc:
        assert pc.get_parameters(["command_timeout"]) == [0.4]
    assert_alive(ctrl, sim)
