"""Faults of the plant side and hostile input, over real DDS on loopback (docs/faults.md).

* the sim hangs (SIGSTOP: sockets open, nothing published) -> the controller reports
  stale within state_timeout and stops commanding; SIGCONT -> it recovers by itself;
* the sim runs at a wrong rate (100 Hz, 5000 Hz; 1000 Hz as the reference) -> the
  controller keeps controlling; settling figures per rate;
* a rogue plant (a cyclonedds publisher on joint_states, no sim) sends duplicated,
  older (out of order), late (after a gap, as a burst) and forward-jumping stamps -> every
  joint_commands stamp is the stamp of an accepted state and never goes backwards, the
  duplicates/older ones are counted, the jump is accepted, the loop recovers by itself;
  a single stamp from the future blocks newer-but-smaller stamps until the plant clock
  passes it (measured);
* a sim restarted in simulated time (plant stamps start again at 0) must be answered;
* malformed CDR bytes straight onto rt/joint_states, rt/joint_commands and
  rt/rpp_controller/joint_trajectory from a raw writer (random bytes, truncations, huge
  length prefixes, invalid UTF-8) and typed messages with huge / empty / mismatched arrays
  and unknown names -> both nodes stay up, keep controlling, count and log the refusal.

Every test listens to joint_commands throughout and checks every command against the
actuator limits (fault_util.EffortGuard). The controller dying or stalling (the sim
brakes within command_timeout) is tested in test_safety.py.

Durations: CI by default, longer with RPP_SOAK=1 (tests/soak.sh).
"""
from __future__ import annotations

import random
import re
import signal
import time

import pytest

pytest.importorskip("cyclonedds")

from fault_util import (next_domain_id, ROGUE, EffortGuard, FaultPeer, RawWriter, ctrl_diag, dur,  # noqa: E402
                        feedback, figures, final_checks, hostile_payloads, joint_state, missed_pct,
                        reference, settle_time, sim_diag, traj_pub, wait_cs_settled, wait_running)
from node_util import (CS, INFO_LOG, INITIAL, JOINTS, JS, JT, TARGET, TOL, assert_alive,  # noqa: E402
                       ordered, param_client, ros_cmd, signal_proc, stamp_s, trajectory, with_env)

@pytest.fixture
def domain_id():
    return next_domain_id()


DIAG = 0.05           # diagnostics period of both nodes here (detection times to ~50 ms)
SLACK = 0.2           # scheduling slack on this shared 2-core machine
MS = 1_000_000


def _ctrl(spawn, rust_bin, ns=None, name="rpp_controller", env=None, **params):
    p = {"diagnostics_period": DIAG, "state_publish_every": 10}
    p.update(params)
    args = ["-r", f"__ns:={ns}"] if ns else []
    return spawn(ros_cmd(rust_bin("rpp_controller"), *args, params=p), name=name, env=env)


def _sim(spawn, rust_bin, ns=None, name="rpp_sim", **params):
    p = {"diagnostics_period": DIAG}
    p.update(params)
    args = ["-r", f"__ns:={ns}"] if ns else []
    return spawn(ros_cmd(rust_bin("rpp_sim"), *args, params=p), name=name)


def _peer(local_bus, name, states=False, cs=True):
    peer = FaultPeer(local_bus(name))
    guard = EffortGuard(peer.bus)
    if states:
        peer.listen("js", "joint_states", JS, depth=20000)
    if cs:
        peer.listen("cs", "rpp_controller/controller_state", CS, depth=20000)
    peer.listen_diagnostics()
    return peer, guard


# ----------------------------------------------------------------------------------------
# the sim hangs

def _sigstop_sim(peer, sim, stopped):
    """SIGSTOP the sim mid-move for ``stopped`` s; returns (t_stop, t_stop_wall, t_cont,
    t_cont_wall, stale status seen, status while stopped)."""
    d = d_stopped = None
    try:
        t_stop, t_stop_wall = time.monotonic(), time.time()
        signal_proc(sim, signal.SIGSTOP)
        d = peer.wait_diag(ctrl_diag(), lambda d: d.values.get("watchdog") == "stale", 2.0, "watchdog stale",
                           after=t_stop)
        peer.spin(max(0.0, stopped - (time.monotonic() - t_stop)))
        d_stopped = peer.wait_next_diag(ctrl_diag())
    finally:
        t_cont, t_cont_wall = time.monotonic(), time.time()
        signal_proc(sim, signal.SIGCONT)
    return t_stop, t_stop_wall, t_cont, t_cont_wall, d, d_stopped


def _start_moving(spawn, rust_bin, local_bus, name):
    ctrl = _ctrl(spawn, rust_bin)
    sim = _sim(spawn, rust_bin)
    peer, guard = _peer(local_bus, name, states=True)
    wait_running(peer)
    pub = traj_pub(peer)
    d_before = peer.wait_next_diag(ctrl_diag())
    pub.publish(peer.bus.make(JT, **trajectory(JOINTS, TARGET)))
    peer.spin(0.15)                       # mid-move
    return ctrl, sim, peer, guard, pub, d_before


