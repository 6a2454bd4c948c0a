"""Safety behaviour over the bus (bus.md, "Safety behaviour"):

* the sim dies (SIGKILL) -> within state_timeout the controller stops commanding and
  reports watchdog=stale; a restarted sim is answered again without restarting the
  controller (resume_events + 1);
* the controller dies (SIGKILL) or stalls (SIGSTOP) mid-move -> within command_timeout
  the sim reports "command timeout: brake", the joint velocities decay and d2 does not
  fall (the brake holds gravity); after SIGCONT the stalled controller commands again;
* with no controller at all the sim's timeout action applies from the start (brake holds
  d2, zero_effort lets it fall onto its end stop).

Diagnostics come at 20 Hz here (diagnostics_period:=0.05 on both nodes) so that detection
times are not hidden by the 1 Hz default. Detection times are printed.
"""
from __future__ import annotations

import math
import signal
import time

import pytest

pytest.importorskip("cyclonedds")

from node_util import (JOINTS, JS, JT, TARGET, Peer, assert_alive, ordered, param_client,  # noqa: E402
                       ros_cmd, signal_proc, stamp_s, trajectory)

DIAG = 0.05
# state_timeout / command_timeout: the nodes' defaults, read from the running nodes (the
# controller's diagnostics state_timeout_s, the sim's parameter command_timeout)
# scheduling slack on this shared 2-core machine (others build while the tests run)
SLACK = 0.2
CTRL_DIAG = "/rpp_controller: control loop"
SIM_DIAG = "/rpp_sim: plant"


def _ctrl(spawn, rust_bin, **params):
    p = {"diagnostics_period": DIAG}
    p.update(params)
    return spawn(ros_cmd(rust_bin("rpp_controller"), params=p), name="rpp_controller")


def _sim(spawn, rust_bin, name="rpp_sim", **params):
    p = {"diagnostics_period": DIAG}
    p.update(params)
    return spawn(ros_cmd(rust_bin("rpp_sim"), params=p), name=name)


def _peer(local_bus, name, states=True):
    peer = Peer(local_bus(name))
    if states:
        peer.listen("js", "joint_states", JS, depth=1000)
    peer.listen("cmd", "joint_commands", JS, depth=1000)
    peer.listen_diagnostics()
    return peer


def _running(peer):
    peer.wait(lambda: peer.count("cmd") > 100 and ("js" not in peer.rec or peer.count("js") > 100), 10.0,
              "commands and states to flow")
    d = peer.wait_diag(CTRL_DIAG, lambda d: d.values.get("watchdog") == "ok", 5.0, "watchdog ok")
    peer.wait_diag(SIM_DIAG, lambda d: d.values.get("watchdog") == "ok", 5.0, "watchdog ok")
    return d.num("state_timeout_s")


def _sim_params(domain_id):
    with param_client("/rpp_sim", domain_id) as pc:
        ct, br = pc.get_parameters(["command_timeout", "brake_rate"])
    assert isinstance(ct, float) and ct > 0 and isinstance(br, float) and br > 0, (ct, br)
    return {"command_timeout": ct, "brake_rate": br}


def _vel_norm(m):
    return math.sqrt(sum(v * v for v in ordered(m.name, m.velocity)))


def _d2(m):
    return ordered(m.name, m.position)[1]


# ----------------------------------------------------------------------------------------

