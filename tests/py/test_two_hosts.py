"""Two hosts: rpp_controller and rpp_sim in two network namespaces joined by a veth pair.

The controller and the plant usually run on different computers. Here each runs in its own
network namespace (``ip netns``), the two joined by one veth pair (10.214.0.1 ↔ 10.214.0.2,
multicast routed over it), with ROS 2 default discovery (no LOCALHOST range): everything
between the two crosses that link. On the controller's side, ``rpp_record`` records the
project's topics and a third participant (``send_setpoint.py``, Cyclone DDS) sends the
setpoints. The run:

1. Table 4's step: the arm settles (joint_states as the controller's side received them);
2. the link is cut for 0.5 s (``ip link set … down``): the controller goes stale (no fresh
   state within ``state_timeout``), the sim brakes (no command within ``command_timeout``),
   both recover by themselves when the link returns;
3. with nftables dropping 1 %, then 10 % of the UDP packets entering each namespace, a step
   back to the start and another to Table 4's target: the loop keeps control (settles) and
   the recorder writes every message it received (dropped 0).

Figures (missed cycles, latency, settling per phase) are printed as ``[two-hosts] …`` lines
and kept in docs/faults.md. Skipped with the reason where namespaces or nftables are not
available (``nft`` is the Debian package nftables; tests/run_all.sh installs it when it can).
"""
from __future__ import annotations

import json
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from node_util import INITIAL, JOINTS, TARGET, TOL, ros_cmd
from rpp_testutil import netns_delete, netns_exec      # tests/pyutil (on sys.path through conftest)

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "analysis"))

CTL, PLANT = "10.214.0.1", "10.214.0.2"
CUT_S = 0.5
LOSS_PHASE_S = 6.0      # each loss phase: the step must settle (and stay) within it


class TwoHosts:
    """Namespaces ``<tag>_ctl`` (va, 10.214.0.1) and ``<tag>_plant`` (vb, 10.214.0.2)."""

    def __init__(self, tag: str):
        self.ctl, self.plant = f"{tag}_ctl", f"{tag}_plant"
        self.made = []

    def ip(self, ns: str, *args: str, check: bool = True) -> subprocess.CompletedProcess:
        r = subprocess.run(["ip", "-n", ns, *args], capture_output=True, text=True, timeout=20)
        if check and r.returncode != 0:
            raise RuntimeError(f"ip -n {ns} {' '.join(args)}: {r.stderr.strip()}")
        return r

    def create(self) -> None:
        for ns in (self.ctl, self.plant):
            r = subprocess.run(["ip", "netns", "add", ns], capture_output=True, text=True, timeout=20)
            if r.returncode != 0:
                raise PermissionError(f"`ip netns add` not permitted here: {r.stderr.strip()}")
            self.made.append(ns)
            self.ip(ns, "link", "set", "lo", "up")
        self.ip(self.ctl, "link", "add", "va", "type", "veth", "peer", "name", "vb", "netns", self.plant)
        for ns, dev, addr in ((self.ctl, "va", CTL), (self.plant, "vb", PLANT)):
            self.ip(ns, "addr", "add", f"{addr}/24", "dev", dev)
            self.ip(ns, "link", "set", dev, "up")
            self.ip(ns, "route", "add", "224.0.0.0/4", "dev", dev)

    def cut(self, seconds: float) -> None:
        """The link down for ``seconds`` (both ends), then up with its multicast route back."""
        self.ip(self.ctl, "link", "set", "va", "down")
        time.sleep(seconds)
        self.ip(self.ctl, "link", "set", "va", "up")
        for ns, dev in ((self.ctl, "va"), (self.plant, "vb")):
            self.ip(ns, "route", "replace", "224.0.0.0/4", "dev", dev)

    def nft(self, ns: str, script: str) -> None:
        r = subprocess.run(["ip", "netns", "exec", ns, "nft", "-f", "-"], input=script, capture_output=True,
                           text=True, timeout=20)
        if r.returncode != 0:
            raise RuntimeError(f"nft in {ns}: {r.stderr.strip()}\n{script}")

    def drop(self, percent: int) -> None:
        """Drop ``percent`` % of the UDP packets entering each namespace (0: no rule)."""
        for ns in (self.ctl, self.plant):
            rules = ("table inet rpp_loss\ndelete table inet rpp_loss\n"
                     "table inet rpp_loss {\n  chain input {\n    type filter hook input priority 0; policy accept;\n")
            if percent > 0:
                rules += f"    meta l4proto udp numgen random mod 100 < {percent} counter drop\n"
            rules += "  }\n}\n"
            self.nft(ns, rules)

    def dropped_packets(self) -> int:
        n = 0
        for ns in (self.ctl, self.plant):
            r = subprocess.run(["ip", "netns", "exec", ns, "nft", "-j", "list", "table", "inet", "rpp_loss"],
                               capture_output=True, text=True, timeout=20)
            for m in re.finditer(r'"packets":\s*(\d+)', r.stdout):
                n += int(m.group(1))
        return n

    def delete(self) -> None:
        for ns in self.made:
            netns_delete(ns)          # SIGKILL what still runs in it, then `ip netns delete`


