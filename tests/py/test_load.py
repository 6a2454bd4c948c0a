"""Load over real DDS on loopback (docs/faults.md).

* setpoint flood: JointTrajectory at 10 kHz (or as fast as Python publishes) for 10 s
  (30 s in soak mode) -> the loop keeps running (missed cycles compared with a baseline
  window of the same run), controller RSS bounded, the newest valid setpoint wins;
* parameter flood: set_parameters in a loop through the Cyclone-mapping client, valid and
  invalid values mixed -> same checks, the last valid value is the one in force;
* four arms: 4 controller+sim pairs in /arm1../arm4 on one domain for 15 s (60 s in soak
  mode), each with its own setpoint: each settles at its own; none hears another's topics
  (arm3's controller stays stale with commands_sent 0 while the other sims run, and when
  arm3's sim is killed only arm3 goes stale);
* a stopped reliable subscriber (SIGSTOP 9 s) of the three 1 kHz topics -> the writers
  refuse nothing, the sim never brakes, and the reader resumes on SIGCONT (RustDDS patch 20);
* clean shutdown under load: controller, sim and rpp_record on the loop's topics while
  setpoints stream at 1 kHz; SIGINT to all of them at once -> the controller prints its
  loop summary, the recorder exits 0 and its bag reads back with the rosbags package.

The machine's own timer misses several % of 1 kHz deadlines (cargo bench --bench timer);
so the flood is judged against a baseline taken in the same test, not against 0.1 %:
the flood may add at most RPP_FLOOD_MARGIN_PCT (default 5) percentage points to the
worst of: the same loop before and after the flood, and an identical unflooded loop (/ref)
running at the same time (this VM's stalls of up to ~150 ms dominate the misses).
Every test checks every command it receives against the actuator limits.
"""
from __future__ import annotations

import math
import os
import re
import signal
import subprocess
import sys
import time

import pytest

pytest.importorskip("cyclonedds")

from rpp_testutil import LAUNCH_SCRIPTS  # noqa: E402

from fault_util import (next_domain_id, EffortGuard, FaultPeer, cs_settled, ctrl_diag, dur, feedback, figures,  # noqa: E402
                        final_checks, missed_pct, reference, rss_kb, sim_diag, traj_pub, wait_cs_settled,
                        wait_running)
from node_util import (CS, FZ, JOINTS, JT, TARGET, TOL, assert_alive, param_client,  # noqa: E402
                       ros_cmd, stamp_ns, stamp_s, trajectory, with_env)

@pytest.fixture
def domain_id():
    return next_domain_id()


MARGIN = float(os.environ.get("RPP_FLOOD_MARGIN_PCT", "5.0"))
REF_NS = "/ref"
# SCHED_FIFO priority of the loop threads in the flood tests (0: the default scheduler).
# Without it, on a saturated machine the flooded node's I/O thread takes CPU from its own
# loop thread (the kernel shares CPU between processes/sessions first: autogroups), which
# says something about the machine, not about the loop; a real deployment runs the loop
# with realtime.priority (README).
RT_PRIO = int(os.environ.get("RPP_FLOOD_RT_PRIORITY", "20"))
RSS_LIMIT_KB = 10 * 1024


def _pair(spawn, rust_bin, ns=None, ctrl_params=None, sim_params=None, suffix=""):
    cp = {"diagnostics_period": 0.1, "state_publish_every": 10, "state_timeout": 0.5}
    cp.update(ctrl_params or {})
    sp = {"diagnostics_period": 0.1}
    sp.update(sim_params or {})
    args = ["-r", f"__ns:={ns}"] if ns else []
    ctrl = spawn(ros_cmd(rust_bin("rpp_controller"), *args, params=cp), name=f"rpp_controller{suffix}")
    sim = spawn(ros_cmd(rust_bin("rpp_sim"), *args, params=sp), name=f"rpp_sim{suffix}")
    return ctrl, sim


def _peer(local_bus, name, ns="/", diagnostics=True):
    peer = FaultPeer(local_bus(name, namespace=ns))
    guard = EffortGuard(peer.bus)
    peer.listen("cs", "rpp_controller/controller_state", CS, depth=50000)
    if diagnostics:
        peer.listen_diagnostics()
    return peer, guard


def _window(peer, name, t0_wall, t1_wall):
    """The first status published after t0 and the last before t1 (node stamps)."""
    a = peer.diag_at(name, t0_wall, before=False)
    b = peer.diag_at(name, t1_wall, before=True)
    assert a is not None and b is not None and b.stamp > a.stamp, f"no statuses in [{t0_wall}, {t1_wall}]"
    return a, b


