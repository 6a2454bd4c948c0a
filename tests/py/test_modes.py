"""The node side of issue 9 over real DDS (loopback), with a cyclonedds peer as the ROS user.

* ``mode`` set to ``adaptive`` through the parameter service (Cyclone request mapping):
  ``rpp_controller/adaptive_state`` (rpp_msgs/msg/AdaptiveState) arrives with the
  parameter names, the model's θ as initial values (computed here from the model file)
  and the declared bounds; the switch is bumpless (the held arm does not move), the
  estimates show in /diagnostics, a step setpoint settles under the adaptive law, and
  the topic stops when the mode leaves ``adaptive``.
* bad ``fuzzy_pid.`` / ``robust.`` / ``adaptive.`` / ``fuzzy_direct.`` values: refused
  with a reason naming the parameter; nothing changes, the loop keeps running.
* ``rpp_sim`` with ``disturbance.effort`` / ``disturbance.start`` and no controller
  (``timeout_action: zero_effort``, plant time stamps): d3 stays put until the start and
  then moves as d3 = d3_0 + F/(2 m3) (t − t0)² (RK4 is exact for a constant force).

Run: python3 -m pytest -q tests/py/test_modes.py   (cargo build --workspace --bins first)
"""
from __future__ import annotations

import math
import time

import pytest
import yaml

pytest.importorskip("cyclonedds")

from node_util import (INITIAL, JOINTS, JS, JT, REPO_ROOT, TARGET, Peer, assert_alive,  # noqa: E402
                       ordered, param_client, ros_cmd, stamp_s, trajectory)

CTRL = "/rpp_controller"
CTRL_DIAG = "/rpp_controller: control loop"
AD = "rpp_msgs/msg/AdaptiveState"
THETA_NAMES = ["j_a_kg_m2", "h_kg_m", "mu_kg", "m_lift_kg", "m_rad_kg",
               "bias_theta1_n_m", "bias_d2_n", "bias_d3_n"]
PHYSICAL = REPO_ROOT / "launch_scripts" / "config" / "model_physical.yaml"


def physical_theta():
    """θ of the `physical` model from its file (docs/model.md: J0 = Σ I_zz, μ = m3,
    m_lift = m2 + m3, m_rad = m3, c3 = the arm's centre of mass along its axis)."""
    m = yaml.safe_load(PHYSICAL.read_text())
    links = m["links"]
    j0 = sum(link["inertia_kg_m2"][2] for link in links)
    m2, m3 = links[1]["mass_kg"], links[2]["mass_kg"]
    c3 = links[2]["com_m"][1]
    mu = m3
    return [j0 + mu * c3 * c3, mu * c3, mu, m2 + m3, m3, 0.0, 0.0, 0.0]


def _start(spawn, rust_bin, local_bus, name, ctrl_params=None):
    params = {"diagnostics_period": 0.1, "state_publish_every": 10, "state_timeout": 0.5}
    params.update(ctrl_params or {})
    ctrl = spawn(ros_cmd(rust_bin("rpp_controller"), params=params), name="rpp_controller")
    sim = spawn(ros_cmd(rust_bin("rpp_sim")), name="rpp_sim")
    peer = Peer(local_bus(name))
    peer.listen_standard()
    peer.listen("ad", "rpp_controller/adaptive_state", AD)
    pub = peer.bus.publisher("rpp_controller/joint_trajectory", JT, reliable=True)
    assert peer.bus.wait_for_matched(pub, 10.0), "controller's trajectory subscription not matched"
    peer.wait(lambda: peer.count("js") > 50 and peer.count("fz") > 5, 10.0, "states flowing")
    peer.spin(0.3)
    return ctrl, sim, peer, pub