def test_sim_killed_controller_goes_stale_and_resumes(spawn, rust_bin, local_bus):
    ctrl = _ctrl(spawn, rust_bin)
    sim = _sim(spawn, rust_bin)
    peer = _peer(local_bus, "safety_sim_kill", states=False)
    state_timeout = _running(peer)
    before = peer.diag_last(CTRL_DIAG)
    resumes0, stale0 = before.num("resume_events"), before.num("stale_events")
    sent0 = before.num("commands_sent")

    t_kill, t_kill_wall = time.monotonic(), time.time()
    sim.popen.send_signal(signal.SIGKILL)
    sim.popen.wait(5)
    d = peer.wait_diag(CTRL_DIAG, lambda d: d.values.get("watchdog") == "stale", 2.0, "watchdog stale",
                       after=t_kill)
    detect = d.stamp - t_kill_wall          # by the controller's own clock: no test-side lag
    peer.spin(0.4)
    cmds_after = [a for a, _ in peer.since("cmd", t_kill)]
    last_cmd = (max(cmds_after) - t_kill) if cmds_after else 0.0
    late = [a - t_kill for a in cmds_after if a > d.t + 0.1]
    # the loop answers the newest state until it is state_timeout old, then stops
    d_end = peer.diag_last(CTRL_DIAG)
    print(f"\n[safety] sim SIGKILL: controller published watchdog=stale {1000 * detect:.0f} ms after the kill "
          f"(state_timeout {1000 * state_timeout:.0f} ms, diagnostics every {1000 * DIAG:.0f} ms; seen here "
          f"after {1000 * (d.t - t_kill):.0f} ms); commands_sent frozen at {d.num('commands_sent'):.0f} "
          f"({d.num('commands_sent') - sent0:.0f} after the last report before the kill); last command "
          f"arrived here {1000 * last_cmd:.0f} ms after the kill; level {d.level} message {d.message!r}")
    assert detect <= state_timeout + DIAG + SLACK, f"stale reported after {detect:.3f} s"
    assert last_cmd <= state_timeout + SLACK, f"commands went on {last_cmd:.3f} s after the kill"
    assert not late, f"{len(late)} commands arrived after watchdog=stale was seen (at {late[:5]} s)"
    assert d_end.values["watchdog"] == "stale" and d_end.num("stale_events") >= stale0 + 1, d_end.values
    assert d_end.num("commands_sent") == d.num("commands_sent"), "commands_sent still counting while stale"
    assert d.level == 1, d.level  # WARN
    assert_alive(ctrl)

    # a new sim: answered again, same controller process
    n_cmd = peer.count("cmd")
    t_restart = time.monotonic()
    sim2 = _sim(spawn, rust_bin, name="rpp_sim_2")
    peer.wait(lambda: peer.count("cmd") > n_cmd + 50, 10.0, "commands to resume")
    t_resumed = min(a for a, _ in peer.since("cmd", t_restart))
    d = peer.wait_diag(CTRL_DIAG, lambda d: d.values.get("watchdog") == "ok", 3.0, "watchdog ok again",
                       after=t_restart)
    print(f"[safety] sim restarted: commands again {1000 * (t_resumed - t_restart):.0f} ms after the "
          f"spawn; resume_events {resumes0:.0f} -> {d.num('resume_events'):.0f}")
    assert d.num("resume_events") >= resumes0 + 1, d.values
    peer.wait_diag(SIM_DIAG, lambda d: d.values.get("watchdog") == "ok", 3.0, "new sim commanded",
                   after=t_restart)
    assert_alive(ctrl, sim2)


# ----------------------------------------------------------------------------------------

def _step_then(peer, act, wait_s=0.12):
    """Send the Table 4 step, let the arm move ``wait_s``, then ``act()``; returns its time."""
    pub = peer.bus.publisher("rpp_controller/joint_trajectory", JT, reliable=True)
    assert peer.bus.wait_for_matched(pub, 10.0)
    peer.spin(0.3)
    pub.publish(peer.bus.make(JT, **trajectory(JOINTS, TARGET)))
    t_send = time.monotonic()
    peer.wait(lambda: peer.since("js", t_send) and _vel_norm(peer.last("js")) > 0.1, 3.0, "the arm to move")
    peer.spin(max(0.0, wait_s - (time.monotonic() - t_send)))
    t = time.monotonic(), time.time()
    act()
    return t


def _effort(m):
    return ordered(m.name, m.effort)


