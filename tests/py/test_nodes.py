"""rpp_controller + rpp_sim over real DDS (loopback), with a cyclonedds peer as the ROS user.

(a) interop: wall-clock closed loop, Table 4 step as a JointTrajectory, joint_states and
    controller_state seen settling; parameters set through the parameter services in the
    Cyclone request mapping (accepted changes take effect, refused ones carry a reason and
    change nothing).
(b) lockstep simulated time: every joint_states sample over >= 2 s of plant time equals
    the offline episode (rpp_tune evaluate) bit for bit; real-time factor printed.
(c) wall clock: per-joint IAE of the bus closed loop within 5 % of the offline episode.

Run: python3 -m pytest -q tests/py/test_nodes.py   (cargo build --workspace first)
"""
from __future__ import annotations

import time

import pytest

pytest.importorskip("cyclonedds")

from node_util import (INFO_LOG, INITIAL, JOINTS, JS, JT, TARGET, TOL, Peer, assert_alive,  # noqa: E402
                       iae, offline_episode, ordered, param_client, ros_cmd, stamp_ns, stamp_s,
                       trajectory, wait_log, with_env)

CTRL = "/rpp_controller"


def _start_pair(spawn, rust_bin, ctrl_params=None, sim_params=None):
    ctrl = spawn(ros_cmd(rust_bin("rpp_controller"), params=ctrl_params or {}), name="rpp_controller")
    sim = spawn(ros_cmd(rust_bin("rpp_sim"), params=sim_params or {}), name="rpp_sim")
    return ctrl, sim


def _send(peer, pub, names, positions, **kw):
    pub.publish(peer.bus.make(JT, **trajectory(names, positions, **kw)))


def _traj_pub(peer, node="rpp_controller", timeout=10.0):
    pub = peer.bus.publisher(f"{node}/joint_trajectory", JT, reliable=True, depth=10)
    assert peer.bus.wait_for_matched(pub, timeout), f"no subscriber on {pub.topic} within {timeout} s"
    # our writer sees the match first; let the controller's reader match ours too
    peer.spin(0.3)
    return pub


# ----------------------------------------------------------------------------------------
# (a) interop