def test_adaptive_mode_publishes_estimates(spawn, rust_bin, local_bus, domain_id):
    ctrl, sim, peer, pub = _start(spawn, rust_bin, local_bus, "adaptive_state")
    assert peer.count("ad") == 0, "adaptive_state published while mode is fuzzy_pd"
    q_before = peer.positions()
    theta = physical_theta()
    with param_client(CTRL, domain_id) as pc:
        lo, hi = pc.get_parameters(["adaptive.theta_min", "adaptive.theta_max"])
        assert len(lo) == 8 and len(hi) == 8, (lo, hi)
        desc = pc.describe_parameters(["adaptive.gamma", "mode", "rate_hz"])
        assert "adaptive" in desc[0]["description"], desc[0]
        assert "fuzzy_pid" in desc[1]["description"], desc[1]
        assert desc[2]["read_only"], desc[2]
        res = pc.set_parameters({"mode": "adaptive"})
        assert res[0]["successful"], res
        t_set = time.monotonic()
        first = peer.wait(lambda: peer.last("ad"), 3.0, "adaptive_state after mode := adaptive")
        assert pc.get_parameters(["mode"]) == ["adaptive"]
    print(f"\n[adaptive] first adaptive_state {time.monotonic() - t_set:.3f} s after the switch")
    assert list(first.names) == THETA_NAMES
    assert list(first.joint_names) == JOINTS
    assert len(first.sliding) == 3
    for k, n in enumerate(THETA_NAMES):
        assert abs(first.initial[k] - theta[k]) <= 1e-12 * max(1.0, abs(theta[k])), \
            f"initial {n}: {first.initial[k]} vs model {theta[k]}"
        assert first.lower[k] == lo[k] and first.upper[k] == hi[k], (n, first.lower[k], lo[k], first.upper[k], hi[k])
        assert lo[k] <= first.estimates[k] <= hi[k], (n, first.estimates[k])
    # at rest the masses barely adapt; the biases take what the bumpless transfer moved
    for k in range(5):
        assert abs(first.estimates[k] - theta[k]) <= 0.01 * abs(theta[k]) + 1e-9, \
            f"{THETA_NAMES[k]} {first.estimates[k]} far from the model's {theta[k]}"
    print(f"[adaptive] estimates {[round(x, 6) for x in first.estimates]}")
    print(f"[adaptive] model θ   {[round(x, 6) for x in theta]}")
    peer.spin(0.3)
    q_after = peer.positions()
    assert all(abs(a - b) < 2e-3 for a, b in zip(q_before, q_after)), f"bump at the switch: {q_before} -> {q_after}"
    fz = peer.last("fz")
    assert fz.mode == "adaptive", fz.mode
    d = peer.wait_diag(CTRL_DIAG, lambda d: d.values.get("mode") == "adaptive"
                       and "adaptive.m_lift_kg" in d.values, 3.0, "adaptive estimates in /diagnostics")
    assert abs(d.num("adaptive.m_lift_kg") - theta[3]) < 0.05 * theta[3], d.values
    assert all(f"adaptive.{n}" in d.values for n in THETA_NAMES), d.values
    print(f"[adaptive] diagnostics: " + ", ".join(f"{n}={d.values[f'adaptive.{n}']}" for n in THETA_NAMES))

    # a step under the adaptive law settles (its bias estimates act as integral action)
    pub.publish(peer.bus.make(JT, **trajectory(JOINTS, TARGET)))
    t_send = time.monotonic()
    t_in = peer.wait_settled(TARGET, 12.0, tol=5e-3)
    print(f"[adaptive] Table 4 step settled within 5e-3 after {t_in - t_send:.2f} s (wall)")
    last = peer.last("ad")
    assert all(last.lower[k] <= last.estimates[k] <= last.upper[k] for k in range(8)), list(last.estimates)

    # leaving adaptive: the topic stops
    with param_client(CTRL, domain_id) as pc:
        assert pc.set_parameters({"mode": "fuzzy_pd"})[0]["successful"]
    peer.wait(lambda: peer.last("fz").mode == "fuzzy_pd", 3.0, "fuzzy_state.mode == fuzzy_pd")
    peer.spin(0.2)
    n = peer.count("ad")
    peer.spin(0.5)
    assert peer.count("ad") == n, "adaptive_state still published after leaving adaptive"
    assert_alive(ctrl, sim)


BAD = [
    ("fuzzy_pid.ki negative", {"fuzzy_pid.ki": [1000.0, -1.0, 1000.0]}, ["fuzzy_pid.ki[1] = -1", ">= 0"]),
    ("fuzzy_pid.integral_limit NaN", {"fuzzy_pid.integral_limit": [math.nan, 0.02, 0.01]},
     ["fuzzy_pid.integral_limit", "not finite"]),
    ("robust.lambda zero", {"robust.lambda": [0.0, 20.0, 20.0]}, ["robust.lambda", "> 0"]),
    ("robust.theta_min length", {"robust.theta_min": [0.0, 0.0, 0.0]}, ["robust.theta_min", "8"]),
    ("adaptive.kd type", {"adaptive.kd": "stiff"}, ["adaptive.kd"]),
    ("adaptive.gamma inf", {"adaptive.gamma": [0.5, 0.5, math.inf, 5.0, 5.0, 100.0, 500.0, 500.0]},
     ["adaptive.gamma", "not finite"]),
    ("fuzzy_direct.kp_base negative", {"fuzzy_direct.kp_base": [-1.0, 1000.0, 500.0]},
     ["fuzzy_direct.kp_base"]),
]