def test_sim_sigstop_goes_stale_and_recovers(spawn, rust_bin, local_bus):
    ctrl, sim, peer, guard, pub, d_before = _start_moving(spawn, rust_bin, local_bus, "faults_sigstop")
    state_timeout = d_before.num("state_timeout_s")
    stopped = dur(1.0, 5.0)
    q_stop = peer.positions()
    t_stop, t_stop_wall, t_cont, t_cont_wall, d, d_stopped = _sigstop_sim(peer, sim, stopped)
    detect = d.stamp - t_stop_wall
    cmds = [a for a, _ in guard.since(t_stop)]
    stopped_cmds = [a for a in cmds if a < t_cont]
    last_cmd = (max(stopped_cmds) - t_stop) if stopped_cmds else 0.0
    late = [a for a in stopped_cmds if a > d.t + 0.1]
    peer.wait(lambda: guard.since(t_cont), 5.0, "commands after SIGCONT")
    first = min(a for a, _ in guard.since(t_cont)) - t_cont
    d_ok = peer.wait_diag(ctrl_diag(), lambda d: d.values.get("watchdog") == "ok", 3.0, "watchdog ok again",
                          after=t_cont)
    peer.wait_diag(sim_diag(), lambda d: d.values.get("watchdog") == "ok", 3.0, "sim commanded again",
                   after=t_cont)
    # it holds where the arm is when states return: the reference stops changing and the
    # arm settles on it
    t_hold = time.monotonic()
    peer.spin(0.3)
    ref = reference(peer.last("cs"))
    wait_cs_settled(peer, ref, 10.0, t_after=t_hold)
    ref2 = reference(peer.last("cs"))
    burst = sum(1 for _, m in peer.rec["js"] if t_cont_wall <= stamp_s(m.header.stamp) < t_cont_wall + 0.05)
    jump = [abs(a - b) for a, b in zip(ref, q_stop)]
    figures("sim SIGSTOP", stopped_s=stopped, state_timeout_s=state_timeout, detection_ms=1000 * detect,
            last_command_after_ms=1000 * last_cmd, recovery_first_command_ms=1000 * first,
            recovery_watchdog_ok_ms=1000 * (d_ok.stamp - t_cont_wall),
            stale_events=f"{d_before.values['stale_events']}->{d_ok.values['stale_events']}",
            resume_events=f"{d_before.values['resume_events']}->{d_ok.values['resume_events']}",
            sim_states_stamped_in_first_50ms=burst,
            held_position_minus_position_at_stop=[f"{x:.3f}" for x in jump])
    assert detect <= state_timeout + DIAG + SLACK, f"stale reported {detect:.3f} s after SIGSTOP"
    assert last_cmd <= state_timeout + SLACK, f"commands went on {last_cmd:.3f} s after SIGSTOP"
    assert not late, f"{len(late)} commands after watchdog=stale was seen"
    assert d_stopped.values["watchdog"] == "stale"
    # (the publisher thread may count a command computed before the stale cycle just after the
    # stale status went out: compare from the next status on)
    d_next = peer.diag_at(ctrl_diag(), d.stamp + 0.01, before=False)
    assert d_stopped.num("commands_sent") == d_next.num("commands_sent"), "commands_sent counting while stale"
    assert d_ok.num("resume_events") == d_before.num("resume_events") + 1, d_ok.values
    assert d_ok.num("stale_events") == d_before.num("stale_events") + 1, d_ok.values
    assert first <= 1.0, f"first command {first:.3f} s after SIGCONT"
    assert all(abs(a - b) < 1e-9 for a, b in zip(ref, ref2)), f"the held reference moved: {ref} -> {ref2}"
    # and a new setpoint is followed again
    pub.publish(peer.bus.make(JT, **trajectory(JOINTS, TARGET)))
    wait_cs_settled(peer, TARGET, 10.0)
    final_checks(peer, guard)
    assert_alive(ctrl, sim)


SIM_CATCH_UP_DEFECT = (
    "defect: src/node/sim.rs run_loop (wall-clock branch): after a stall (SIGSTOP/SIGCONT, or any scheduling "
    "gap) the loop does not skip missed periods (`sleep_until_ns(next); next += period_ns;`) and integrates "
    "the whole stalled interval back-to-back (~1000 steps within ~10 ms of wall time after a 1 s stop), and "
    "the command watchdog judges freshness by the wall clock (`now - c.recv_ns <= timeout_ns`) while the "
    "commands queued in the DDS reader during the stall are delivered after SIGCONT with recv_ns = now: so "
    "the catch-up applies a command the controller sent before the stall, open loop, for up to the whole "
    "stalled interval of plant time instead of braking (seen: the arm thrown by ~0.35 rad / 0.3 m; d2 onto "
    "its end stop); with the controller dead during the stall the sim still applies the last pre-stall "
    "command for command_timeout of wall time after SIGCONT (465-1209 states) and reports watchdog ok. Fix: judge a command's age in plant time (the command's header.stamp is the stamp of "
    "the state it answers: stale when the plant's current time - stamp > command_timeout), and on a late "
    "wake-up either skip the missed periods (count them, as the controller's loop does) or integrate them "
    "with the timeout action once command_timeout of plant time has passed since the last command")