def test_interop_settle_and_parameters(spawn, rust_bin, local_bus, domain_id):
    # state_timeout 0.5 s: on this shared 2-core machine a scheduling gap longer than the
    # timeout would make the controller go stale and re-hold (by design), losing the step;
    # the watchdog itself is tested in test_safety.py with the default.
    ctrl, sim = _start_pair(spawn, rust_bin, {"state_timeout": 0.5, "diagnostics_period": 0.2})
    peer = Peer(local_bus("interop"))
    peer.listen_standard()
    pub = _traj_pub(peer)
    peer.wait(lambda: peer.count("js") > 50 and peer.count("cs") > 50 and peer.count("fz") > 10, 10.0,
              "joint_states, controller_state and fuzzy_state to flow")
    # before any setpoint the controller holds the first state it saw (Table 4's start)
    q0 = peer.positions()
    assert all(abs(a - b) < 5e-3 for a, b in zip(q0, INITIAL)), f"not holding the initial position: {q0}"

    _send(peer, pub, JOINTS, TARGET)
    t_send = time.monotonic()
    t_in = peer.wait_settled(TARGET, timeout=10.0)
    print(f"\n[interop] settled within {TOL} after {t_in - t_send:.3f} s (wall)")
    peer.spin(0.2)
    cs = peer.last("cs")
    err = ordered(cs.joint_names, cs.error.positions)
    ref = ordered(cs.joint_names, cs.reference.positions)
    assert all(abs(e) < TOL for e in err), f"controller_state.error not ~0: {err}"
    assert all(abs(r - t) < 1e-12 for r, t in zip(ref, TARGET)), f"reference {ref} != target {TARGET}"
    fz = peer.last("fz")
    assert fz.mode == "fuzzy_pd", fz.mode
    kp_before = ordered(fz.joint_names, fz.kp)

    with param_client(CTRL, domain_id) as pc:
        # fuzzy_pd.kp_base: accepted, scheduled K_P moves by the change of the base
        base = pc.get_parameters(["fuzzy_pd.kp_base"])[0]
        assert isinstance(base, list) and len(base) == 3, base
        new_base = [b - 50.0 for b in base]
        res = pc.set_parameters({"fuzzy_pd.kp_base": new_base})
        assert res == [{"successful": True, "reason": ""}] or res[0]["successful"], res
        assert pc.get_parameters(["fuzzy_pd.kp_base"])[0] == new_base

        def kp_moved():
            m = peer.last("fz")
            kp = ordered(m.joint_names, m.kp)
            return all(abs((k1 - k0) - (-50.0)) < 1.0 for k0, k1 in zip(kp_before, kp)) and kp
        kp_after = peer.wait(kp_moved, 3.0, f"fuzzy_state.kp to drop by 50 from {kp_before}")
        print(f"[interop] fuzzy_pd.kp_base -50: fuzzy_state kp {kp_before} -> {kp_after}")

        # mode -> pd: fuzzy_state.mode and kp follow (kp = pd.kp, dw1 = 0)
        pd_kp = pc.get_parameters(["pd.kp"])[0]
        res = pc.set_parameters({"mode": "pd"})
        assert res[0]["successful"], res
        peer.wait(lambda: peer.last("fz").mode == "pd", 3.0, "fuzzy_state.mode == pd")
        peer.spin(0.1)
        fz = peer.last("fz")
        kp_pd = ordered(fz.joint_names, fz.kp)
        assert kp_pd == [float(x) for x in pd_kp], (kp_pd, pd_kp)
        assert all(w == 0.0 for w in fz.dw1), list(fz.dw1)
        assert pc.get_parameters(["mode"]) == ["pd"]

        # refused: pd.kp with a negative entry -> reason, nothing changes
        res = pc.set_parameters({"pd.kp": [-1.0, pd_kp[1], pd_kp[2]]})
        assert len(res) == 1 and not res[0]["successful"], res
        reason = res[0]["reason"]
        assert "pd.kp" in reason and ("negative" in reason or "-1" in reason), reason
        print(f"[interop] refused pd.kp=[-1,..]: {reason!r}")
        assert pc.get_parameters(["pd.kp"])[0] == pd_kp
        # a read-only parameter is refused too
        res = pc.set_parameters({"rate_hz": 500.0})
        assert not res[0]["successful"] and "read-only" in res[0]["reason"], res
        assert pc.get_parameters(["rate_hz"])[0] == 1000.0
        # the phase lock (on by default, offset -1 = automatic: 100 µs) is read-only as well
        assert pc.get_parameters(["phase_lock.enabled", "phase_lock.offset"]) == [True, -1.0]
        res = pc.set_parameters({"phase_lock.offset": 2e-4})
        assert not res[0]["successful"] and "read-only" in res[0]["reason"], res
    peer.spin(0.3)
    fz = peer.last("fz")
    assert fz.mode == "pd" and ordered(fz.joint_names, fz.kp) == kp_pd, (fz.mode, list(fz.kp))
    q = peer.positions()
    assert all(abs(a - b) < TOL for a, b in zip(q, TARGET)), f"arm left the setpoint: {q}"
    assert_alive(ctrl, sim)


# ----------------------------------------------------------------------------------------
# (b) lockstep: bit-exact against the offline episode

PLANT_SECONDS = 5.0          # recorded plant time: the whole offline episode (>= 2 s required)


def _lockstep_run(spawn, rust_bin, local_bus, ros_env, n_need, dt_ns, attempt):
    """The recipe: controller (sim time) up, setpoint accepted, then the sim; record until
    stamp n_need * dt. Returns (peer, ctrl, sim, t_sim_start)."""
    ctrl = spawn(ros_cmd(rust_bin("rpp_controller"), params={"use_sim_time": True}),
                 name=f"rpp_controller_{attempt}", env=with_env(ros_env, RUST_LOG=INFO_LOG))
    peer = Peer(local_bus(f"lockstep{attempt}"))
    # every sample: reliable, deep history (the sim's writer is reliable)
    peer.listen("js", "joint_states", JS, reliable=True, depth=100000)
    pub = _traj_pub(peer)
    _send(peer, pub, JOINTS, TARGET)
    wait_log(ctrl, "setpoint accepted", 5.0)
    # (a SIGSTOP/SIGCONT gate around the sim's start would be cleaner, but the nodes do
    # not survive SIGCONT -- see test_safety.py)
    t_start = time.monotonic()
    sim = spawn(ros_cmd(rust_bin("rpp_sim"), params={"use_sim_time": True}), name=f"rpp_sim_{attempt}")

    def done():
        return peer.rec["js"] and stamp_ns(peer.rec["js"][-1][1].header.stamp) >= n_need * dt_ns
    peer.wait(done, 40.0, f"{n_need * dt_ns * 1e-9} s of plant time",
              on_fail=lambda: f"last stamp {stamp_s(peer.rec['js'][-1][1].header.stamp) if peer.rec['js'] else None}")
    assert_alive(ctrl, sim)
    return peer, ctrl, sim, t_start