def _settled_at(spawn, rust_bin, local_bus, name, reference_pair=False, ctrl_params=None):
    ctrl, sim = _pair(spawn, rust_bin, ctrl_params=ctrl_params)
    if reference_pair:      # an identical loop in /ref that is not flooded: same machine, same time
        _pair(spawn, rust_bin, ns=REF_NS, suffix="_ref", ctrl_params=ctrl_params)
    peer, guard = _peer(local_bus, name)
    wait_running(peer)
    if reference_pair:
        wait_running(peer, REF_NS)
    pub = traj_pub(peer)
    pub.publish(peer.bus.make(JT, **trajectory(JOINTS, TARGET)))
    wait_cs_settled(peer, TARGET, 15.0)
    return ctrl, sim, peer, guard, pub


# ----------------------------------------------------------------------------------------

def test_reliable_subscribers_do_not_grow_the_controller(spawn, rust_bin, local_bus):
    """A reliable reader of the 1 kHz state topics (a recorder, rpp_view) must not make the
    controller hold seconds of history: the writers are KeepLast(10). Before RustDDS patch 9
    (third_party/README.md) acknowledged samples were dropped only every 6 s: RSS 16 → 40 MB
    within 15 s of `rpp_view` subscribing."""
    ctrl = spawn(ros_cmd(rust_bin("rpp_controller"), params={"diagnostics_period": 0.2}), name="rpp_controller")
    spawn(ros_cmd(rust_bin("rpp_sim"), params={"diagnostics_period": 0.2}), name="rpp_sim")
    peer = FaultPeer(local_bus("rss"))
    peer.listen_diagnostics()
    wait_running(peer)
    rss_alone = rss_kb(ctrl.pid)[0]
    got = {"cs": [], "fz": []}
    for key, topic, t in (("cs", "rpp_controller/controller_state", CS), ("fz", "rpp_controller/fuzzy_state", FZ)):
        peer.bus.subscription(topic, t, lambda m, k=key: got[k].append(stamp_ns(m.header.stamp)),
                              reliable=True, depth=5000)
    peer.wait(lambda: len(got["cs"]) > 500 and len(got["fz"]) > 500, 15.0, "the reliable readers get data")
    peer.spin(2.0)

    def last_status():
        return [d for d in peer.diags if d.name == ctrl_diag()][-1]
    rss0, d0, n0 = rss_kb(ctrl.pid)[0], last_status(), {k: len(v) for k, v in got.items()}
    peer.spin(10.0)
    rss1, d1 = rss_kb(ctrl.pid)[0], last_status()
    # counted by stamp (the state each sample answers) between the two statuses, once this
    # Python peer has decoded past the window: it decodes little more than the 2 x 1 kHz, and on a
    # busy 2-core machine falls seconds behind (CI: 8393 of 9928 controller_state samples taken
    # by the window's end, all 10015 fuzzy_state ones); the readers' 5000-deep histories hold
    # 5 s of such a backlog (with 20000-deep ones this peer fell 10 s behind here: deeper is slower)
    lo, hi = int(d0.stamp * 1e9), int(d1.stamp * 1e9)
    peer.wait(lambda: all(v and v[-1] > hi for v in got.values()), 30.0, "the readers decoded past the window")
    n = {k: sum(1 for x in v if lo < x <= hi) for k, v in got.items()}
    n_taken = {k: len(v) - n0[k] for k, v in got.items()}
    sent = d1.num("commands_sent") - d0.num("commands_sent")  # state topics go with every command
    figures("reliable subscribers", rss_alone_kb=rss_alone, rss_at_start_kb=rss0, rss_after_10s_kb=rss1,
            commands_sent=sent, controller_state_received=n["cs"], fuzzy_state_received=n["fz"],
            taken_by_window_end=n_taken)
    assert rss1 - rss0 < 4 * 1024, f"controller RSS {rss0} → {rss1} kB in 10 s with two reliable readers"
    assert rss1 - rss_alone < 8 * 1024, f"controller RSS {rss_alone} kB alone, {rss1} kB with two reliable readers"
    # still reliable: every sample published in the window came (the statuses that bound
    # the count are up to one diagnostics period older than the window's ends)
    for k in ("cs", "fz"):
        assert sent > 5000 and abs(n[k] / sent - 1) < 0.06, f"{k}: {n[k]} samples received, {sent} commands sent"
    assert_alive(ctrl)