def test_sim_after_sigcont_applies_no_stale_command(spawn, rust_bin, local_bus, domain_id):
    """The sim is stopped mid-move; the controller (stale after state_timeout) is then killed,
    so no fresh command can exist when the sim continues: it must brake at once, not apply
    the commands that were queued for it during the stall."""
    ctrl, sim, peer, guard, pub, d_before = _start_moving(spawn, rust_bin, local_bus, "faults_catchup")
    with param_client("/rpp_sim", domain_id) as pc:
        command_timeout = pc.get_parameters(["command_timeout"])[0]
    try:
        signal_proc(sim, signal.SIGSTOP)
        t_stop = time.monotonic()
        peer.wait_diag(ctrl_diag(), lambda d: d.values.get("watchdog") == "stale", 2.0, "watchdog stale",
                       after=t_stop)
        peer.spin(0.1)
        ctrl.popen.send_signal(signal.SIGKILL)
        ctrl.popen.wait(5)
        peer.spin(0.4)
    finally:
        t_cont_wall = time.time()
        signal_proc(sim, signal.SIGCONT)
    peer.spin(1.0)
    sent = {e: st for st, e in guard.efforts}
    after = [(stamp_s(m.header.stamp), tuple(ordered(m.name, m.effort)))
             for _, m in peer.rec["js"] if stamp_s(m.header.stamp) >= t_cont_wall + 0.03]
    applied = [(st - t_cont_wall, e) for st, e in after if e in sent]
    wd = [(round(d.stamp - t_cont_wall, 3), d.values["watchdog"]) for d in peer.diags
          if d.name == sim_diag() and d.stamp >= t_cont_wall]
    figures("sim after SIGCONT, controller dead", states_applying_a_controller_command=len(applied),
            applied_until_ms=1000 * max(t for t, _ in applied) if applied else None,
            sim_watchdog_after_sigcont=wd[:6])
    assert not applied, (f"{len(applied)} states from 30 ms after SIGCONT on applied a command sent before "
                         f"the stall (no controller alive; command_timeout {command_timeout} s), up to "
                         f"{max(t for t, _ in applied):.3f} s after SIGCONT")
    assert wd and all(w != "ok" for _, w in wd), f"sim watchdog after SIGCONT: {wd[:6]}"
    assert_alive(sim)


# ----------------------------------------------------------------------------------------
# the sim at a wrong rate

@pytest.mark.parametrize("rate", [100.0, 1000.0, 5000.0])
def test_sim_wrong_rate_keeps_control(spawn, rust_bin, local_bus, rate):
    ctrl = _ctrl(spawn, rust_bin, diagnostics_period=0.1, state_timeout=0.5)
    sim = _sim(spawn, rust_bin, rate_hz=rate, diagnostics_period=0.1)
    peer, guard = _peer(local_bus, f"faults_rate_{int(rate)}")
    wait_running(peer)
    pub = traj_pub(peer)
    d0 = peer.wait_next_diag(ctrl_diag())
    s0 = peer.wait_next_diag(sim_diag())
    t0, t0_wall = time.monotonic(), time.time()
    pub.publish(peer.bus.make(JT, **trajectory(JOINTS, TARGET)))
    wait_cs_settled(peer, TARGET, 15.0, t_after=t0)
    peer.spin(1.0)
    samples = sorted((stamp_s(m.header.stamp), feedback(m)) for a, m in peer.rec["cs"] if a >= t0)
    st = settle_time(samples, TARGET, t0_wall, TOL)
    st_1mm = settle_time(samples, TARGET, t0_wall, 1e-3)
    over = [max(0.0, (q[1] - TARGET[1]) / (TARGET[1] - INITIAL[1])) for _, q in samples]
    d1 = peer.wait_next_diag(ctrl_diag())
    s1 = peer.wait_next_diag(sim_diag())
    pct, missed, cycles = missed_pct(d0, d1)
    stamps = sorted({s for _, s in guard.since(t0)})
    state_rate = len(stamps) / max(1e-9, (stamps[-1] - stamps[0]) * 1e-9) if len(stamps) > 1 else 0.0
    final = feedback(peer.last("cs"))
    figures(f"sim rate {rate:g} Hz", settle_2mm_s=st, settle_1mm_s=st_1mm,
            overshoot_d2_pct=100 * max(over), final_error=[f"{a - b:+.1e}" for a, b in zip(final, TARGET)],
            iae=[d1.values.get(f"iae_{j}") for j in JOINTS], distinct_states_commanded_per_s=state_rate,
            commands_per_state=(d1.num("commands_sent") - d0.num("commands_sent")) / max(1, len(stamps)),
            sim_rtf=s1.values.get("real_time_factor"), missed_pct=pct,
            sim_steps_per_s=(s1.num("steps") - s0.num("steps")) / max(1e-9, s1.stamp - s0.stamp))
    assert st is not None, "did not settle"
    assert d1.values["watchdog"] == "ok" and d1.num("stale_events") == d0.num("stale_events"), d1.values
    final_checks(peer, guard)
    assert_alive(ctrl, sim)


# ----------------------------------------------------------------------------------------
# stamps: duplicated, older, late, forward jumps (a rogue plant, no sim)

