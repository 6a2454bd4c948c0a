#!/usr/bin/env python3
"""A real-rclpy lifecycle client for the ROS 2 suite (run with the Jazzy environment, never
imported by pytest itself): walks rpp_sim and rpp_controller, both started with
``-p lifecycle.autostart:=false``, through every transition and measures what the arm and
the bus do meanwhile.

    lifecycle_probe.py --gains GAINS_FILE [--rate 1000] [--timeout 20]

The reference is rclpy's own managed node (``rclpy.lifecycle.Node``, on rcl_lifecycle's state
machine): a node ``/rpp_lifecycle_reference`` in this process is queried with the same
clients, and our nodes' answers to ``get_available_states``, ``get_transition_graph`` and
``get_available_transitions`` (in each primary state) must equal its answers.

Steps (each bounded in time; one JSON object on stdout at the end, ``{"ok": true, ...}`` or
``{"ok": false, "error": ...}``):
 1. both nodes unconfigured; 1 s: zero joint_commands, zero joint_states;
 2. invalid transitions refused (activate, cleanup from unconfigured: success false, state
    kept); the transition graph and available states = the reference's;
 3. sim configure + activate; 1 s of joint_states; controller configure: inactive, 1 s
    zero commands, a setpoint on the topic is dropped (diagnostics count it);
 4. controller activate: a command every cycle at the loop rate (the loop's own counts in
    two ``/diagnostics`` samples 1 s apart; and >= 30 % of them received here over 1 s), the
    arm's position within 2 mm / 2 mrad of where it was at activation for 1.5 s (no jump);
 5. controller deactivate: the last command no later than one period (+ transport) after
    the reply, none in the next second;
 6. the gain file made invalid: controller cleanup, configure fails (state unconfigured);
    the file restored: configure succeeds;
 7. transition_event: two events per transition (primary → transitional → primary),
    in order, for every transition made;
 8. controller inactive_shutdown, sim active_shutdown: finalized (the processes exit: the
    test checks their exit code and last lines).
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import threading
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.lifecycle import Node as LifecycleNode
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from diagnostic_msgs.msg import DiagnosticArray
from lifecycle_msgs.msg import Transition, TransitionEvent
from lifecycle_msgs.srv import ChangeState, GetAvailableStates, GetAvailableTransitions, GetState
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
from builtin_interfaces.msg import Duration as DurationMsg

NODES = ("/rpp_controller", "/rpp_sim")


class Fail(Exception):
    pass


def check(cond, what):
    if not cond:
        raise Fail(what)


class Probe(Node):
    def __init__(self, timeout):
        super().__init__("rpp_lifecycle_probe")
        self.timeout = timeout
        self.lock = threading.Lock()
        self.commands = []          # (monotonic receive time)
        self.states = []            # (monotonic, positions)
        self.events = {n: [] for n in NODES}
        self.diag = {}
        self.diag_log = []          # (monotonic, the controller's status values)
        be = QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)
        self.create_subscription(JointState, "/joint_commands", self.on_command, be)
        self.create_subscription(JointState, "/joint_states", self.on_state, be)
        self.create_subscription(DiagnosticArray, "/diagnostics", self.on_diag, 10)
        for n in NODES:
            self.create_subscription(TransitionEvent, f"{n}/transition_event",
                                     lambda m, n=n: self.on_event(n, m), 10)
        self.traj_pub = self.create_publisher(JointTrajectory, "/rpp_controller/joint_trajectory", 10)
        self.clients_ = {}
        for n in NODES + ("/rpp_lifecycle_reference",):
            self.clients_[n] = {
                "change_state": self.create_client(ChangeState, f"{n}/change_state"),
                "get_state": self.create_client(GetState, f"{n}/get_state"),
                "get_available_states": self.create_client(GetAvailableStates, f"{n}/get_available_states"),
                "get_available_transitions": self.create_client(GetAvailableTransitions,
                                                                f"{n}/get_available_transitions"),
                "get_transition_graph": self.create_client(GetAvailableTransitions, f"{n}/get_transition_graph"),
            }

    def on_command(self, m):
        with self.lock:
            self.commands.append(time.monotonic())

    def on_state(self, m):
        with self.lock:
            self.states.append((time.monotonic(), list(m.position)))

    def on_event(self, n, m):
        with self.lock:
            self.events[n].append((m.start_state.id, m.transition.id, m.goal_state.id))

    def on_diag(self, m):
        for s in m.status:
            with self.lock:
                self.diag[s.name] = {kv.key: kv.value for kv in s.values}
                if s.name == "/rpp_controller: control loop":
                    self.diag_log.append((time.monotonic(), dict(self.diag[s.name])))

    def call(self, node, srv, request):
        c = self.clients_[node][srv]
        check(c.wait_for_service(timeout_sec=self.timeout), f"{node}/{srv}: service not found in {self.timeout} s")
        fut = c.call_async(request)
        deadline = time.monotonic() + self.timeout
        while not fut.done() and time.monotonic() < deadline:
            time.sleep(0.01)
        check(fut.done(), f"{node}/{srv}: no reply in {self.timeout} s")
        return fut.result()

    def state(self, node):
        return self.call(node, "get_state", GetState.Request()).current_state.id

    def change(self, node, tid, label=""):
        r = ChangeState.Request()
        r.transition = Transition(id=tid, label=label)
        t_sent = time.monotonic()
        ok = self.call(node, "change_state", r).success
        return ok, t_sent, time.monotonic()

    def described(self, node, srv):
        r = self.call(node, srv, GetAvailableTransitions.Request())
        return [(d.transition.id, d.transition.label, d.start_state.id, d.start_state.label,
                 d.goal_state.id, d.goal_state.label) for d in r.available_transitions]

    def available_states(self, node):
        return [(s.id, s.label) for s in self.call(node, "get_available_states",
                                                   GetAvailableStates.Request()).available_states]

    def count_commands(self, t0, t1):
        with self.lock:
            return sum(1 for t in self.commands if t0 <= t < t1)

    def states_between(self, t0, t1):
        with self.lock:
            return [p for t, p in self.states if t0 <= t < t1]


class Reference(LifecycleNode):
    def __init__(self):
        super().__init__("rpp_lifecycle_reference")


def expect_state(p, node, sid, what):
    got = p.state(node)
    check(got == sid, f"{what}: {node} in state {got}, expected {sid}")


def walk(p, ref, args, out):
    c, s = "/rpp_controller", "/rpp_sim"
    rf = "/rpp_lifecycle_reference"
    # 1. unconfigured, silent
    for n in NODES:
        expect_state(p, n, 1, "at start")
    t0 = time.monotonic()
    time.sleep(1.0)
    out["unconfigured_commands"] = p.count_commands(t0, time.monotonic())
    out["unconfigured_states"] = len(p.states_between(t0, time.monotonic()))
    check(out["unconfigured_commands"] == 0, f"{out['unconfigured_commands']} commands while unconfigured")
    check(out["unconfigured_states"] == 0, f"{out['unconfigured_states']} joint_states while unconfigured")
    # 2. the reference's graph and states; invalid transitions
    check(p.available_states(c) == p.available_states(rf),
          f"available states differ: {p.available_states(c)} vs reference {p.available_states(rf)}")
    check(p.described(c, "get_transition_graph") == p.described(rf, "get_transition_graph"),
          f"transition graphs differ:\n{p.described(c, 'get_transition_graph')}\nvs reference\n"
          f"{p.described(rf, 'get_transition_graph')}")
    check(p.described(c, "get_available_transitions") == p.described(rf, "get_available_transitions"),
          "available transitions (unconfigured) differ from the reference's")
    for tid, label in ((Transition.TRANSITION_ACTIVATE, ""), (Transition.TRANSITION_CLEANUP, ""),
                       (0, "deactivate"), (99, "")):
        ok, _, _ = p.change(c, tid, label)
        check(not ok, f"transition {tid} {label!r} from unconfigured was accepted")
        expect_state(p, c, 1, f"after the refused transition {tid} {label!r}")
    # 3. the sim up; the controller configured (inactive)
    check(p.change(s, Transition.TRANSITION_CONFIGURE)[0], "sim configure failed")
    check(p.change(s, Transition.TRANSITION_ACTIVATE)[0], "sim activate failed")
    time.sleep(1.0)
    check(len(p.states_between(time.monotonic() - 1.0, time.monotonic())) > 100, "no joint_states from the sim")
    check(p.change(c, 0, "configure")[0], "controller configure failed")      # by label, id 0
    ref.trigger_configure()
    expect_state(p, c, 2, "after configure")
    check(p.described(c, "get_available_transitions") == p.described(rf, "get_available_transitions"),
          f"available transitions (inactive) differ: {p.described(c, 'get_available_transitions')}")
    deadline = time.monotonic() + args.timeout
    while p.traj_pub.get_subscription_count() < 1 and time.monotonic() < deadline:
        time.sleep(0.05)
    check(p.traj_pub.get_subscription_count() >= 1, "the controller's joint_trajectory reader did not match")
    t0 = time.monotonic()
    pt = JointTrajectoryPoint(positions=[0.5, 0.3, 0.9], time_from_start=DurationMsg(sec=1))
    p.traj_pub.publish(JointTrajectory(joint_names=["theta1", "d2", "d3"], points=[pt]))
    time.sleep(1.0)
    out["inactive_commands"] = p.count_commands(t0, time.monotonic())
    check(out["inactive_commands"] == 0, f"{out['inactive_commands']} commands while inactive")
    # 4. activate: commands at the loop rate, no jump
    ok, _, t_act = p.change(c, Transition.TRANSITION_ACTIVATE)
    check(ok, "controller activate failed")
    ref.trigger_activate()
    check(p.described(c, "get_available_transitions") == p.described(rf, "get_available_transitions"),
          "available transitions (active) differ from the reference's")
    before = p.states_between(t_act - 0.3, t_act)
    check(before, "no joint_states before activation")
    q0 = before[-1]
    time.sleep(2.6)
    # the loop's own count (two /diagnostics samples, 1 s apart, both while active): a
    # command every cycle, at the loop rate; and the bus carried them (this Python peer
    # takes fewer than the 2 kHz of states + commands when the machine is busy)
    with p.lock:
        window = [(t, d) for t, d in p.diag_log if t > t_act + 0.1]
    check(len(window) >= 2, f"fewer than two /diagnostics samples while active ({len(window)})")
    (t0d, d0), (t1d, d1) = window[0], window[-1]
    cycles = int(d1["cycles"]) - int(d0["cycles"])
    sent = int(d1["commands_sent"]) - int(d0["commands_sent"])
    out["active_cycles_per_s"] = cycles / (t1d - t0d)
    out["active_commands_per_cycle"] = sent / max(cycles, 1)
    check(out["active_commands_per_cycle"] >= 0.95,
          f"{sent} commands for {cycles} cycles while active")
    check(out["active_cycles_per_s"] >= 0.8 * args.rate,
          f"{out['active_cycles_per_s']:.0f} cycles/s while active (rate {args.rate} Hz)")
    out["active_commands_per_s"] = p.count_commands(t_act + 0.5, t_act + 1.5)
    check(out["active_commands_per_s"] >= 0.3 * args.rate,
          f"{out['active_commands_per_s']} commands received in 1 s while active (rate {args.rate} Hz)")
    after = p.states_between(t_act, t_act + 1.5)
    jump = max(max(abs(a - b) for a, b in zip(q, q0)) for q in after)
    out["activation_jump"] = jump
    check(jump <= 2e-3, f"the arm moved {jump:.4g} (rad or m) after activation (> 2 mm / 2 mrad)")
    # 5. deactivate: no command after one period
    _, t_sent, t_reply = p.change(c, Transition.TRANSITION_DEACTIVATE)
    time.sleep(1.0)
    with p.lock:
        last = max((t for t in p.commands), default=0.0)
    out["last_command_after_reply_ms"] = (last - t_reply) * 1e3
    late = p.count_commands(t_reply + 0.02, time.monotonic())
    out["commands_after_deactivate"] = late
    check(late == 0, f"{late} commands more than 20 ms after deactivate's reply")
    expect_state(p, c, 2, "after deactivate")
    diag = {}
    deadline = time.monotonic() + 3
    while time.monotonic() < deadline:
        with p.lock:
            diag = dict(p.diag.get("/rpp_controller: control loop", {}))
        if diag.get("lifecycle") == "inactive":
            break
        time.sleep(0.1)
    out["diagnostics"] = {k: diag.get(k) for k in ("lifecycle", "trajectories_dropped_inactive", "inactive_cycles")}
    check(diag.get("lifecycle") == "inactive", f"diagnostics do not say inactive: {diag.get('lifecycle')}")
    check(int(diag.get("trajectories_dropped_inactive", "0")) >= 1, "the setpoint sent while inactive was not counted")
    # 6. a bad gain file: configure fails and stays unconfigured
    check(p.change(c, Transition.TRANSITION_CLEANUP)[0], "cleanup failed")
    expect_state(p, c, 1, "after cleanup")
    good = open(args.gains).read()
    with open(args.gains, "w") as f:
        f.write("gains: [this is: not a gain file\n")
    ok, _, _ = p.change(c, Transition.TRANSITION_CONFIGURE)
    check(not ok, "configure with a broken gain file succeeded")
    expect_state(p, c, 1, "after the failed configure")
    with open(args.gains, "w") as f:
        f.write(good)
    check(p.change(c, Transition.TRANSITION_CONFIGURE)[0], "configure with the restored gain file failed")
    # 7. the events, in order
    time.sleep(0.5)
    with p.lock:
        out["events"] = {n: list(v) for n, v in p.events.items()}
    want_c = [(1, 1, 10), (10, 10, 2), (2, 3, 13), (13, 30, 3), (3, 4, 14), (14, 40, 2), (2, 2, 11), (11, 20, 1),
              (1, 1, 10), (10, 11, 1), (1, 1, 10), (10, 10, 2)]
    check(out["events"][c] == want_c, f"controller transition events {out['events'][c]} != {want_c}")
    check(out["events"][s] == [(1, 1, 10), (10, 10, 2), (2, 3, 13), (13, 30, 3)],
          f"sim transition events {out['events'][s]}")
    # 8. shutdown
    check(p.change(c, 0, "shutdown")[0], "controller shutdown (by label) failed")
    check(p.change(s, Transition.TRANSITION_ACTIVE_SHUTDOWN)[0], "sim shutdown failed")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--gains", required=True)
    ap.add_argument("--rate", type=float, default=1000.0)
    ap.add_argument("--timeout", type=float, default=20.0)
    args = ap.parse_args()
    rclpy.init()
    p, ref = Probe(args.timeout), Reference()
    ex = SingleThreadedExecutor()
    ex.add_node(p)
    ex.add_node(ref)
    th = threading.Thread(target=ex.spin, daemon=True)
    th.start()
    out = {"ok": False}
    try:
        walk(p, ref, args, out)
        out["ok"] = True
    except Fail as e:
        out["error"] = str(e)
    finally:
        print(json.dumps(out), flush=True)
        sys.stderr.flush()
    # rclpy's executor thread is still spinning: leave without tearing it down (a
    # shutdown under a spinning SingleThreadedExecutor can abort the interpreter)
    os._exit(0 if out["ok"] else 1)


if __name__ == "__main__":
    main()