def test_setpoint_flood(spawn, rust_bin, local_bus):
    ctrl, sim, peer, guard, pub = _settled_at(spawn, rust_bin, local_bus, "load_setpoints", reference_pair=True,
                                              ctrl_params={"realtime.priority": RT_PRIO})
    base_s, flood_s, rate = dur(5.0, 20.0), dur(10.0, 30.0), 10_000.0
    d_start = peer.wait_next_diag(ctrl_diag())
    t_b0 = time.time()
    peer.spin(base_s)
    t_b1 = time.time()
    rss0, hwm0 = rss_kb(ctrl.pid)
    # two valid targets near TARGET, alternating; the last message a third, distinct one
    a = peer.bus.make(JT, **trajectory(JOINTS, TARGET))
    b = peer.bus.make(JT, **trajectory(JOINTS, [TARGET[0] + 0.01, TARGET[1] + 0.01, TARGET[2] + 0.01]))
    last_target = [TARGET[0] - 0.05, 0.45, 0.95]
    c = peer.bus.make(JT, **trajectory(JOINTS, last_target))
    msgs = (a, b)
    rss_peak, n = rss0, 0
    t_f0, t0 = time.time(), time.monotonic()
    next_rss = t0 + 0.25
    while True:
        now = time.monotonic()
        if now - t0 >= flood_s:
            break
        due = min(int((now - t0) * rate), n + 200)     # bursts of at most 200: the flood ends on time
        while n < due:
            pub.publish(msgs[n & 1])
            n += 1
        if now >= next_rss:
            rss_peak = max(rss_peak, rss_kb(ctrl.pid)[0])
            next_rss += 0.25
        if n >= due:
            time.sleep(0.0002)
    pub.publish(c)
    n += 1
    t_f1 = time.time()
    flood_s = time.monotonic() - t0
    achieved = n / flood_s
    # the newest valid setpoint wins
    t_after = time.monotonic()
    peer.wait(lambda: peer.since("cs", t_after) and all(
        abs(r - t) < 1e-12 for r, t in zip(reference(peer.last("cs")), last_target)), 10.0,
        f"controller_state reference == the last setpoint {last_target}",
        on_fail=lambda: f"reference {reference(peer.last('cs'))}")
    wait_cs_settled(peer, last_target, 10.0, t_after=t_after)
    rss1, hwm1 = rss_kb(ctrl.pid)
    rss_peak = max(rss_peak, rss1)
    peer.spin(max(0.0, base_s - (time.time() - t_f1)))
    t_b3 = time.time()
    base, base2, flood, d_f0, d_f1, ref = _missed(peer, (t_b0, t_b1), (t_f0, t_f1), (t_f1, t_b3))
    d_end = final_checks(peer, guard)
    figures("setpoint flood", sched_fifo=_sched_fifo(ctrl), target_rate_hz=rate, achieved_rate_hz=achieved, sent=n, flood_s=flood_s,
            missed_baseline_pct=base[0], missed_after_pct=base2[0], missed_flood_pct=flood[0],
            missed_reference_loop_during_flood_pct=ref[0],
            missed_flood=f"{flood[1]:.0f}/{flood[2]:.0f}", rss_before_kb=rss0, rss_peak_kb=rss_peak,
            rss_after_kb=rss1, vmhwm_kb=hwm1, rss_growth_kb=rss_peak - rss0,
            outgoing_dropped=d_f1.num("outgoing_dropped") - d_f0.num("outgoing_dropped"),
            jitter_p99_us=d_f1.values.get("jitter_p99_us"), jitter_max_us=d_f1.values.get("jitter_max_us"),
            stale_events=d_end.num("stale_events") - d_start.num("stale_events"))
    assert d_end.num("rejected_inputs") == d_start.num("rejected_inputs"), "valid setpoints were refused"
    assert d_end.num("stale_events") == d_start.num("stale_events"), "the loop went stale during the flood"
    assert rss_peak - rss0 < RSS_LIMIT_KB, f"controller RSS grew by {rss_peak - rss0} kB"
    # the loop kept running: every period either ran or was counted missed
    elapsed = d_f1.stamp - d_f0.stamp
    assert flood[2] + flood[1] > 0.9 * 1000 * elapsed, f"{flood[2]} cycles + {flood[1]} missed in {elapsed:.1f} s"
    _assert_missed(base, base2, flood, ref)
    assert_alive(ctrl, sim)


def _sched_fifo(ctrl) -> str:
    if RT_PRIO <= 0:
        return "off"
    return "not permitted" if "SCHED_FIFO priority" in ctrl.stderr() else f"priority {RT_PRIO}"


def _missed(peer, before, during, after):
    """Missed-cycle % of the controller in three windows (wall-clock (t0, t1) pairs), and of
    the unflooded reference loop during the flood."""
    b = missed_pct(*_window(peer, ctrl_diag(), *before))
    d_f0, d_f1 = _window(peer, ctrl_diag(), *during)
    a = missed_pct(*_window(peer, ctrl_diag(), *after))
    r = missed_pct(*_window(peer, ctrl_diag(REF_NS), *during))
    return b, a, missed_pct(d_f0, d_f1), d_f0, d_f1, r


def _assert_missed(before, after, flood, ref):
    """The flood may add MARGIN points to the worst of: this loop before and after the flood
    (the other work on this machine drifts) and an identical unflooded loop during it (this
    VM's stalls of up to ~150 ms, which dominate the misses, hit both loops at once)."""
    worst = max(before[0], after[0], ref[0])
    assert flood[0] <= worst + MARGIN, (f"missed cycles {flood[0]:.2f} % during the flood vs {before[0]:.2f} % "
                                        f"before, {after[0]:.2f} % after and {ref[0]:.2f} % in the unflooded "
                                        f"reference loop meanwhile (margin {MARGIN} points)")