class RoguePlant:
    """Publishes joint states at a fixed period with stamps the test chooses."""

    def __init__(self, peer, period_s=0.005):
        self.peer = peer
        self.pub = peer.bus.publisher("joint_states", JS, reliable=True, depth=100)
        assert peer.bus.wait_for_matched(self.pub, 10.0), "controller's joint_states subscription not matched"
        peer.spin(0.3)
        self.period = period_s
        self.next = time.monotonic()
        self.sent = []                     # (stamp_ns, kind, monotonic send time)
        self.q = list(INITIAL)

    def tick(self):
        """Wait for the next period (spinning the peer meanwhile)."""
        self.next += self.period
        while True:
            left = self.next - time.monotonic()
            if left <= 0:
                break
            self.peer.bus.spin_once(0.0)
            time.sleep(min(0.001, max(0.0, self.next - time.monotonic())))

    def send(self, stamp, kind="normal"):
        self.pub.publish(joint_state(self.peer.bus, stamp, JOINTS, self.q, [0.0, 0.0, 0.0]))
        self.sent.append((int(stamp), kind, time.monotonic()))


def _accepted_candidates(sent):
    """Stamps the controller may accept: those newer than every stamp sent before them."""
    out, top = set(), None
    for s, _, _ in sent:
        if top is None or s > top:
            out.add(s)
            top = s
    return out


def _check_command_stamps(guard, sent, t_from):
    cands = _accepted_candidates(sent)
    rejected = {s for s, k, _ in sent if k in ("older", "duplicate")}
    seq = [s for a, s in guard.since(t_from)]
    foreign = [s for s in seq if s not in cands]
    back = [(i, a, b) for i, (a, b) in enumerate(zip(seq, seq[1:])) if b < a]
    from_older = [s for s in seq if s in rejected and s not in cands]
    assert seq, "no commands"
    assert not foreign, f"{len(foreign)} commands carry a stamp of no accepted state, e.g. {foreign[:3]}"
    assert not back, f"command stamps went backwards {len(back)} times, first {back[0]}"
    assert not from_older, f"commands answered older states: {from_older[:3]}"
    return seq


def test_rogue_plant_stamps_duplicated_older_late_jumps(spawn, rust_bin, local_bus):
    ctrl = _ctrl(spawn, rust_bin)
    peer, guard = _peer(local_bus, "faults_stamps", cs=False)
    rogue = RoguePlant(peer)
    base = time.time_ns()
    k = 0

    def fwd():
        nonlocal k
        k += 1
        return base + k * 5 * MS

    # A: normal
    for _ in range(100):
        rogue.send(fwd())
        rogue.tick()
    d0 = peer.wait_diag(ctrl_diag(), lambda d: d.values.get("watchdog") == "ok", 3.0, "watchdog ok")
    t_a = time.monotonic()
    # B: duplicates (each state twice)
    n_dup = 40
    for _ in range(n_dup):
        s = fwd()
        rogue.send(s)
        rogue.send(s, "duplicate")
        rogue.tick()
    # C: out of order: after each state one 50 ms older (a unique stamp: +1 us)
    n_old = 40
    for _ in range(n_old):
        s = fwd()
        rogue.send(s)
        rogue.send(s - 50 * MS + 1000, "older")
        rogue.tick()
    # D: late: nothing for 2 x state_timeout, then the states of the gap as a burst
    state_timeout = d0.num("state_timeout_s")
    gap = 2 * state_timeout
    t_gap, t_gap_wall = time.monotonic(), time.time()
    last_before_gap = rogue.sent[-1][2]
    peer.spin(gap)
    n_late = int(gap / rogue.period)
    t_burst = time.monotonic()
    for _ in range(n_late):
        rogue.send(fwd(), "late")
    rogue.next = time.monotonic()
    for _ in range(50):
        rogue.send(fwd())
        rogue.tick()
    # E: a forward jump of 2 s, then on from there
    k += 400
    jump = fwd()
    rogue.send(jump, "jump")
    rogue.tick()
    for _ in range(60):
        rogue.send(fwd())
        rogue.tick()
    t_end_wall = time.time()
    last = rogue.sent[-1][0]
    try:
        peer.wait(lambda: guard.stamps and guard.stamps[-1][1] >= last, 3.0, "the command answering the last state")
    except AssertionError as e:
        kinds = {s: kd for s, kd, _ in rogue.sent}
        tail = [(kinds.get(s), (s - base) / 1e6) for s in sorted({s for _, s in guard.since(t_a)})[-10:]]
        raise AssertionError(f"{e}; last commanded stamps (kind, ms from start) {tail}, jump at "
                             f"{(jump - base) / 1e6} ms, last sent {(last - base) / 1e6} ms") from None
    peer.spin(0.3)
    d1 = peer.wait_diag(ctrl_diag(), lambda d: d.stamp > time.time() - 0.05, 3.0, "a fresh status")
    # the last status published while the rogue still sent (it stops at t_end: stale after that)
    d_end = peer.diag_at(ctrl_diag(), t_end_wall)

    seq = _check_command_stamps(guard, rogue.sent, t_a)
    stale_d = [d for d in peer.diags if d.name == ctrl_diag() and d.values.get("watchdog") == "stale"
               and d.t >= t_gap]
    resumed = [a for a, s in guard.since(t_burst)]
    older = d1.num("older_states_discarded") - d0.num("older_states_discarded")
    rej = d1.num("rejected_inputs") - d0.num("rejected_inputs")
    late_stamps = {s for s, kd, _ in rogue.sent if kd == "late"}
    figures("rogue plant stamps", duplicates_sent=n_dup, older_sent=n_old,
            older_states_discarded=older, rejected_inputs=rej,
            last_rejection=d1.values.get("last_rejection", "")[:90],
            gap_s=gap, stale_detected_ms=(1000 * (stale_d[0].stamp - t_gap_wall)) if stale_d else None,
            last_state_to_gap_ms=1000 * (t_gap - last_before_gap),
            recovery_after_burst_ms=(1000 * (min(resumed) - t_burst)) if resumed else None,
            late_states_commanded=len(late_stamps & set(seq)), late_sent=n_late,
            jump_commanded=jump in set(seq), commands_checked=len(seq),
            stale_events=d_end.num("stale_events") - d0.num("stale_events"),
            resume_events=d_end.num("resume_events") - d0.num("resume_events"))
    assert older == n_dup + n_old, f"older_states_discarded +{older}, sent {n_dup} duplicates + {n_old} older"
    assert rej == n_dup + n_old, f"rejected_inputs +{rej}"
    assert "not newer than the last accepted" in d1.values.get("last_rejection", ""), d1.values
    assert stale_d, "the gap was not reported stale"
    assert stale_d[0].stamp - t_gap_wall <= state_timeout + DIAG + SLACK
    assert d_end.num("stale_events") - d0.num("stale_events") == 1, d_end.values
    assert d_end.num("resume_events") - d0.num("resume_events") == 1, d_end.values
    assert d_end.values["watchdog"] == "ok", d_end.values
    assert resumed and min(resumed) - t_burst < 0.5, "no commands after the late burst"
    assert jump in set(seq), "the forward jump was not accepted"
    post = [s for a, s in guard.stamps if s > jump]
    assert post, "states after the jump were not accepted"
    assert max(seq) >= rogue.sent[-3][0], f"did not follow the last states: {max(seq)} vs {rogue.sent[-1][0]}"
    final_checks(peer, guard, sim=False)
    assert_alive(ctrl)