@pytest.fixture
def hosts():
    if shutil.which("ip") is None:
        pytest.skip("`ip` (iproute2) not found")
    if shutil.which("nft") is None:
        pytest.skip("`nft` not found (Debian package nftables)")
    h = TwoHosts(f"rpp2h{os.getpid()}")
    try:
        h.create()
    except PermissionError as e:
        h.delete()
        pytest.skip(str(e))
    yield h
    h.delete()


def _env(ros_env):
    """Default discovery: no LOCALHOST range, Cyclone (the setpoint script) on its default interface."""
    env = dict(ros_env)
    for k in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_LOCALHOST_ONLY", "CYCLONEDDS_URI"):
        env.pop(k, None)
    env["RUST_LOG"] = "info,rustdds=error,ros2_client=error"
    return env


def _in(ns, cmd):
    return netns_exec(ns, cmd)


def _setpoint(env, ns, q):
    joints = ",".join(f"{n}={v!r}" for n, v in zip(JOINTS, q))
    r = subprocess.run(_in(ns, [sys.executable, REPO / "launch_scripts" / "send_setpoint.py", "--joints", joints,
                                "--topic", "--no-watch", "--timeout", "15", "--backend", "cyclonedds"]),
                       env=env, capture_output=True, text=True, timeout=40)
    assert r.returncode == 0, f"send_setpoint: rc {r.returncode}\n{r.stdout}\n{r.stderr}"
    return time.time()


def _settle_time(t, q, target, t0, tol=TOL):
    """Seconds from wall time t0 until every joint stays within tol of target (None: never)."""
    inside_since = None
    for ti, qi in zip(t, q):
        if ti < t0:
            continue
        if all(abs(a - b) <= tol for a, b in zip(qi, target)):
            inside_since = ti if inside_since is None else inside_since
        else:
            inside_since = None
    return None if inside_since is None else inside_since - t0