def test_parameter_flood(spawn, rust_bin, local_bus, domain_id):
    ctrl, sim, peer, guard, pub = _settled_at(spawn, rust_bin, local_bus, "load_params", reference_pair=True,
                                              ctrl_params={"realtime.priority": RT_PRIO})
    base_s, flood_s = dur(4.0, 20.0), dur(6.0, 30.0)
    d_start = peer.wait_next_diag(ctrl_diag())
    t_b0 = time.time()
    peer.spin(base_s)
    t_b1 = time.time()
    rss0, _ = rss_kb(ctrl.pid)
    rss_peak = rss0
    calls = invalid = 0
    wrong = []
    last = [77.5, 66.25, 55.125]
    with param_client("/rpp_controller", domain_id) as pc:
        assert pc.get_parameters(["mode"]) == ["fuzzy_pd"]        # pd.* gains are not the active ones
        t_f0, t0 = time.time(), time.monotonic()
        while time.monotonic() - t0 < flood_s:
            if calls % 5 == 4:
                res = pc.set_parameters({"pd.kp": [math.nan, 50.0, 50.0]})
                invalid += 1
                ok_expected = False
            else:
                v = 50.0 + calls % 7
                res = pc.set_parameters({"pd.kp": [v, v + 1.0, v + 2.0]})
                ok_expected = True
            calls += 1
            if len(res) != 1 or bool(res[0]["successful"]) != ok_expected:
                wrong.append((calls, res))
            if calls % 20 == 0:
                rss_peak = max(rss_peak, rss_kb(ctrl.pid)[0])
                peer.bus.spin_once(0.0)
        res = pc.set_parameters({"pd.kp": last})
        calls += 1
        t_f1 = time.time()
        rate = calls / (time.monotonic() - t0)
        got = pc.get_parameters(["pd.kp"])[0]
    peer.spin(base_s)
    t_b3 = time.time()
    rss1, hwm1 = rss_kb(ctrl.pid)
    rss_peak = max(rss_peak, rss1)
    base, base2, flood, d_f0, d_f1, ref = _missed(peer, (t_b0, t_b1), (t_f0, t_f1), (t_f1, t_b3))
    # the arm stayed where it was
    dev = max((max(abs(a - b) for a, b in zip(feedback(m), TARGET)) for t, m in peer.rec["cs"]
               if stamp_s(m.header.stamp) >= t_f0), default=math.nan)
    d_end = final_checks(peer, guard)
    figures("parameter flood", sched_fifo=_sched_fifo(ctrl), calls=calls, invalid=invalid, rate_per_s=rate, flood_s=flood_s,
            missed_baseline_pct=base[0], missed_after_pct=base2[0], missed_flood_pct=flood[0],
            missed_reference_loop_during_flood_pct=ref[0],
            missed_flood=f"{flood[1]:.0f}/{flood[2]:.0f}", rss_before_kb=rss0, rss_peak_kb=rss_peak, vmhwm_kb=hwm1, rss_growth_kb=rss_peak - rss0,
            max_deviation_from_setpoint=dev,
            rejected_inputs=d_end.num("rejected_inputs") - d_start.num("rejected_inputs"))
    assert not wrong, f"{len(wrong)} calls answered unexpectedly, first {wrong[:2]}"
    assert res[0]["successful"] and got == last, f"last valid value not in force: {got} (set {last}: {res})"
    assert d_end.num("rejected_inputs") - d_start.num("rejected_inputs") == invalid
    assert dev < TOL, f"the arm moved {dev} during the parameter flood"
    assert rss_peak - rss0 < RSS_LIMIT_KB, f"controller RSS grew by {rss_peak - rss0} kB"
    _assert_missed(base, base2, flood, ref)
    assert_alive(ctrl, sim)


# ----------------------------------------------------------------------------------------

ARM_TARGETS = {
    1: [math.radians(-20.0), 0.35, 0.70],
    2: [math.radians(0.0), 0.50, 0.80],
    3: [math.radians(20.0), 0.65, 0.90],
    4: [math.radians(40.0), 0.80, 1.00],
}