def test_future_stamp_glitch_blocks_until_passed(spawn, rust_bin, local_bus):
    """One state stamped 1 s in the future among good ones: accepted (it is newer); the good
    ones after it are older and refused, so the controller goes stale until the plant clock
    passes the glitch, then resumes by itself. Measured, with the stamp rule checked."""
    ctrl = _ctrl(spawn, rust_bin)
    peer, guard = _peer(local_bus, "faults_glitch", cs=False)
    rogue = RoguePlant(peer)
    base = time.time_ns()
    glitch_s = 1.0
    for i in range(100):
        rogue.send(base + i * 5 * MS)
        rogue.tick()
    d0 = peer.wait_diag(ctrl_diag(), lambda d: d.values.get("watchdog") == "ok", 3.0, "watchdog ok")
    t_a = time.monotonic()
    g = base + 100 * 5 * MS + int(glitch_s * 1e9)
    rogue.send(g, "jump")
    rogue.tick()
    t_glitch, t_glitch_wall = time.monotonic(), time.time()
    n = int((glitch_s + 0.8) / rogue.period)
    for i in range(101, 101 + n):
        rogue.send(base + i * 5 * MS)
        rogue.tick()
    peer.spin(0.2)
    d1 = peer.wait_diag(ctrl_diag(), lambda d: d.stamp > time.time() - 0.05, 3.0, "a fresh status")
    seq = _check_command_stamps(guard, rogue.sent, t_a)
    after = [(a, s) for a, s in guard.since(t_glitch) if s > g]
    stale = [d for d in peer.diags if d.name == ctrl_diag() and d.t >= t_glitch and d.values["watchdog"] == "stale"]
    blocked = (after[0][0] - t_glitch) if after else None
    figures("future stamp glitch", glitch_s=glitch_s, stale_after_ms=(1000 * (stale[0].stamp - t_glitch_wall))
            if stale else None, commands_again_after_s=blocked,
            refused_as_older=d1.num("older_states_discarded") - d0.num("older_states_discarded"))
    assert g in set(seq)
    assert stale, "not reported stale while the good states were refused"
    assert after, "did not resume after the plant clock passed the glitch"
    assert glitch_s - 0.1 <= blocked <= glitch_s + 0.5, f"commands again {blocked:.3f} s after the glitch"
    final_checks(peer, guard, sim=False)
    assert_alive(ctrl)


# ----------------------------------------------------------------------------------------
# the sim restarts in simulated time

SIM_TIME_RESTART_DEFECT = (
    "defect: src/node/controller.rs joint_states handler (`if !repeat_ok && last_stamp.is_some_and(|l| "
    "s.stamp_ns <= l)`) and src/node/loop_core.rs LoopCore::cycle (`s.stamp_ns <= last.stamp_ns`) keep the "
    "last accepted stamp for ever: a sim restarted with use_sim_time (plant stamps from 0 again) is refused "
    "as 'not newer than the last accepted' on every state, the lockstep sim retries for ever and the loop is "
    "dead; meanwhile the watchdog says ok (in sim time LoopCore never goes stale: `fresh = self.sim_time || "
    "...`). Fix: treat a backwards jump as a time reset when no state was accepted for state_timeout of wall "
    "time (or when /clock jumps back), re-seed last_stamp and LoopCore's state, count it (time_resets) and "
    "report stale in sim time when no state was accepted for state_timeout of wall time")