def _check_brake(peer, t_stop, what, sim_params):
    """Checks on the sim's own clock (joint_states and diagnostics stamps)."""
    t_stop, t_stop_wall = t_stop
    command_timeout, brake_rate = sim_params["command_timeout"], sim_params["brake_rate"]
    d = peer.wait_diag(SIM_DIAG, lambda d: d.values.get("watchdog") == "command timeout: brake", 2.0,
                       "command timeout: brake", after=t_stop)
    detect = d.stamp - t_stop_wall
    peer.spin(1.0)
    states = sorted(((stamp_s(m.header.stamp), m) for _, m in peer.rec["js"]), key=lambda x: x[0])
    states = [(t, m) for t, m in states if t >= t_stop_wall]
    assert len(states) > 500, f"only {len(states)} joint states in the second after the stop"
    # brake onset: after the stop the sim applies the last command unchanged (the effort a
    # state carries is the one applied) until command_timeout, then the brake G(q) - D b qd,
    # which changes every step
    onset, run = None, 0
    for i in range(1, len(states)):
        if _effort(states[i][1]) == _effort(states[i - 1][1]):
            run += 1
        else:
            if run >= 50:
                onset = i
                break
            run = 0
    assert onset is not None, "no brake onset found (a long run of one applied effort, then a change)"
    t_on, m_on = states[onset]
    v_on = ordered(m_on.name, m_on.velocity)
    v0 = math.sqrt(sum(v * v for v in v_on))
    d2_on = _d2(m_on)
    after = states[onset:]
    v_03 = [_vel_norm(m) for t, m in after if t >= t_on + 0.3][0]
    v_end = _vel_norm(after[-1][1])
    d2s = [_d2(m) for _, m in after]
    coast = abs(v_on[1]) / brake_rate          # viscous decay: at most |v0| / b further
    tail = [_d2(m) for t, m in after if t >= after[-1][0] - 0.3]
    effort_d2_end = _effort(after[-1][1])[1]
    print(f"\n[safety] {what}: brake from {1000 * (t_on - t_stop_wall):.0f} ms after the stop (plant stamps), "
          f"sim published 'command timeout: brake' after {1000 * detect:.0f} ms (command_timeout "
          f"{1000 * command_timeout:.0f} ms; seen here after {1000 * (d.t - t_stop):.0f} ms); |qd| {v0:.3f} -> "
          f"{v_03:.2e} (0.3 s after) -> {v_end:.2e}; d2 {d2_on:.4f} m at the onset (qd2 {v_on[1]:+.3f} m/s), "
          f"{min(d2s):.4f}..{max(d2s):.4f} after, last 0.3 s spread {max(tail) - min(tail):.2e} m, "
          f"holding force {effort_d2_end:.2f} N")
    assert t_on - t_stop_wall <= command_timeout + SLACK, f"brake began {t_on - t_stop_wall:.3f} s after the stop"
    assert detect <= command_timeout + DIAG + SLACK, f"brake reported after {detect:.3f} s"
    assert d.level == 1 and "brak" in d.message, (d.level, d.message)
    assert v0 > 0.05, f"the arm was not moving when the brake began (|qd| {v0})"
    assert v_03 < 0.1 * v0, f"velocity did not decay: {v0} -> {v_03}"
    assert v_end < 1e-3, f"still moving 1 s after: |qd| {v_end}"
    assert min(d2s) >= d2_on - coast - 1e-3, f"d2 fell: {d2_on} -> {min(d2s)} (coast {coast})"
    assert max(tail) - min(tail) < 1e-4, f"d2 not held: spread {max(tail) - min(tail)}"
    assert effort_d2_end > 10.0, f"no force holding d2 against gravity: {effort_d2_end} N"
    return detect


def test_controller_killed_sim_brakes(spawn, rust_bin, local_bus, domain_id):
    ctrl = _ctrl(spawn, rust_bin, state_timeout=0.5)
    sim = _sim(spawn, rust_bin)
    peer = _peer(local_bus, "safety_ctrl_kill")
    _running(peer)
    sim_params = _sim_params(domain_id)
    t_kill = _step_then(peer, lambda: ctrl.popen.send_signal(signal.SIGKILL))
    ctrl.popen.wait(5)
    _check_brake(peer, t_kill, "controller SIGKILL", sim_params)
    assert_alive(sim)