def test_four_arms_isolated(spawn, rust_bin, local_bus):
    run_s = dur(15.0, 60.0)
    arms = sorted(ARM_TARGETS)
    ns = {k: f"/arm{k}" for k in arms}
    # four real-time loops (SCHED_FIFO 50, the default) and their publisher threads on this
    # 2-core machine would starve this test's own Python peers; isolation is the point here
    params = {"diagnostics_period": 0.2, "state_publish_every": 20, "realtime.priority": 0}
    ctrls, sims = {}, {}
    for k in arms:
        ctrls[k] = spawn(ros_cmd(rust_bin("rpp_controller"), "-r", f"__ns:={ns[k]}",
                                 params={**params, "state_timeout": 0.5}), name=f"rpp_controller_arm{k}")
    for k in arms:
        if k != 3:
            sims[k] = spawn(ros_cmd(rust_bin("rpp_sim"), "-r", f"__ns:={ns[k]}",
                                    params={"diagnostics_period": 0.2}), name=f"rpp_sim_arm{k}")
    peers, guards = {}, {}
    for k in arms:
        peers[k], guards[k] = _peer(local_bus, f"arms_{k}", ns=ns[k], diagnostics=(k == 1))
    diag = peers[1]
    for k in arms:
        if k != 3:
            wait_running(diag, ns[k], timeout=20.0)
    # arm3 has no sim yet: its controller hears none of the other three
    diag.spin(1.0)
    d3 = diag.wait_next_diag(ctrl_diag(ns[3]))
    assert d3.values["watchdog"] == "stale" and d3.num("commands_sent") == 0, d3.values
    assert guards[3].count == 0, f"{guards[3].count} commands on /arm3/joint_commands without a sim"
    t_sim3 = time.monotonic()
    sims[3] = spawn(ros_cmd(rust_bin("rpp_sim"), "-r", f"__ns:={ns[3]}", params={"diagnostics_period": 0.2}),
                    name="rpp_sim_arm3")
    wait_running(diag, ns[3], timeout=20.0)
    peers[3].wait(lambda: guards[3].stamps, 5.0, "commands on /arm3/joint_commands")
    first3 = min(a for a, _ in guards[3].stamps) - t_sim3
    pubs = {k: traj_pub(peers[k]) for k in arms}
    t_go, t_go_wall = time.monotonic(), time.time()
    for k in arms:
        pubs[k].publish(peers[k].bus.make(JT, **trajectory(JOINTS, ARM_TARGETS[k])))
    settle = {}

    def all_settled():
        for k in arms:
            if k not in settle:
                for p in peers.values():
                    p.bus.spin_once(0.0)
                t = cs_settled(peers[k], ARM_TARGETS[k], t_go)
                if t is not None:
                    settle[k] = t
        return len(settle) == len(arms)
    diag.wait(all_settled, 20.0, "every arm to settle at its own setpoint",
              on_fail=lambda: str({k: feedback(peers[k].last("cs")) for k in arms}))
    # run on, then kill arm3's sim: only arm3 goes stale
    t_end = t_go + run_s
    kill_at = t_end - 4.0
    while time.monotonic() < kill_at:
        for p in peers.values():
            p.bus.spin_once(0.002)
    before = {k: diag.wait_next_diag(ctrl_diag(ns[k])) for k in arms}
    t_kill, t_kill_wall = time.monotonic(), time.time()
    sims[3].popen.send_signal(signal.SIGKILL)
    sims[3].popen.wait(5)
    d_stale = diag.wait_diag(ctrl_diag(ns[3]), lambda d: d.values.get("watchdog") == "stale", 3.0,
                             "arm3 stale", after=t_kill)
    while time.monotonic() < t_end:
        for p in peers.values():
            p.bus.spin_once(0.002)
    after = {k: diag.wait_next_diag(ctrl_diag(ns[k])) for k in arms}
    for p in peers.values():
        p.bus.spin_once(0.0)
    # every arm3 command after the kill answers a state sim3 published before it died
    late3 = [s for _, s in guards[3].stamps if s * 1e-9 > t_kill_wall + 0.05]
    stats = {}
    for k in arms:
        fb = feedback(peers[k].last("cs"))
        stats[k] = dict(settle_s=round(settle[k] - t_go_wall, 3),
                        final_err=max(abs(a - b) for a, b in zip(fb, ARM_TARGETS[k])),
                        commands_after_kill=after[k].num("commands_sent") - before[k].num("commands_sent"),
                        watchdog=after[k].values["watchdog"],
                        stale_events=after[k].num("stale_events"),
                        missed_pct=round(100 * after[k].num("missed_cycles") / max(1, after[k].num("cycles")), 2))
    figures("four arms", run_s=run_s, arm3_first_command_after_its_sim_ms=1000 * first3,
            arm3_stale_after_kill_ms=1000 * (d_stale.stamp - t_kill_wall), per_arm=stats)
    for k in arms:
        if k == 3:
            assert after[3].values["watchdog"] == "stale"
            # commands until state_timeout (0.5 s) after the last state, counted from the status
            # taken before the kill: that one was stamped `lead` s before the kill (one
            # diagnostics period, more when this loaded test's peer drained it late)
            lead = max(0.0, t_kill_wall - before[3].stamp)
            stats[3]["status_lead_s"] = round(lead, 3)
            assert stats[3]["commands_after_kill"] <= (lead + 0.5 + 0.3) * 1000, stats[3]
            assert d_stale.stamp - t_kill_wall <= 0.5 + 0.2 + 0.3, "arm3 stale too late"
            assert not late3, f"arm3 answered {len(late3)} states stamped after its sim was killed"
            # (a command computed just before the stale cycle may still be in the publisher's
            # queue when the stale status goes out: compare from the next status on)
            d_stale2 = diag.diag_at(ctrl_diag(ns[3]), d_stale.stamp + 0.01, before=False)
            assert d_stale2 is not None and after[3].num("commands_sent") == d_stale2.num("commands_sent"), \
                "arm3 commanded while stale"
        else:
            assert after[k].values["watchdog"] == "ok", (k, after[k].values)
            # the kill did not slow it: its command rate after the kill against its own rate
            # between the setpoint and the kill (on a saturated CI machine ten processes share
            # two cores and a loop commands as fast as its sim sends states: 240/s was seen)
            g0 = diag.diag_at(ctrl_diag(ns[k]), t_go_wall, before=False)
            rate_before = (before[k].num("commands_sent") - g0.num("commands_sent")) / (before[k].stamp - g0.stamp)
            rate_after = stats[k]["commands_after_kill"] / (after[k].stamp - before[k].stamp)
            stats[k].update(commands_per_s_before=round(rate_before), commands_per_s_after=round(rate_after))
            assert rate_after > 0.5 * rate_before and rate_after > 100, (k, stats[k])
            assert stats[k]["final_err"] < TOL, (k, stats[k])
            assert after[k].num("stale_events") == before[k].num("stale_events"), (k, "went stale")
        # each arm's sim only ever heard its own controller
        s = diag.diag_last(sim_diag(ns[k]))
        assert s is not None and s.num("effort_clamped") == 0, (k, s and s.values)
        print(f"[limits] {guards[k].check(commands_sent=after[k].num('commands_sent'))}")
    assert_alive(*ctrls.values(), *(sims[k] for k in arms if k != 3))