def test_bad_mode_parameters_refused(spawn, rust_bin, local_bus, domain_id):
    ctrl, sim, peer, pub = _start(spawn, rust_bin, local_bus, "bad_modes")
    names = ["mode", "fuzzy_pid.ki", "fuzzy_pid.integral_limit", "robust.lambda", "robust.theta_min",
             "adaptive.kd", "adaptive.gamma", "adaptive.theta_max", "fuzzy_direct.kp_base"]
    refusals = []
    with param_client(CTRL, domain_id) as pc:
        before = pc.get_parameters(names)
        theta = physical_theta()
        hi = list(before[names.index("adaptive.theta_max")])
        hi[3] = 0.5 * theta[3]
        cases = BAD + [("adaptive.theta_max below the model", {"adaptive.theta_max": hi},
                        ["adaptive.theta_max", "m_lift_kg", "model"])]
        for what, change, words in cases:
            res = pc.set_parameters(change)
            assert len(res) == 1 and not res[0]["successful"], f"{what}: {res}"
            reason = res[0]["reason"]
            lacking = [w for w in words if w not in reason]
            assert not lacking, f"{what}: reason {reason!r} lacks {lacking}"
            refusals.append((what, reason))
        # the same while adaptive is the active mode
        assert pc.set_parameters({"mode": "adaptive"})[0]["successful"]
        res = pc.set_parameters({"adaptive.lambda": [15.0, -1.0, 15.0]})
        assert not res[0]["successful"] and "adaptive.lambda" in res[0]["reason"], res
        refusals.append(("adaptive.lambda (active)", res[0]["reason"]))
        after = pc.get_parameters(names)
        assert after[1:] == before[1:], f"refused sets changed parameters: {before} -> {after}"
    print("\n[bad mode params] refused with:")
    for what, r in refusals:
        print(f"    {what:>36}: {r}")
    n = peer.count("ad")
    peer.wait(lambda: peer.count("ad") > n + 3, 3.0, "adaptive_state still flowing after the refusals")
    assert_alive(ctrl, sim)


def test_sim_disturbance_accelerates_as_f_over_m(spawn, rust_bin, local_bus):
    m = yaml.safe_load(PHYSICAL.read_text())
    m3 = m["links"][2]["mass_kg"]
    force, t0 = 3.0, 0.25
    sim = spawn(ros_cmd(rust_bin("rpp_sim"), params={
        "use_sim_time": True, "lockstep": False, "timeout_action": "zero_effort",
        "disturbance.effort": [0.0, 0.0, force], "disturbance.start": t0}), name="rpp_sim")
    peer = Peer(local_bus("disturbance"))
    peer.listen("js", "joint_states", JS, reliable=False, depth=2000)
    peer.wait(lambda: any(stamp_s(msg.header.stamp) > t0 + 0.5 for _, msg in peer.rec.get("js", [])), 15.0,
              f"joint_states past plant time {t0 + 0.5} s")
    a = force / m3
    checked, worst = 0, 0.0
    for _, msg in peer.rec["js"]:
        t = stamp_s(msg.header.stamp)
        if t > t0 + 0.6:
            continue  # (well before the end stop at 1.2 m)
        q = ordered(list(msg.name), list(msg.position))
        v = ordered(list(msg.name), list(msg.velocity))
        dt = max(0.0, t - t0)
        want_q = INITIAL[2] + 0.5 * a * dt * dt
        want_v = a * dt
        err = max(abs(q[2] - want_q), abs(v[2] - want_v))
        worst = max(worst, err)
        assert err < 1e-9, f"t={t:.3f}: d3 {q[2]}, v {v[2]}; want {want_q}, {want_v}"
        # theta1 has no torque and stays at rest
        assert abs(q[0] - INITIAL[0]) < 1e-12 and abs(v[0]) < 1e-12, (t, q[0], v[0])
        checked += 1
    assert checked > 100, checked
    print(f"\n[disturbance] {checked} samples: d3 = d3_0 + F/(2 m3)(t - t0)^2 with F = {force} N, "
          f"m3 = {m3} kg, t0 = {t0} s; worst error {worst:.2e}")
    assert_alive(sim)