def test_two_hosts_settle_cut_and_loss(hosts, spawn, rust_bin, ros_env, tmp_path):
    env = _env(ros_env)
    bag = tmp_path / "bag"
    rec = spawn(_in(hosts.ctl, [rust_bin("rpp_record"), "-o", bag]), name="rpp_record", env=env)
    ctl = spawn(_in(hosts.ctl, ros_cmd(rust_bin("rpp_controller"), params={"diagnostics_period": 0.1})),
                name="rpp_controller", env=env)
    sim = spawn(_in(hosts.plant, ros_cmd(rust_bin("rpp_sim"), params={"diagnostics_period": 0.1})),
                name="rpp_sim", env=env)
    time.sleep(3.0)
    for p in (rec, ctl, sim):
        assert p.popen.poll() is None, p.log()
    marks = {"step": _setpoint(env, hosts.ctl, TARGET)}
    time.sleep(3.0)
    marks["cut"] = time.time()
    hosts.cut(CUT_S)
    marks["back"] = time.time()
    time.sleep(3.0)
    phases = {}
    for pct, q in ((1, INITIAL), (10, TARGET)):
        hosts.drop(pct)
        phases[pct] = (_setpoint(env, hosts.ctl, q), q)
        time.sleep(LOSS_PHASE_S)
        phases[pct] += (hosts.dropped_packets(), time.time())
        hosts.drop(0)
    marks["end"] = time.time()
    for p in (rec, ctl, sim):
        os.killpg(p.popen.pid, signal.SIGINT)
    for p in (rec, ctl, sim):
        p.popen.wait(20)
    rec_out = rec.stdout() + rec.stderr()

    from bagtools import load_run
    run = load_run(bag)
    js = run.joint_states
    t = js.log_ns * 1e-9
    q = list(zip(*(js.col("position", j) for j in JOINTS)))
    figures = {}
    # the three setpoints as the controller's side logged them (the step, then one per loss phase)
    # (a one-shot setpoint whose sender exits right after the controller matched it can miss a
    # recorder that had not yet discovered the sender: then the sender's own time is used)
    sp = [s.log_ns * 1e-9 for s in run.setpoints]
    assert sp, "no setpoint in the bag"
    sent = [marks["step"]] + [phases[pct][0] for pct in sorted(phases)]

    def logged(k):
        after = sent[k - 1] if k else -math.inf
        c = [x for x in sp if after < x <= sent[k] + 0.5]
        return c[-1] if c else sent[k]
    figures["setpoints_in_bag"] = len(sp)
    marks["step"] = logged(0)
    for k, pct in enumerate(sorted(phases), start=1):
        phases[pct] = (logged(k),) + phases[pct][1:]
    # 1. Table 4's step settles across the link
    st = _settle_time([x for x in t if x < marks["cut"]], q, TARGET, marks["step"])
    figures["settling_s"] = st
    assert st is not None, f"not settled before the cut; last {q[-1] if q else None}"
    # the loop statistics are cumulative (the cut's 0.2 s of commands for an old state are in
    # the latency tail): the whole run's summary is printed, per phase only missed/stale
    # 2. the cut: a gap in what the controller's side received, stale + resume, brake
    gaps = [(a, b) for a, b in zip(t, t[1:]) if b - a > 0.3 and marks["cut"] - 0.5 < a < marks["back"] + 1.0]
    figures["received_gap_s"] = max((b - a for a, b in gaps), default=0.0)
    assert gaps, f"no gap in joint_states around the cut ({marks})"
    diags = [d for d in run.diagnostics]
    ctl_d = [d for d in diags if d.name.endswith("rpp_controller: control loop")]
    sim_d = [d for d in diags if d.name.endswith("rpp_sim: plant")]
    assert ctl_d and sim_d, sorted({d.name for d in diags})
    last_ctl, last_sim = ctl_d[-1].values, sim_d[-1].values
    figures.update(stale_events=int(last_ctl["stale_events"]), resume_events=int(last_ctl["resume_events"]),
                   sim_command_timeouts=int(last_sim["command_timeouts"]))
    assert figures["stale_events"] >= 1 and figures["resume_events"] >= 1, last_ctl
    assert figures["sim_command_timeouts"] >= 1, last_sim
    assert last_ctl["watchdog"] == "ok" and last_sim["watchdog"] == "ok", (last_ctl, last_sim)
    # 3. packet loss: still settles; per phase figures from the diagnostics over it
    # (judged over the whole phase, from the setpoint as logged to the end of the loss: on a
    # loaded 2-core CI machine the controller missed 3.8 % of its cycles in one run and the
    # 10 % phase took longer than a fixed 3.5 s window)
    for pct, (t0, target, dropped, t1) in phases.items():
        idx = [i for i, x in enumerate(t) if t0 <= x <= t1]
        s = _settle_time([t[i] for i in idx], [q[i] for i in idx], target, t0)
        window = [d for d in ctl_d if t0 * 1e9 <= d.log_ns <= t1 * 1e9]
        a, b = window[0].values, window[-1].values
        cycles = int(b["cycles"]) - int(a["cycles"])
        missed = int(b["missed_cycles"]) - int(a["missed_cycles"])
        stale = int(b["stale_cycles"]) - int(a["stale_cycles"])
        rate = len(idx) / (t1 - t0)
        figures[f"loss_{pct}pct"] = {"settling_s": s, "missed_pct": round(100 * missed / max(cycles, 1), 3),
                                     "stale_cycles": stale, "recorder_states_per_s": round(rate),
                                     "packets_dropped_by_nft": dropped}
        assert s is not None, (f"{pct} % loss: not settled to {target} within the {t1 - t0:.1f} s of the phase "
                               f"({figures[f'loss_{pct}pct']}; last {q[idx[-1]] if idx else None})")
    # the recorder wrote all it received
    m = dict((k, int(v)) for k, v in re.findall(r"(received|written|dropped): (\d+)", rec_out))
    figures["recorder"] = m
    assert m and m.get("dropped") == 0 and m.get("written") == m.get("received"), rec_out[-2000:]
    summary = re.search(r"loop summary: .*", ctl.stderr())
    figures["controller_loop"] = summary.group(0) if summary else None
    print("\n[two-hosts] " + json.dumps(figures, indent=1))