# ----------------------------------------------------------------------------------------

def _rosbags():
    try:
        import rosbags  # noqa: F401,F811
        del rosbags
    except ImportError:
        r = subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--disable-pip-version-check", "rosbags"],
                           capture_output=True, text=True, timeout=300)
        if r.returncode != 0:
            pytest.skip(f"rosbags not installable: {r.stderr[-300:]}")
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore
    return Reader, Stores, get_types_from_msg, get_typestore


def _full_type(name: str) -> str:
    parts = name.strip().split("/")
    return f"{parts[0]}/msg/{parts[1]}" if len(parts) == 2 else name.strip()


def _typestore(conns, Stores, get_types_from_msg, get_typestore, repo_root):
    """Jazzy's typestore plus the types it lacks: from the definitions the bag embeds
    (rosbag2 ``ros2msg`` bundles), else from the vendored .msg files."""
    ts = get_typestore(Stores.ROS2_JAZZY)
    how = {}
    for c in conns:
        if c.msgtype in ts.types:
            continue
        data = getattr(c.msgdef, "data", c.msgdef)
        add = {}
        try:
            sections = re.split(r"^={10,}\s*$", data, flags=re.M)
            add.update(get_types_from_msg(sections[0], c.msgtype))
            for sec in sections[1:]:
                lines = sec.strip("\n").split("\n")
                if lines and lines[0].startswith("MSG:"):
                    name = _full_type(lines[0][4:])
                    if name not in ts.types and name not in add:
                        add.update(get_types_from_msg("\n".join(lines[1:]), name))
            ts.register(add)
            how[c.msgtype] = "bag"
        except Exception:  # noqa: BLE001 - fall back to the repository's copy
            pkg, _, nm = c.msgtype.split("/")
            for p in (repo_root / "msgs" / "msg" / f"{nm}.msg",
                      repo_root / "msgs" / "ros2_std" / pkg / "msg" / f"{nm}.msg"):
                if p.exists():
                    ts.register(get_types_from_msg(p.read_text(), c.msgtype))
                    how[c.msgtype] = "repo"
                    break
    return ts, how