def test_lockstep_bit_exact_vs_offline(spawn, rust_bin, local_bus, ros_env, tmp_path):
    metrics, trace = offline_episode(rust_bin("rpp_tune"), tmp_path)
    dt_ns = 1_000_000
    n_need = min(int(round(PLANT_SECONDS * 1e9 / dt_ns)), len(trace["t_s"]) - 1)
    assert n_need >= 2000, f"offline trace too short: {len(trace['t_s'])} rows"
    # The sim publishes state 0 before anyone has matched and repeats an unanswered state
    # every 50 ms; if the recorder matches the sim's writer after the controller does, it
    # misses the first states (a race of the recorder, not of the nodes): try again.
    for attempt in range(3):
        peer, ctrl, sim, t_start = _lockstep_run(spawn, rust_bin, local_bus, ros_env, n_need, dt_ns, attempt)
        seen = {stamp_ns(m.header.stamp) // dt_ns for _, m in peer.rec["js"]}
        lost = [k for k in range(n_need + 1) if k not in seen]
        if not lost or attempt == 2:
            break
        print(f"\n[lockstep] attempt {attempt}: the recorder missed {len(lost)} states (first {lost[:3]}), again")
        ctrl.stop()
        sim.stop()

    by_k = {}
    applied = {}
    repeats = conflicting = 0
    first_step_arrival = last_arrival = None
    for a, m in peer.rec["js"]:
        ns = stamp_ns(m.header.stamp)
        assert ns % dt_ns == 0, f"stamp {ns} ns is not a multiple of 1 ms"
        k = ns // dt_ns
        q = ordered(m.name, m.position)
        qd = ordered(m.name, m.velocity)
        applied[k] = ordered(m.name, m.effort)
        if k in by_k:
            repeats += 1
            if by_k[k] != (q, qd):
                conflicting += 1
            continue
        by_k[k] = (q, qd)
        if k == 1:
            first_step_arrival = a
        if k == n_need:
            last_arrival = a
    missing = [k for k in range(n_need + 1) if k not in by_k]
    assert not missing, f"{len(missing)} of {n_need + 1} stamps never seen, e.g. {missing[:10]}"
    assert conflicting == 0, f"{conflicting} repeated stamps with different values"

    max_dq = max_dqd = 0.0
    n_diff = 0
    first_diff = None
    for k in range(n_need + 1):
        q, qd = by_k[k]
        q_ref = [trace[f"q_{j}"][k] for j in JOINTS]
        qd_ref = [trace[f"qd_{j}"][k] for j in JOINTS]
        assert abs(trace["t_s"][k] - k * 1e-3) < 1e-9
        if q != q_ref or qd != qd_ref:
            n_diff += 1
            if first_diff is None:
                first_diff = (k, q, q_ref, qd, qd_ref)
            max_dq = max(max_dq, *(abs(a - b) for a, b in zip(q, q_ref)))
            max_dqd = max(max_dqd, *(abs(a - b) for a, b in zip(qd, qd_ref)))
    # the effort a state carries is the one applied in the step that led to it: offline
    # command k-1 (clamped); a cross-check, reported
    eff_diff = sum(1 for k in range(1, n_need + 1)
                   if applied[k] != [trace[f"effort_{j}"][k - 1] for j in JOINTS])
    rtf = (n_need - 1) * 1e-3 / (last_arrival - first_step_arrival)
    print(f"\n[lockstep] {n_need + 1} states (0..{n_need * 1e-3:.3f} s plant time), {repeats} repeats; "
          f"real-time factor {rtf:.2f} (plant s / wall s, step 1..{n_need}); "
          f"wall {last_arrival - t_start:.2f} s from the sim's start; "
          f"differing stamps {n_diff}, max |dq| {max_dq:.3g}, max |dqd| {max_dqd:.3g}; "
          f"applied efforts differing from offline commands: {eff_diff}")
    assert n_diff == 0, (f"{n_diff} of {n_need + 1} states differ from the offline trace; max |dq| "
                         f"{max_dq:.3g}, max |dqd| {max_dqd:.3g}; first at k={first_diff[0]}: q {first_diff[1]} "
                         f"vs {first_diff[2]}, qd {first_diff[3]} vs {first_diff[4]}")
    assert eff_diff == 0, f"{eff_diff} applied efforts differ from the offline commands"


# ----------------------------------------------------------------------------------------
# (c) wall clock: IAE vs the offline episode

IAE_REL_TOL = 0.05
HEALTHY_MISSED = 0.01         # an episode with > 1 % missed controller cycles is "degraded"


def _iae_episode(spawn, rust_bin, local_bus, attempt, iae_off, horizon):
    ctrl = spawn(ros_cmd(rust_bin("rpp_controller"), params={"state_timeout": 0.5, "diagnostics_period": 0.5}),
                 name=f"rpp_controller_{attempt}")
    sim = spawn(ros_cmd(rust_bin("rpp_sim"), params={"diagnostics_period": 0.5}), name=f"rpp_sim_{attempt}")
    peer = Peer(local_bus(f"iae{attempt}"))
    peer.listen("js", "joint_states", JS, depth=1000)
    peer.listen("cs", "rpp_controller/controller_state", "control_msgs/msg/JointTrajectoryControllerState",
                depth=1000)
    peer.listen_diagnostics()
    pub = _traj_pub(peer)
    peer.wait(lambda: peer.count("js") > 100 and peer.count("cs") > 100, 10.0, "joint_states and controller_state")
    d0 = peer.wait_diag(CTRL + ": control loop", lambda d: True, 3.0, "a status", after=time.monotonic())
    last_before = stamp_s(peer.rec["js"][-1][1].header.stamp)
    _send(peer, pub, JOINTS, TARGET)

    # t0 = stamp of the state answered by the first command towards the target (offline t = 0)
    def first_answer():
        for _, m in peer.rec["cs"]:
            ref = ordered(m.joint_names, m.reference.positions)
            if all(abs(r - t) < 1e-12 for r, t in zip(ref, TARGET)):
                return stamp_s(m.header.stamp)
        return None
    t0 = peer.wait(first_answer, 5.0, "controller_state with the new reference")
    peer.wait(lambda: peer.rec["js"] and stamp_s(peer.rec["js"][-1][1].header.stamp) >= t0 + horizon + 0.05,
              horizon + 10.0, f"{horizon} s of joint_states after the step")
    d1 = peer.wait_diag(CTRL + ": control loop", lambda d: True, 3.0, "a status", after=time.monotonic())
    assert_alive(ctrl, sim)
    samples = sorted(((stamp_s(m.header.stamp), ordered(m.name, m.position)) for _, m in peer.rec["js"]),
                     key=lambda s: s[0])
    got = iae(samples, TARGET, t0, t0 + horizon)
    got_send = iae(samples, TARGET, last_before, t0 + horizon)     # send_setpoint.py's origin
    n = sum(1 for t, _ in samples if t0 <= t <= t0 + horizon)
    cycles = d1.num("cycles") - d0.num("cycles")
    missed = d1.num("missed_cycles") - d0.num("missed_cycles")
    own = [d1.values.get(f"iae_{j}") for j in JOINTS]
    ctrl.stop()
    sim.stop()
    return {"iae": got, "iae_from_send": got_send, "states": n, "cycles": cycles, "missed": missed,
            "controller_iae": own, "rel": [abs(g - o) / o for g, o in zip(got, iae_off)],
            "jitter_max_us": d1.values.get("jitter_max_us")}


def test_wall_clock_iae_vs_offline(spawn, rust_bin, local_bus, tmp_path):
    metrics, _ = offline_episode(rust_bin("rpp_tune"), tmp_path)
    iae_off = metrics["iae_si"]
    horizon = metrics["metrics"]["duration_s"]
    runs = []
    for attempt in range(3):
        r = _iae_episode(spawn, rust_bin, local_bus, attempt, iae_off, horizon)
        runs.append(r)
        ratio = r["missed"] / max(r["cycles"], 1)
        print(f"\n[iae] attempt {attempt}: {r['states']} states in {horizon} s; controller missed "
              f"{r['missed']:.0f} of {r['cycles']:.0f} cycles ({100 * ratio:.2f} %), jitter max "
              f"{r['jitter_max_us']} us")
        for j, g, o, rel, gs, own in zip(JOINTS, r["iae"], iae_off, r["rel"], r["iae_from_send"],
                                         r["controller_iae"]):
            print(f"    {j}: bus {g:.6f}  offline {o:.6f}  diff {100 * rel:.2f} %   (from the last state "
                  f"before the send: {gs:.6f}; controller's own iae_{j}: {own})")
        if max(r["rel"]) <= IAE_REL_TOL:
            assert r["states"] > 0.8 * horizon * 1000, f"only {r['states']} joint states in {horizon} s"
            return
        if ratio <= HEALTHY_MISSED:
            pytest.fail(f"IAE differs from offline by {100 * max(r['rel']):.2f} % (> 5 %) with a healthy loop "
                        f"({100 * ratio:.2f} % missed cycles): {r['iae']} vs {iae_off}")
    pytest.skip("machine too loaded for a wall-clock comparison: every attempt missed > 1 % of its cycles "
                f"(IAE off by {[round(100 * max(r['rel']), 1) for r in runs]} %, missed "
                f"{[int(r['missed']) for r in runs]} cycles)")