def test_controller_stalled_sim_brakes(spawn, rust_bin, local_bus, domain_id):
    ctrl = _ctrl(spawn, rust_bin, state_timeout=0.5)
    sim = _sim(spawn, rust_bin)
    peer = _peer(local_bus, "safety_ctrl_stop")
    _running(peer)
    sim_params = _sim_params(domain_id)
    try:
        t_stop = _step_then(peer, lambda: signal_proc(ctrl, signal.SIGSTOP))
        _check_brake(peer, t_stop, "controller SIGSTOP", sim_params)
        n = peer.count("cmd")
        peer.spin(0.3)
        assert peer.count("cmd") == n, "commands while the controller was stopped"
    finally:
        signal_proc(ctrl, signal.SIGCONT)
    assert_alive(sim, ctrl)


def test_controller_resumes_after_sigcont(spawn, rust_bin, local_bus, domain_id):
    ctrl = _ctrl(spawn, rust_bin, state_timeout=0.5)
    sim = _sim(spawn, rust_bin)
    peer = _peer(local_bus, "safety_ctrl_cont")
    _running(peer)
    d0 = peer.diag_last(CTRL_DIAG)
    try:
        signal_proc(ctrl, signal.SIGSTOP)
        t_stop = time.monotonic()
        peer.wait_diag(SIM_DIAG, lambda d: d.values.get("watchdog") == "command timeout: brake", 2.0,
                       "command timeout: brake", after=t_stop)
    finally:
        signal_proc(ctrl, signal.SIGCONT)
    t_cont = time.monotonic()
    n_cmd = peer.count("cmd")
    try:
        peer.wait(lambda: peer.count("cmd") > n_cmd + 50, 3.0, "commands after SIGCONT")
        d = peer.wait_diag(SIM_DIAG, lambda d: d.values.get("watchdog") == "ok", 3.0, "sim commanded again",
                           after=t_cont)
        dc = peer.wait_diag(CTRL_DIAG, lambda d: d.values.get("watchdog") == "ok", 3.0,
                            "controller diagnostics after SIGCONT", after=t_cont)
        print(f"\n[safety] SIGCONT: commands again after "
              f"{1000 * (min(a for a, _ in peer.since('cmd', t_cont)) - t_cont):.0f} ms; "
              f"resume_events {d0.values['resume_events']} -> {dc.values['resume_events']}")
        # a client the controller has never seen: needs its discovery alive
        with param_client("/rpp_controller", domain_id, timeout=5.0) as pc:
            assert pc.get_parameters(["mode"]) == ["fuzzy_pd"]
    finally:
        ctrl_err = ctrl.stderr()
        if "Interrupted" in ctrl_err:
            print("[safety] controller stderr: " + "; ".join(
                ln.split("rustdds::")[-1][:120] for ln in ctrl_err.splitlines() if "Interrupted" in ln))
    assert_alive(sim, ctrl)


# ----------------------------------------------------------------------------------------

@pytest.mark.parametrize("action", ["brake", "zero_effort"])
def test_sim_alone_timeout_action(spawn, rust_bin, local_bus, action):
    """No controller ever: the timeout action applies from the first step."""
    sim = _sim(spawn, rust_bin, timeout_action=action)
    peer = _peer(local_bus, f"sim_alone_{action}")
    peer.wait(lambda: peer.count("js") > 20, 10.0, "joint states")
    d = peer.wait_diag(SIM_DIAG, lambda d: True, 3.0, "any status")
    peer.spin(0.6)
    d2 = [_d2(m) for _, m in peer.rec["js"]]
    wd = peer.diag_last(SIM_DIAG).values["watchdog"]
    print(f"\n[safety] sim alone, {action}: watchdog {wd!r}, d2 {d2[0]:.4f} -> {d2[-1]:.4f} m")
    assert wd.startswith("command timeout"), wd
    if action == "brake":
        assert wd == "command timeout: brake"
        assert max(d2) - min(d2) < 1e-6, f"brake let d2 move: {min(d2)}..{max(d2)}"
    else:
        assert d2[-1] <= 1e-9 + 0.0, f"zero effort: d2 should fall onto its end stop 0, is {d2[-1]}"
    assert_alive(sim)