def test_clean_shutdown_under_load_with_recorder(spawn, rust_bin, local_bus, ros_env, tmp_path, repo_root):
    from conftest import find_binary
    rec_bin = find_binary("rpp_record")
    if rec_bin is None:
        pytest.skip("rpp_record not built")
    Reader, Stores, get_types_from_msg, get_typestore = _rosbags()
    ctrl, sim = _pair(spawn, rust_bin, ctrl_params={"state_publish_every": 1})
    bag = tmp_path / "bag"
    rec = spawn([str(rec_bin), "-o", str(bag)], name="rpp_record",
                env=with_env(ros_env, RUST_LOG="info,rustdds=error,ros2_client=error"))
    peer, guard = _peer(local_bus, "load_shutdown")
    wait_running(peer)
    pub = traj_pub(peer)
    deadline = time.monotonic() + 15.0
    while "recording to" not in rec.stderr() and time.monotonic() < deadline:
        peer.spin(0.1)
    peer.spin(1.0)             # the recorder's readers match the nodes' writers
    # load: setpoints at ~1 kHz (alternating, near TARGET) and the 1 kHz state topics
    msgs = [peer.bus.make(JT, **trajectory(JOINTS, [TARGET[0] + 0.01 * (i % 2), TARGET[1], TARGET[2]]))
            for i in range(2)]
    run_s, rate = dur(3.0, 20.0), 1000.0
    t0 = time.monotonic()
    n, next_spin = 0, t0
    while (now := time.monotonic()) - t0 < run_s:
        while n < int((now - t0) * rate):
            pub.publish(msgs[n & 1])
            n += 1
        if now >= next_spin:
            peer.bus.spin_once(0.0)
            next_spin = now + 0.05
        time.sleep(0.0005)
    achieved = n / (time.monotonic() - t0)
    # SIGINT everything at once, mid-run
    procs = {"rpp_controller": ctrl, "rpp_sim": sim, "rpp_record": rec}
    t_int = time.monotonic()
    for p in procs.values():
        os.killpg(p.pid, signal.SIGINT)
    rcs = {}
    for name, p in procs.items():
        try:
            rcs[name] = p.popen.wait(timeout=15)
        except subprocess.TimeoutExpired:
            rcs[name] = None
    t_exit = time.monotonic() - t_int
    out = ctrl.stdout()
    summary = [ln for ln in out.splitlines() if "loop summary:" in ln]
    rec_line = [ln for ln in (rec.stdout() + rec.stderr()).splitlines() if ln.startswith("rpp_record:")]
    assert rcs["rpp_controller"] == 0, f"controller rc {rcs['rpp_controller']}:\n{ctrl.log()}"
    assert summary, f"no loop summary line:\n{out}"
    assert rcs["rpp_record"] == 0, f"recorder rc {rcs['rpp_record']}:\n{rec.log()}"
    assert rcs["rpp_sim"] == 0, f"sim rc {rcs['rpp_sim']}"
    # the bag reads back
    counts, undecodable, over = {}, {}, 0
    t_read = time.monotonic()
    with Reader(bag) as reader:
        ts, how = _typestore(reader.connections, Stores, get_types_from_msg, get_typestore, repo_root)
        meta = {c.topic: c.msgcount for c in reader.connections}
        for conn, log_ns, raw in reader.messages():
            try:
                m = ts.deserialize_cdr(raw, conn.msgtype)
            except Exception as e:  # noqa: BLE001 - any decode error is a finding
                undecodable.setdefault(conn.topic, repr(e))
                continue
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
            if conn.topic == "/joint_commands":
                from fault_util import LIMITS
                e = dict(zip(m.name, m.effort))
                over += any(abs(e[j]) > LIMITS[j] for j in JOINTS)
    t_read = time.monotonic() - t_read
    figures("clean shutdown", setpoints_sent=n, setpoint_rate_hz=achieved, types=how, run_s=run_s, exit_s=t_exit, rcs=rcs,
            loop_summary=summary[-1].split("loop summary: ")[-1][:140],
            recorder=rec_line[-1][:200] if rec_line else None, bag_counts=counts, read_s=t_read)
    assert not undecodable, f"undecodable in the bag: {undecodable}"
    for t in ("/joint_states", "/joint_commands", "/rpp_controller/controller_state",
              "/rpp_controller/joint_trajectory", "/diagnostics"):
        assert counts.get(t, 0) > 0, f"nothing of {t} in the bag: {counts}"
    assert counts["/joint_states"] > 500 * run_s, counts
    assert counts == {t: c for t, c in meta.items() if c}, f"metadata counts {meta} != read {counts}"
    assert over == 0, f"{over} recorded commands outside the limits"
    cyc = re.search(r"loop summary: (\d+) cycles", summary[-1])
    assert cyc and int(cyc.group(1)) > 1000 * run_s * 0.8, summary[-1]
    print(f"[limits] {guard.check()}")


# a reliable subscriber that stops answering (SIGSTOP) -------------------------------------

_STOPPED_READER = r"""
import sys, time
from rpp_bus import Bus
bus = Bus("stopped_reader", domain_id=int(sys.argv[1]), backend="cyclonedds")
got = {}
for topic, t in (("joint_states", "sensor_msgs/msg/JointState"), ("joint_commands", "sensor_msgs/msg/JointState"),
                 ("rpp_controller/controller_state", "control_msgs/msg/JointTrajectoryControllerState")):
    got[topic] = []
    bus.subscription(topic, t, got[topic], reliable=True, depth=10)
t0 = time.monotonic()
while time.monotonic() - t0 < 20 and not all(len(v) > 100 for v in got.values()):
    bus.spin_once(0.05)
print("receiving" if all(len(v) > 100 for v in got.values()) else f"NOT receiving {[len(v) for v in got.values()]}",
      flush=True)
# after a stop (a jump in wall time between two turns): for 20 s, every 0.5 s, the newest
# stamp taken so far per topic, as "resumed <topic> <stamp s>" lines
resumed_at, last, newest, next_print = None, time.time(), {}, 0.0
while True:
    bus.spin_once(0.05)
    now = time.time()
    if now - last > 1.0 and resumed_at is None:
        resumed_at = now
    last = now
    if resumed_at is None:
        for v in got.values():
            v.clear()
        continue
    for topic, v in got.items():
        for m in v:
            newest[topic] = max(newest.get(topic, 0.0), m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec)
        v.clear()
    if now >= next_print and now - resumed_at < 20.0:
        next_print = now + 0.5
        for topic in got:
            print("resumed", topic, newest.get(topic, 0.0), now, flush=True)
"""