def test_sim_restart_in_sim_time_is_answered(spawn, rust_bin, local_bus):
    ctrl = _ctrl(spawn, rust_bin, use_sim_time=True)
    sim = _sim(spawn, rust_bin, use_sim_time=True)
    peer, guard = _peer(local_bus, "faults_simtime_restart", cs=False)
    peer.wait(lambda: guard.count > 500, 15.0, "lockstep commands")
    sim.popen.send_signal(signal.SIGKILL)
    sim.popen.wait(5)
    n = guard.count
    t = time.monotonic()
    sim2 = _sim(spawn, rust_bin, name="rpp_sim_2", use_sim_time=True)
    try:
        peer.wait(lambda: guard.count > n + 500, 8.0, "the restarted sim to be answered")
    finally:
        d = peer.wait_next_diag(ctrl_diag())
        figures("sim restart in sim time", commands_after_restart=guard.count - n,
                seconds=time.monotonic() - t, watchdog=d.values["watchdog"],
                last_rejection=d.values.get("last_rejection", "")[:100])
    assert_alive(ctrl, sim2)


# ----------------------------------------------------------------------------------------
# hostile bytes

def _settled_pair(spawn, rust_bin, local_bus, name, env=None):
    ctrl = _ctrl(spawn, rust_bin, env=env, diagnostics_period=0.1, state_timeout=0.5)
    sim = _sim(spawn, rust_bin, diagnostics_period=0.1)
    peer, guard = _peer(local_bus, name)
    wait_running(peer)
    pub = traj_pub(peer)
    pub.publish(peer.bus.make(JT, **trajectory(JOINTS, TARGET)))
    wait_cs_settled(peer, TARGET, 15.0)
    return ctrl, sim, peer, guard, pub


def _still_controlling(peer, d0, what):
    peer.spin(0.5)
    d1 = peer.wait_next_diag(ctrl_diag())
    s1 = peer.wait_next_diag(sim_diag())
    cs = peer.last("cs")
    fb, ref = feedback(cs), reference(cs)
    assert d1.values["watchdog"] == "ok" and s1.values["watchdog"] == "ok", (d1.values, s1.values)
    assert d1.num("commands_sent") > d0.num("commands_sent") + 100, "commands stopped"
    assert all(abs(a - b) < TOL for a, b in zip(fb, TARGET)), f"{what}: the arm left the setpoint: {fb}"
    assert all(abs(a - b) < 1e-12 for a, b in zip(ref, TARGET)), f"{what}: the reference changed: {ref}"
    return d1, s1


def test_malformed_cdr_bytes_refused(spawn, rust_bin, local_bus, domain_id, ros_env):
    # INFO from the controller: an accepted setpoint is logged ("setpoint accepted")
    ctrl, sim, peer, guard, pub = _settled_pair(spawn, rust_bin, local_bus, "faults_cdr",
                                                env=with_env(ros_env, RUST_LOG=INFO_LOG))
    d0 = peer.wait_next_diag(ctrl_diag())
    s0 = peer.wait_next_diag(sim_diag())
    rng = random.Random(5)
    n_rand = int(dur(20, 500))
    bus = peer.bus
    valid_state = joint_state(bus, time.time_ns(), JOINTS, TARGET, [0.0] * 3, [1.0] * 3)
    valid_cmd = joint_state(bus, time.time_ns(), JOINTS, effort=[0.5, 30.0, 20.0])
    valid_traj = bus.make(JT, **trajectory(JOINTS, TARGET))
    cases = {
        "rt/joint_states": ("sensor_msgs/msg/JointState", hostile_payloads("JointState", valid_state, rng, n_rand)),
        "rt/rpp_controller/joint_trajectory": ("trajectory_msgs/msg/JointTrajectory",
                                               [p for p in hostile_payloads("JointTrajectory", valid_traj, rng, n_rand)
                                                if "flipped" not in p[0]]),
        # (flipped bytes of a valid command can decode into a plausible command the sim
        # would apply: not malformed, left out)
        "rt/joint_commands": ("sensor_msgs/msg/JointState",
                              [p for p in hostile_payloads("JointState", valid_cmd, rng, n_rand)
                               if "flipped" not in p[0]]),
    }
    sent = {}
    t_start = time.monotonic()
    for topic, (ros_type, payloads) in cases.items():
        w = RawWriter(domain_id, topic, ros_type)
        try:
            assert w.wait_matched(10.0), f"raw writer on {topic} not matched by the node"
            time.sleep(0.3)
            for label, data in payloads:
                w.write(data)
                bus.spin_once(0.0)
                time.sleep(0.004)
            sent[topic] = len(payloads)
        finally:
            time.sleep(0.2)
            w.close()
    n_ctrl = sent["rt/joint_states"] + sent["rt/rpp_controller/joint_trajectory"]
    n_sim = sent["rt/joint_commands"]

    def undecodable():
        return sim.stderr().count("joint_commands: undecodable message")
    try:
        peer.wait_diag(ctrl_diag(), lambda d: d.num("rejected_inputs") >= d0.num("rejected_inputs") + n_ctrl,
                       3.0, f"rejected_inputs + {n_ctrl}", after=t_start)
        # the sim counts undecodable commands in rejected_inputs too (and logs them)
        peer.wait(lambda: (peer.diag_last(sim_diag()).num("rejected_inputs")
                           - s0.num("rejected_inputs")) >= n_sim, 3.0,
                  f"the sim to refuse {n_sim} commands")
    except AssertionError as e:
        # the nodes' readers keep the newest 10 samples (KeepLast 10): a stall of the node on
        # this shared machine can drop some before they are read; checked below
        print(f"[cdr] not every payload was counted: {str(e)[:160]}")
    finally:
        d1, s1 = _still_controlling(peer, d0, "malformed CDR")
        rej = d1.num("rejected_inputs") - d0.num("rejected_inputs")
        sim_rej = s1.num("rejected_inputs") - s0.num("rejected_inputs")
        err = ctrl.stderr()
        kinds = sorted({re.sub(r"\d+", "N", m)[:80] for m in re.findall(r"refused: (.*)", err)})
        pct, missed, cycles = missed_pct(d0, d1)
        figures("malformed CDR", sent=sent, controller_rejected=rej, sim_undecodable=undecodable(),
                setpoints_taken=err.count("setpoint accepted") - 1,
                sim_rejected=sim_rej, missed_pct=pct, controller_refusal_kinds=kinds[:8],
                last_rejection=d1.values.get("last_rejection", "")[:120])
    accepted = err.count("setpoint accepted") + err.count("empty setpoint: holding")
    assert accepted == 1, f"{accepted - 1} malformed setpoints were taken (1 is the test's own)"
    assert 0.9 * n_ctrl <= rej <= n_ctrl, f"controller refused {rej} of {n_ctrl} malformed messages"
    assert 0.9 * n_sim <= sim_rej <= n_sim, f"sim counted {sim_rej} of {n_sim} malformed commands as rejected_inputs"
    assert 1 <= undecodable() <= sim_rej, f"sim logged {undecodable()} undecodable of {sim_rej} rejected"
    assert "undecodable message" in err
    final_checks(peer, guard)
    assert_alive(ctrl, sim)