# past the 8 192-sample window at 1 kHz (8.19 s), and a second inside the reader's lease (Cyclone
# DDS's default 10 s): at 9.5 s, on a loaded machine, 2 of 13 runs (and 1 of 5 of the build
# before the I/O threads' priority) resumed a reader that then got nothing for 25 s
STOPPED_S = float(os.environ.get("RPP_STOPPED_READER_S", "9.0"))


def test_a_stopped_reliable_subscriber_does_not_hold_the_loop(spawn, rust_bin, local_bus, ros_env, domain_id):
    """A reliable reader of ``joint_states``, ``joint_commands`` and ``controller_state`` in
    another process is stopped (SIGSTOP) for 9 s: its participant stays alive to discovery
    (Cyclone DDS's default lease is 10 s) but it acknowledges nothing. The writers are
    KEEP_LAST(10), and DDS lets a KEEP_LAST writer drop what a reader has not acknowledged,
    never wait for it. Before RustDDS patch 20 (third_party/README.md) each writer refused
    every sample once 8 192 were unacknowledged (8.2 s at 1 kHz): the controller dropped
    ~500 commands and the sim braked. Judged by the nodes' own counters over the stopped
    seconds; after SIGCONT the reader must get samples written while it was stopped or
    later (the writer dropped the oldest it held for it: a GAP, not a stall)."""
    ctrl, sim = _pair(spawn, rust_bin, ctrl_params={"state_publish_every": 1})
    peer, guard = _peer(local_bus, "stopped_reader_test")
    wait_running(peer)
    pub = traj_pub(peer)
    pub.publish(peer.bus.make(JT, **trajectory(JOINTS, TARGET)))
    wait_cs_settled(peer, TARGET, 15.0)
    env = dict(ros_env, PYTHONPATH=os.pathsep.join([str(LAUNCH_SCRIPTS), ros_env.get("PYTHONPATH", "")]))
    reader = spawn([sys.executable, "-c", _STOPPED_READER, str(domain_id)], name="stopped_reader", env=env)
    peer.wait(lambda: "receiving" in reader.output(), 25.0, "the reader's verdict")
    assert "NOT receiving" not in reader.output(), reader.log()
    stopped = STOPPED_S
    t0 = time.time()
    peer.spin(0.5)
    t_stop = time.time()
    reader.popen.send_signal(signal.SIGSTOP)
    try:
        peer.spin(stopped)
    finally:
        reader.popen.send_signal(signal.SIGCONT)
    t1 = time.time()

    def newest():     # per topic: (newest stamp taken, when the reader said so), the last report
        out = {}
        # complete lines only: the reader's output is read while it writes (a line cut at its
        # buffer's edge, "resumed <topic>" alone, was seen in CI)
        for ln in reader.stdout().split("\n")[:-1]:
            f = ln.split()
            if len(f) == 4 and f[0] == "resumed":
                out[f[1]] = (float(f[2]), float(f[3]))
        return out

    def caught_up():
        n = newest()
        return len(n) == 3 and all(st > t_stop + 1.0 for st, _ in n.values())
    # (the writer repairs what it kept for the reader, up to 8 192 samples per topic: in order,
    # so the stamps catch up over some seconds; > t_stop + 1 s is past what the socket held)
    deadline = time.monotonic() + 25.0
    while not caught_up() and time.monotonic() < deadline:
        peer.spin(0.2)
    assert caught_up(), ("the resumed reader got nothing written during its stop within 25 s "
                         f"(newest stamps - SIGSTOP: { {k: round(st - t_stop, 3) for k, (st, _) in newest().items()} })")
    resumed = {k: st for k, (st, _) in newest().items()}
    c0, c1 = _window(peer, ctrl_diag(), t0, t1)
    s0, s1 = _window(peer, sim_diag(), t0, t1)
    d = {k: c1.num(k) - c0.num(k) for k in ("cycles", "held_cycles", "outgoing_dropped", "commands_sent")}
    d["sim_command_timeouts"] = s1.num("command_timeouts") - s0.num("command_timeouts")
    figures("stopped reliable subscriber", stopped_s=stopped, **d,
            newest_stamp_when_caught_up_minus_sigcont_s={k: round(v - t1, 3) for k, v in resumed.items()})
    assert d["cycles"] > 800 * stopped, d
    assert d["outgoing_dropped"] == 0, f"the controller's writers refused samples while a reader was stopped: {d}"
    assert d["sim_command_timeouts"] == 0, f"the sim went without commands while a reader was stopped: {d}"
    assert d["held_cycles"] < 0.05 * d["cycles"], f"the controller held (no new state) while a reader was stopped: {d}"
    final_checks(peer, guard)
    assert_alive(ctrl)
    assert_alive(sim)