def _names(n, prefix="j"):
    return [f"{prefix}{i}" for i in range(n)]


def test_huge_empty_mismatched_arrays_refused(spawn, rust_bin, local_bus):
    ctrl, sim, peer, guard, pub = _settled_pair(spawn, rust_bin, local_bus, "faults_arrays")
    bus = peer.bus
    rogue_js = bus.publisher("joint_states", JS, reliable=True, depth=10)
    rogue_cmd = bus.publisher("joint_commands", JS, reliable=True, depth=10)
    assert bus.wait_for_matched(rogue_js, 5.0) and bus.wait_for_matched(rogue_cmd, 5.0)
    peer.spin(0.3)
    d0 = peer.wait_next_diag(ctrl_diag())
    s0 = peer.wait_next_diag(sim_diag())
    big = 100_000
    n_points = int(dur(20_000, 100_000))   # building 100 000 points takes Python ~8 s
    future = time.time_ns() + 10 * 1_000_000_000      # newer than the sim's: refused for content only
    z3 = [0.0, 0.0, 0.0]
    state_cases = [
        (f"{big} unknown names, {big} positions/velocities",
         dict(names=_names(big), position=[0.5] * big, velocity=[0.0] * big), r"joint `theta1` missing"),
        (f"{big} names, 3 positions", dict(names=JOINTS + _names(big - 3), position=TARGET, velocity=z3),
         r"position has 3 values for 100000 names"),
        ("all arrays empty", dict(names=[], position=[], velocity=[]), r"joint `theta1` missing"),
        ("velocity has 2 values", dict(names=JOINTS, position=TARGET, velocity=[0.0, 0.0]),
         r"velocity has 2 values for 3 names"),
        ("no velocities", dict(names=JOINTS, position=TARGET, velocity=[]), r"velocity has 0 values"),
        ("unknown name elbow", dict(names=["theta1", "d2", "elbow"], position=TARGET, velocity=z3),
         r"joint `d3` missing"),
        ("theta1 twice", dict(names=JOINTS + ["theta1"], position=TARGET + [0.0], velocity=z3 + [0.0]),
         r"`theta1` named more than once"),
    ]
    traj_cases = [
        (f"{big} unknown joint names", trajectory(_names(big), [0.5] * big), r"unknown joint"),
        (f"{n_points} points", {**trajectory(JOINTS, TARGET), "points": [
            {"positions": TARGET, "time_from_start": {"sec": i + 1, "nanosec": 0}} for i in range(n_points)]},
         rf"{n_points} points, at most"),
        ("empty joint_names and points", {**trajectory([], []), "points": []}, r"joint_names is empty"),
        ("empty positions", trajectory(JOINTS, []), r"positions has 0 values for 3 joint_names"),
        ("velocities has 2 values", trajectory(JOINTS, TARGET, velocities=[0.0, 0.0]), r"velocities has 2 values"),
        ("unknown joint", trajectory(["theta1", "d2", "wrist"], TARGET), r"unknown joint `wrist`"),
    ]
    cmd_cases = [
        (f"{big} names, 3 efforts", dict(names=_names(big), effort=[0.0] * 3), r"effort has 3 values for 100000"),
        (f"{big} unknown names and efforts", dict(names=_names(big), effort=[0.0] * big), r"joint `theta1` missing"),
        ("empty", dict(names=[], effort=[]), r"joint `theta1` missing"),
        ("effort has 2 values", dict(names=JOINTS, effort=[0.0, 0.0]), r"effort has 2 values for 3 names"),
        ("unknown name", dict(names=["theta1", "d2", "elbow"], effort=z3), r"joint `d3` missing"),
    ]
    rows = []
    count = d0.num("rejected_inputs")
    for what, f, pattern in state_cases:
        future += 1_000_000
        msg = joint_state(bus, future, f["names"], f["position"], f["velocity"])
        t_send = time.monotonic()
        rogue_js.publish(msg)
        rx = re.compile(pattern)
        d = peer.wait_diag(ctrl_diag(), lambda d: d.num("rejected_inputs") > count, 10.0,
                           f"joint_states '{what}' refused", after=t_send)
        assert d.num("rejected_inputs") == count + 1, (what, d.values["rejected_inputs"], count)
        lr = d.values.get("last_rejection", "")
        assert rx.search(lr), f"{what}: last_rejection {lr[:200]!r} !~ /{pattern}/"
        rows.append((f"joint_states: {what}", d.t - t_send, len(lr)))
        count = d.num("rejected_inputs")
    for what, f, pattern in traj_cases:
        msg = bus.make(JT, **f)
        t_send = time.monotonic()
        pub.publish(msg)
        rx = re.compile(pattern)
        d = peer.wait_diag(ctrl_diag(), lambda d: d.num("rejected_inputs") > count, 20.0,
                           f"setpoint '{what}' refused", after=t_send)
        assert d.num("rejected_inputs") == count + 1, (what, d.values["rejected_inputs"], count)
        lr = d.values.get("last_rejection", "")
        assert rx.search(lr), f"{what}: last_rejection {lr[:200]!r} !~ /{pattern}/"
        rows.append((f"setpoint: {what}", d.t - t_send, len(lr)))
        count = d.num("rejected_inputs")
    scount = s0.num("rejected_inputs")
    for what, f, pattern in cmd_cases:
        msg = joint_state(bus, time.time_ns(), f["names"], effort=f["effort"], frame_id=ROGUE)
        t_send = time.monotonic()
        rogue_cmd.publish(msg)
        rx = re.compile(pattern)
        d = peer.wait_diag(sim_diag(), lambda d: d.num("rejected_inputs") > scount, 10.0,
                           f"joint_commands '{what}' refused", after=t_send)
        lr = d.values.get("last_rejection", "")
        assert rx.search(lr), f"{what}: sim last_rejection {lr[:200]!r} !~ /{pattern}/"
        rows.append((f"joint_commands: {what}", d.t - t_send, len(lr)))
        scount = d.num("rejected_inputs")
    # an empty point list with valid names is a valid "stop and hold": the reference stays
    t_send = time.monotonic()
    pub.publish(bus.make(JT, **{**trajectory(JOINTS, TARGET), "points": []}))
    peer.spin(0.5)
    d1, s1 = _still_controlling(peer, d0, "bad arrays")
    assert d1.num("rejected_inputs") == count, "the hold was refused"
    print("\n[arrays] refused (time to the refusal in diagnostics, length of last_rejection):")
    for what, t, n in rows:
        print(f"    {what:>52}: {1000 * t:7.0f} ms, {n} chars")
    longest = max(rows, key=lambda r: r[2])
    pct, missed, cycles = missed_pct(d0, d1)
    figures("huge/empty/mismatched arrays", refused=len(rows), slowest_refusal_ms=1000 * max(r[1] for r in rows),
            longest_last_rejection_chars=longest[2], longest_case=longest[0], missed_pct=pct,
            ctrl_rss_kb=open(f"/proc/{ctrl.pid}/status").read().split("VmRSS:")[1].split()[0])
    final_checks(peer, guard)
    assert_alive(ctrl, sim)


REJECTION_SIZE_DEFECT = (
    "defect: a refusal's reason is unbounded. src/ros/setpoint.rs state_from_msg (`joint `{j}` missing "
    "(got: {})`, msg.name.join(\", \")) and src/node/sim.rs command_from_msg (same join) copy every name of "
    "the message into the reason; the controller logs it (warn!) and republishes it as /diagnostics "
    "last_rejection every diagnostics_period until another refusal replaces it (src/node/controller.rs "
    "Rejections, diagnostics()): one 100 000-name JointState (~0.8 MB) gives a ~0.8 MB log line and a "
    "~0.8 MB DiagnosticArray at every period. Fix: name at most a few of the received names (e.g. the first "
    "8 and '... (N more)') and cap the stored reason (e.g. 512 chars)")


def test_refusal_reason_is_bounded(spawn, rust_bin, local_bus):
    ctrl = _ctrl(spawn, rust_bin, diagnostics_period=0.1)
    peer, guard = _peer(local_bus, "faults_reason", cs=False)
    rogue = peer.bus.publisher("joint_states", JS, reliable=True, depth=10)
    assert peer.bus.wait_for_matched(rogue, 10.0)
    peer.spin(0.3)
    t = time.monotonic()
    n = 100_000
    rogue.publish(joint_state(peer.bus, time.time_ns(), _names(n), [0.0] * n, [0.0] * n))
    d = peer.wait_diag(ctrl_diag(), lambda d: d.num("rejected_inputs") >= 1, 10.0, "the refusal", after=t)
    lr = d.values.get("last_rejection", "")
    log_line = max((ln for ln in ctrl.stderr().splitlines() if "refused" in ln), key=len, default="")
    figures("refusal reason size", names=n, last_rejection_chars=len(lr), log_line_chars=len(log_line))
    assert_alive(ctrl)
    assert len(lr) <= 1000 and len(log_line) <= 2000, (len(lr), len(log_line))
