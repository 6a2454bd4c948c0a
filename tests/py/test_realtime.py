"""The nodes' threads under the scheduler they were asked for (`realtime.priority`,
`realtime.io_priority`), read from /proc/PID/task/*/stat of the running processes.

* defaults (wall clock): the controller's loop SCHED_FIFO 50, its publisher 49, the plant
  loop 50; every other thread — the I/O thread and RustDDS's event loop and discovery threads,
  which inherit it — SCHED_FIFO 40 (`priority` − 10);
* `realtime.io_priority:=0`: the loops keep theirs, every other thread the default scheduler;
* `realtime.priority:=0`: every thread the default scheduler (also the loops, which would
  otherwise have inherited the I/O thread's);
* `use_sim_time` (lockstep): no thread real-time;
* the plant's commands wake no I/O thread: on the wall clock the plant thread takes them
  from the reader at each period (the sim's main thread switches < 0.1× per command, from
  /proc/PID/task/*/status, while ~1 000 commands/s are applied);
* a service request wakes the node's I/O thread when it arrives, and little else does (< 60
  wake-ups/s at rest, a parameter round trip well under the 50 ms idle tick).

Where SCHED_FIFO is not permitted the nodes say so and run on: then the warnings are asserted.
The wake-up counts are judged on a fed run only (`on_a_fed_run`): one the machine starved
(held or missed cycles, commands under the rate) is measured again, at most twice.

Run: python3 -m pytest -q tests/py/test_realtime.py   (cargo build --workspace first)
"""
from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import pytest

from node_util import ros_cmd

SCHED_OTHER, SCHED_FIFO = 0, 1
LOOP = {"rpp_controller": ("rpp_control_loo", "rpp_publisher"), "rpp_sim": ("rpp_sim_loop",)}


def threads(pid: int) -> dict:
    """{tid: (comm, policy, rt_priority)} of a live process."""
    out = {}
    for t in Path(f"/proc/{pid}/task").iterdir():
        try:
            raw = (t / "stat").read_text()
        except OSError:
            continue
        comm = raw[raw.index("(") + 1:raw.rindex(")")]
        rest = raw[raw.rindex(")") + 2:].split()
        # fields 40 (rt_priority) and 41 (policy) of proc(5); rest[0] is field 3
        out[int(t.name)] = (comm, int(rest[41 - 3]), int(rest[40 - 3]))
    return out


def wait_threads(proc, names, timeout=15.0) -> dict:
    """The threads once the loop threads `names` and a RustDDS thread exist."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        assert proc.popen.poll() is None, proc.log()
        got = threads(proc.popen.pid)
        comms = {c for c, _, _ in got.values()}
        if set(names) <= comms and any(c.startswith("RustDDS") for c in comms):
            time.sleep(0.3)   # threads a moment later (tokio's, discovery's) are counted too
            return threads(proc.popen.pid)
        time.sleep(0.1)
    raise AssertionError(f"no threads {names} and RustDDS within {timeout} s: {threads(proc.popen.pid)}\n{proc.log()}")


def fifo_permitted() -> bool:
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
    except PermissionError:
        return False
    os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    return True


def _start(spawn, rust_bin, node, params):
    return spawn(ros_cmd(rust_bin(node), params=params), name=node)


def _judge(proc, node, got, loop_want, io_want):
    loops = LOOP[node]
    for tid, (comm, policy, prio) in got.items():
        if comm in loops:
            want = loop_want - 1 if comm == "rpp_publisher" and loop_want > 0 else loop_want
        else:
            want = io_want
        expect = (SCHED_FIFO, want) if want > 0 else (SCHED_OTHER, 0)
        assert (policy, prio) == expect, f"{node} thread {tid} {comm!r}: {(policy, prio)} != {expect}\n{got}"
    assert any(c.startswith("RustDDS") for c, _, _ in got.values()), got


@pytest.mark.parametrize("case, params, loop_want, io_want", [
    ("defaults", {}, 50, 40),
    ("io off", {"realtime.io_priority": 0}, 50, 0),
    ("io explicit", {"realtime.io_priority": 45}, 50, 45),
    ("all off", {"realtime.priority": 0}, 0, 0),
])
def test_threads_run_at_the_asked_priorities(spawn, rust_bin, case, params, loop_want, io_want):
    permitted = fifo_permitted()
    for node in ("rpp_controller", "rpp_sim"):
        proc = _start(spawn, rust_bin, node, params)
        got = wait_threads(proc, LOOP[node][:1])
        if permitted:
            _judge(proc, node, got, loop_want, io_want)
            assert "not permitted" not in proc.stderr(), proc.log()
        else:
            _judge(proc, node, got, 0, 0)
            if io_want:
                assert "realtime.io_priority: SCHED_FIFO priority" in proc.stderr(), proc.log()
            if loop_want:
                assert "realtime.priority: SCHED_FIFO priority" in proc.stderr(), proc.log()
        proc.stop()


def test_simulated_time_has_no_real_time_threads(spawn, rust_bin):
    """Lockstep: the controller's loop is stepped by its I/O thread; the sim has no loop thread."""
    ctrl = _start(spawn, rust_bin, "rpp_controller", {"use_sim_time": True})
    sim = _start(spawn, rust_bin, "rpp_sim", {"use_sim_time": True})
    for proc in (ctrl, sim):
        end = time.monotonic() + 15
        while time.monotonic() < end and not any(c.startswith("RustDDS") for c, _, _ in threads(proc.popen.pid).values()):
            time.sleep(0.1)
        time.sleep(0.5)
        got = threads(proc.popen.pid)
        assert all((p, r) == (SCHED_OTHER, 0) for _, p, r in got.values()), got
        assert any(c.startswith("RustDDS") for c, _, _ in got.values()), got


def task_status(pid: int) -> dict:
    """{tid: the fields of /proc/PID/task/TID/status} of a live process (threads gone
    meanwhile are left out)."""
    out = {}
    for t in Path(f"/proc/{pid}/task").iterdir():
        try:
            lines = (t / "status").read_text().splitlines()
        except OSError:
            continue
        out[int(t.name)] = {k: v.strip() for k, v in (ln.split(":\t", 1) for ln in lines if ":\t" in ln)}
    return out


def allowed_cpus(pid: int) -> dict:
    """{tid: (comm, the CPU cores it may run on)} of a live process (Cpus_allowed_list)."""
    out = {}
    for tid, f in task_status(pid).items():
        cores = set()
        for part in f["Cpus_allowed_list"].split(","):
            lo, _, hi = part.partition("-")
            cores.update(range(int(lo), int(hi or lo) + 1))
        out[tid] = (f["Name"], cores)
    return out


@pytest.mark.parametrize("use_sim_time", [False, True], ids=["wall_clock", "lockstep"])
def test_every_thread_runs_on_the_asked_cores(spawn, rust_bin, use_sim_time):
    """`realtime.cpu_affinity`: every thread of each node (the I/O thread, RustDDS's, the loop
    and publisher threads, tokio's) on the one core asked for — the last this process may
    use, so it differs from the default mask on any machine with two cores or more; a core
    the machine does not have (1000) is named in one warning and left out. Without the
    parameter the threads keep the mask they were started with."""
    mine = sorted(os.sched_getaffinity(0))
    core = mine[-1]
    for node in ("rpp_controller", "rpp_sim"):
        loops = LOOP[node][:1] if not use_sim_time else ()
        pinned = _start(spawn, rust_bin, node, {"use_sim_time": use_sim_time, "realtime.cpu_affinity": [core, 1000]})
        free = _start(spawn, rust_bin, node, {"use_sim_time": use_sim_time})
        for proc in (pinned, free):
            wait_threads(proc, loops)
        got, base = allowed_cpus(pinned.popen.pid), allowed_cpus(free.popen.pid)
        assert len(got) >= 3 and all(c == {core} for _, c in got.values()), (node, got)
        assert all(c == set(mine) for _, c in base.values()), (node, base)
        if not use_sim_time:
            assert {c for c, _ in got.values()} >= set(LOOP[node]), got
        log = pinned.stderr()
        assert log.count("realtime.cpu_affinity: CPU(s) [1000] not available here; "
                         f"the node runs on [{core}]") == 1, pinned.log()
        assert "cpu_affinity" not in free.stderr(), free.log()
        for proc in (pinned, free):
            proc.stop()


def switches(pid: int, involuntary: bool = True) -> dict:
    """{tid: (comm, voluntary + involuntary context switches)} of a live process; with
    `involuntary=False` the voluntary ones only: a thread's wake-ups, not the preemptions of
    a running thread by a higher-priority one."""
    return {tid: (f["Name"], int(f["voluntary_ctxt_switches"])
                  + (int(f["nonvoluntary_ctxt_switches"]) if involuntary else 0))
            for tid, f in task_status(pid).items()}


STARVED_RETRIES, STARVED_PAUSE_S = 2, 3.0


def on_a_fed_run(measure, what: str):
    """`measure(attempt)` -> (result, report, starved): a wall-clock run of both nodes whose
    counts mean something only if the machine let the loops keep their period. `starved`
    lists what said it did not (commands under 800/s by the nodes' own stamps, missed, held
    or stale cycles, the phase lock lost, command timeouts, a loop that ran for less of the
    window than it should): then the run says nothing about the claim and is measured again,
    up to `STARVED_RETRIES` times after a pause (CI shares its 2 cores with other work: a
    1 kHz loop of debug builds held 9-12 % of its cycles there for ~10 s once). What no load
    explains (a refused input, a node that died, a lost sample) `measure` asserts itself.
    Returns (result, report) of the first fed run; fails, naming why, if none was."""
    reports = []
    for attempt in range(1 + STARVED_RETRIES):
        result, report, starved = measure(attempt)
        if not starved:
            return result, report
        reports.append(f"attempt {attempt + 1}: {report}; starved: {'; '.join(starved)}")
        print(f"\n[{what}] {reports[-1]}: measured again")
        time.sleep(STARVED_PAUSE_S)
    pytest.fail(f"{what}: the machine starved every run, nothing measured:\n" + "\n".join(reports))


def _starved(rate: float, d0, d1, s0=None, s1=None, phase: bool = False) -> list:
    """What in a run's diagnostics (controller d0 -> d1, plant s0 -> s1) says the machine
    did not let the loops keep their period (see `on_a_fed_run`)."""
    out = []
    cycles = d1.num("cycles") - d0.num("cycles")
    held = d1.num("held_cycles") - d0.num("held_cycles")
    stale = d1.num("stale_cycles") - d0.num("stale_cycles")
    missed = d1.num("missed_cycles") - d0.num("missed_cycles")
    if rate <= 800:
        out.append(f"commands {rate:.0f}/s")
    if missed >= 0.01 * cycles:
        out.append(f"missed cycles {missed:.0f} of {cycles:.0f}")
    # each cycle answers a fresh state (a held cycle repeats the last command)
    if held >= 0.05 * cycles:
        out.append(f"held cycles {held:.0f} of {cycles:.0f}")
    if stale > 0:
        out.append(f"stale cycles {stale:.0f}")
    if phase and not (d1.values.get("phase_lock") == "on" and abs(d1.num("phase_error_us")) < 200):
        out.append(f"phase lock {d1.values.get('phase_lock')}, error {d1.num('phase_error_us'):.0f} µs")
    if s0 is not None and s1.num("command_timeouts") != s0.num("command_timeouts"):
        out.append(f"command timeouts {s1.num('command_timeouts') - s0.num('command_timeouts'):.0f}")
    return out


def test_a_starved_run_is_measured_again_and_only_a_fed_one_counts(monkeypatch):
    """`on_a_fed_run` on made-up runs: starved runs are measured again, the first fed run's
    result is returned, and runs starved every time fail the test naming why."""
    monkeypatch.setattr(sys.modules[__name__], "STARVED_PAUSE_S", 0.0)
    runs = iter([("a", "run a", ["held cycles 400 of 3500"]), ("b", "run b", []), ("c", "run c", [])])
    seen = []

    def measure(attempt):
        seen.append(attempt)
        return next(runs)
    assert on_a_fed_run(measure, "made up") == ("b", "run b")
    assert seen == [0, 1]
    with pytest.raises(pytest.fail.Exception, match=r"(?s)starved every run.*attempt 3: r; starved: missed"):
        on_a_fed_run(lambda attempt: ("x", "r", ["missed cycles 90 of 3000"]), "made up")


def test_the_plant_takes_its_commands_without_waking_the_io_thread(spawn, rust_bin, local_bus):
    """Wall clock: the plant thread takes the commands from the reader at each period, so the
    sim's I/O thread (the main thread: services, lifecycle, diagnostics) is not woken per
    command — it was, once per command, before (1 000+ wake-ups/s at 1 kHz). Counted over 3 s
    of a closed loop while the controller sends ~1 000 commands/s that the plant applies (no
    command timeout)."""
    from node_util import Peer

    def measure(attempt):
        ctrl = spawn(ros_cmd(rust_bin("rpp_controller"),
                             params={"diagnostics_period": 0.2, "state_publish_every": 100}), name="rpp_controller")
        sim = spawn(ros_cmd(rust_bin("rpp_sim"), params={"diagnostics_period": 0.2}), name="rpp_sim")
        peer = Peer(local_bus(f"plant_intake_{attempt}"))
        peer.listen_diagnostics()
        ctl_diag, sim_diag = "/rpp_controller: control loop", "/rpp_sim: plant"
        peer.wait_diag(ctl_diag, lambda d: d.num("commands_sent") > 500, 20.0, "commands flowing")
        peer.spin(0.5)
        d0, s0, t0 = peer.diag_last(ctl_diag), peer.diag_last(sim_diag), time.monotonic()
        sw0 = switches(sim.popen.pid)
        peer.spin(3.0)
        sw1, t1 = switches(sim.popen.pid), time.monotonic()
        peer.spin(0.5)
        d1, s1 = peer.diag_last(ctl_diag), peer.diag_last(sim_diag)
        rate = (d1.num("commands_sent") - d0.num("commands_sent")) / (d1.stamp - d0.stamp)
        per_s = {tid: (c, (n - sw0[tid][1]) / (t1 - t0)) for tid, (c, n) in sw1.items() if tid in sw0}
        report = (f"commands {rate:.0f}/s; sim threads' switches/s: "
                  + ", ".join(f"{c} {v:.0f}" for c, v in per_s.values()))
        print(f"\n[plant intake] {report}")
        starved = _starved(rate, d0, d1, s0, s1)
        if s1.num("steps") - s0.num("steps") <= 0.8 * rate * (s1.stamp - s0.stamp):
            starved.append(f"plant steps {s1.num('steps') - s0.num('steps'):.0f} in {s1.stamp - s0.stamp:.2f} s")
        assert s1.num("rejected_inputs") == 0, (report, s1)
        assert [p.popen.poll() for p in (ctrl, sim)] == [None, None], (ctrl.log(), sim.log())
        for p in (ctrl, sim):
            p.stop()
        return per_s[sim.popen.pid][1] / rate, report, starved

    io, report = on_a_fed_run(measure, "plant intake")
    # per command; the I/O thread's own ticks (the idle service tick every 50 ms, diagnostics
    # every 0.2 s) are ~30-40/s: it was 200-250/s with the services polled every 5 ms
    assert io < 0.1, report


IDLE_SERVICE_PERIOD_S = 0.05  # src/node/shell.rs IDLE_SERVICE_PERIOD


@pytest.mark.parametrize("node", ["rpp_controller", "rpp_sim"])
def test_a_request_wakes_the_services_and_nothing_else_does(spawn, rust_bin, domain_id, node):
    """The service tick runs when a request arrives (a listener on every service's request
    reader, RustDDS patch 24) and otherwise every 50 ms: a node at rest wakes its I/O thread
    a few dozen times a second (it was 200+ with the 5 ms poll), and still answers at once.
    Both halves fail without the listener — polling every 5 ms wakes too often, polling every
    50 ms answers late (median ~25 ms) — and the reply is the value asked for."""
    from node_util import param_client

    proc = spawn(ros_cmd(rust_bin(node), params={"diagnostics_period": 1.0}), name=node)
    with param_client(f"/{node}", domain_id, poll_s=0.0005) as pc:
        assert pc.get_parameters(["diagnostics_period"]) == [1.0]
        time.sleep(1.0)
        sw0, t0 = switches(proc.popen.pid, involuntary=False), time.monotonic()
        time.sleep(3.0)
        sw1, t1 = switches(proc.popen.pid, involuntary=False), time.monotonic()
        io = (sw1[proc.popen.pid][1] - sw0[proc.popen.pid][1]) / (t1 - t0)
        rtts = []
        for _ in range(25):
            start = time.monotonic()
            assert pc.get_parameters(["diagnostics_period"]) == [1.0]
            rtts.append(time.monotonic() - start)
            # not in phase with the idle tick
            time.sleep(0.0137)
    rtts.sort()
    median = rtts[len(rtts) // 2]
    report = (f"{node}: I/O thread wake-ups at rest {io:.0f}/s; get_parameters round trips "
              f"median {median * 1e3:.1f} ms, max {rtts[-1] * 1e3:.1f} ms")
    print(f"\n[service wake] {report}")
    assert proc.popen.poll() is None, proc.log()
    # the idle tick (20/s), diagnostics (1/s), RustDDS discovery's status events: < 60;
    # the 5 ms poll alone was 200
    assert io < 60, report
    assert median < IDLE_SERVICE_PERIOD_S / 4, report


def _controller_io_switches(spawn, rust_bin, local_bus, params: dict, peer_name: str):
    """Both nodes, closed loop at 1 kHz, the controller with `params`: the controller's I/O
    thread's (its main thread's) wake-ups (voluntary switches) per command over 3 s, and the
    report of a fed run (`on_a_fed_run`: commands at the rate, fresh states, phase locked),
    in which nothing was refused."""
    per, report = _controller_switches(spawn, rust_bin, local_bus, params, peer_name)
    return per["io"], report


def _controller_switches(spawn, rust_bin, local_bus, params: dict, peer_name: str, state_reader: bool = False):
    """`_controller_io_switches`' run; returns ({"io": the I/O thread's, "total": the whole
    process', "threads": {thread name: its}} voluntary switches per command, and with
    `state_reader` "states": controller_state samples per command a best-effort peer got in
    the window), the report."""
    from node_util import Peer

    def measure(attempt):
        ctrl = spawn(ros_cmd(rust_bin("rpp_controller"),
                             params={"diagnostics_period": 0.2, "state_publish_every": 100, **params}),
                     name="rpp_controller")
        sim = spawn(ros_cmd(rust_bin("rpp_sim"), params={"diagnostics_period": 0.2}), name="rpp_sim")
        peer = Peer(local_bus(f"{peer_name}_{attempt}"))
        peer.listen_diagnostics()
        if state_reader:
            peer.listen("state", "/rpp_controller/controller_state",
                        "control_msgs/msg/JointTrajectoryControllerState", depth=2000)
        ctl_diag = "/rpp_controller: control loop"
        peer.wait_diag(ctl_diag, lambda d: d.num("commands_sent") > 500, 20.0, "commands flowing")
        if state_reader:
            peer.wait(lambda: len(peer.rec["state"]) > 20, 10.0, "controller_state arriving")
        peer.spin(0.5)
        d0, sw0, t0 = peer.diag_last(ctl_diag), switches(ctrl.popen.pid, involuntary=False), time.monotonic()
        n0 = len(peer.rec.get("state", []))
        peer.spin(3.0)
        sw1, t1 = switches(ctrl.popen.pid, involuntary=False), time.monotonic()
        n1 = len(peer.rec.get("state", []))
        peer.spin(0.5)
        d1 = peer.diag_last(ctl_diag)
        rate = (d1.num("commands_sent") - d0.num("commands_sent")) / (d1.stamp - d0.stamp)
        io = (sw1[ctrl.popen.pid][1] - sw0[ctrl.popen.pid][1]) / (t1 - t0) / rate
        threads = {}
        for tid, (name, n) in sw1.items():
            if tid in sw0:
                threads[name] = threads.get(name, 0.0) + (n - sw0[tid][1]) / (t1 - t0) / rate
        total = sum(threads.values())
        cycles = d1.num("cycles") - d0.num("cycles")
        out = {"io": io, "total": total, "threads": threads}
        report = (f"commands {rate:.0f}/s, I/O thread switches per command {io:.2f}, all threads {total:.2f} ("
                  + ", ".join(f"{k} {v:.2f}" for k, v in sorted(threads.items()) if v >= 0.01) + "), held cycles "
                  f"{d1.num('held_cycles') - d0.num('held_cycles')} of {cycles:.0f}, stale "
                  f"{d1.num('stale_cycles') - d0.num('stale_cycles')}, phase error {d1.num('phase_error_us'):.0f} µs")
        if state_reader:
            out["states"] = (n1 - n0) / (t1 - t0) / rate
            report += f", controller_state {out['states']:.3f} per command"
        print(f"\n[state intake {params}] {report}")
        assert d1.num("rejected_inputs") == 0, (report, d1)
        assert [p.popen.poll() for p in (ctrl, sim)] == [None, None], (ctrl.log(), sim.log())
        for p in (ctrl, sim):
            p.stop()
        return out, report, _starved(rate, d0, d1, phase=True)

    return on_a_fed_run(measure, f"state intake {params}")


def test_the_controller_takes_its_states_on_the_event_loop(spawn, rust_bin, local_bus):
    """Wall clock (RustDDS patch 24): the event-loop thread that receives each `joint_states`
    datagram validates the state and hands it to the loop, so the controller's I/O thread is
    not woken per state. With `realtime.take_states_on_event_loop:=false` the same run shows
    it woken once per state (the count would not tell the two apart if the listener did
    nothing); in both the loop answers fresh states, phase-locked."""
    on, report_on = _controller_io_switches(spawn, rust_bin, local_bus, {}, "intake_on")
    off, report_off = _controller_io_switches(
        spawn, rust_bin, local_bus, {"realtime.take_states_on_event_loop": False}, "intake_off")
    # the I/O thread's own ticks (the idle service tick every 50 ms, diagnostics every 0.2 s)
    # are ~0.03-0.04 per command (0.2-0.25 with the services polled every 5 ms)
    assert on < 0.1, (report_on, report_off)
    assert off > 0.8, (report_on, report_off)


def test_the_loop_sends_the_commands_and_an_unread_state_topic_wakes_nobody(spawn, rust_bin, local_bus):
    """Wall clock, `realtime.publish_on_loop` (the default): the loop thread puts each command
    on the bus after its cycle, and the publisher thread, which publishes only the state
    topics, sleeps while nobody reads them — at `state_publish_every:=1`, every cycle a
    state-topic step. So the controller wakes once fewer per cycle than with
    `realtime.publish_on_loop:=false` (the publisher thread's wake-up just after each
    deadline to send the command), while the loop still answers fresh states at the rate,
    phase-locked (the run's health is asserted by `_controller_switches`). A publisher
    thread woken per state-topic step regardless, or a loop that did not send, fails."""
    on, report_on = _controller_switches(spawn, rust_bin, local_bus, {"state_publish_every": 1}, "on_loop")
    off, report_off = _controller_switches(
        spawn, rust_bin, local_bus, {"state_publish_every": 1, "realtime.publish_on_loop": False}, "publisher")
    # 50 ms sleeps: 20 wake-ups a second, 0.02 per command
    assert on["threads"]["rpp_publisher"] < 0.05, (report_on, report_off)
    assert off["threads"]["rpp_publisher"] > 0.8, (report_on, report_off)
    assert on["total"] < off["total"] - 0.6, (report_on, report_off)


def test_a_read_state_topic_wakes_the_publisher_once_per_state_topic_step(spawn, rust_bin, local_bus):
    """Wall clock, `realtime.publish_on_loop`, a reader on controller_state and
    `state_publish_every:=10`: the loop hands every tenth step to the publisher thread and
    tells it when the next is due, so that thread wakes about once per ten commands, and the
    reader gets one sample per ten commands. A publisher that looked after every deadline
    would wake ten times as often; one that stopped publishing once read, or published
    every step, would get the count wrong."""
    got, report = _controller_switches(spawn, rust_bin, local_bus, {"state_publish_every": 10}, "read_every_10",
                                       state_reader=True)
    assert 0.085 < got["states"] < 0.115, report
    assert got["threads"]["rpp_publisher"] < 0.3, report


def _event_loop_switches_per_command(spawn, rust_bin, local_bus, params: dict, peer_name: str,
                                     state_subscriber: bool = False):
    """Both nodes with `params`, closed loop at 1 kHz: the wake-ups (voluntary switches) per
    second of each node's RustDDS event-loop thread ("RustDDS Participant N event loop", 15
    characters in /proc) over 3 s, divided by the commands per second; and the report. With
    `state_subscriber`, controller_state at every cycle and the peer reading it reliably.
    Of a fed run (`on_a_fed_run`), in which nothing was refused."""
    from node_util import Peer

    def measure(attempt):
        ctrl = spawn(ros_cmd(rust_bin("rpp_controller"),
                             params={"diagnostics_period": 0.2,
                                     "state_publish_every": 1 if state_subscriber else 100, **params}),
                     name="rpp_controller")
        sim = spawn(ros_cmd(rust_bin("rpp_sim"), params={"diagnostics_period": 0.2, **params}), name="rpp_sim")
        peer = Peer(local_bus(f"{peer_name}_{attempt}"))
        peer.listen_diagnostics()
        if state_subscriber:
            peer.listen("state", "/rpp_controller/controller_state",
                        "control_msgs/msg/JointTrajectoryControllerState", reliable=True, depth=2000)
        ctl_diag, sim_diag = "/rpp_controller: control loop", "/rpp_sim: plant"
        peer.wait_diag(ctl_diag, lambda d: d.num("commands_sent") > 500, 20.0, "commands flowing")
        if state_subscriber:
            peer.wait(lambda: len(peer.rec["state"]) > 500, 10.0, "controller_state arriving")
        peer.spin(0.5)
        d0, s0 = peer.diag_last(ctl_diag), peer.diag_last(sim_diag)
        n0 = len(peer.rec.get("state", []))
        # wake-ups: the controller's event loop now runs the state intake at SCHED_FIFO 40, where
        # the loop and the publisher (50, 49) preempt it in ~1 cycle of 3 (involuntary switches)
        a = {p: switches(p.popen.pid, involuntary=False) for p in (ctrl, sim)}
        t0 = time.monotonic()
        peer.spin(3.0)
        b = {p: switches(p.popen.pid, involuntary=False) for p in (ctrl, sim)}
        t1 = time.monotonic()
        n1 = len(peer.rec.get("state", []))
        peer.spin(0.5)
        d1, s1 = peer.diag_last(ctl_diag), peer.diag_last(sim_diag)
        rate = (d1.num("commands_sent") - d0.num("commands_sent")) / (d1.stamp - d0.stamp)
        per = {}
        for p, name in ((ctrl, "rpp_controller"), (sim, "rpp_sim")):
            loops = [tid for tid, (c, _) in b[p].items() if c.startswith("RustDDS Partici") and tid in a[p]]
            assert len(loops) == 1, (name, b[p])
            per[name] = (b[p][loops[0]][1] - a[p][loops[0]][1]) / (t1 - t0) / rate
        report = (f"commands {rate:.0f}/s; event-loop switches per command: "
                  + ", ".join(f"{k} {v:.2f}" for k, v in per.items()))
        if state_subscriber:
            # counted by the samples' stamps (the state each answered, 1 ms apart), not by when
            # the Python reader got to them: every sample of the window's stamp span, whenever
            # it was taken (the reader's depth, 2000, outlasts its lags); held cycles repeat a
            # stamp, so the span holds commands/s x span samples
            rec = peer.rec["state"]
            stamp = lambda m: m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec  # noqa: E731
            lo, hi = stamp(rec[n0][1]), stamp(rec[n1 - 1][1])
            got = sum(1 for _, m in rec if lo <= stamp(m) <= hi)
            span = (hi - lo) / 1e9
            report += (f"; controller_state {(n1 - n0) / (t1 - t0):.0f}/s (reliable), {got} samples in "
                       f"{span * 1e3:.0f} ms of stamps")
        print(f"\n[direct send {params}] {report}")
        starved = _starved(rate, d0, d1, s0, s1)
        if state_subscriber:
            if span <= 2.5:     # the loop ran less than 2.5 s of the 3 s window
                starved.append(f"controller_state stamps span {span * 1e3:.0f} ms of the 3 s window")
            else:
                assert got > 0.97 * rate * span, report
        assert s1.num("rejected_inputs") == 0 and d1.num("rejected_inputs") == 0, (report, d1, s1)
        assert [p.popen.poll() for p in (ctrl, sim)] == [None, None], (ctrl.log(), sim.log())
        for p in (ctrl, sim):
            p.stop()
        return per, report, starved

    return on_a_fed_run(measure, f"direct send {params}")


def test_the_streams_are_sent_by_the_threads_that_write_them(spawn, rust_bin, local_bus):
    """Wall clock, every reader best-effort (RustDDS patch 23): the controller's publisher
    thread sends each command and the plant thread each state itself, so a node's DDS
    event-loop thread wakes once per cycle (to receive), not twice (receive, then send what
    was written). With `realtime.direct_send:=false` the same run shows the second wake-up:
    the count would not tell the two apart if the patch did nothing."""
    on, report_on = _event_loop_switches_per_command(spawn, rust_bin, local_bus, {}, "direct_on")
    off, report_off = _event_loop_switches_per_command(
        spawn, rust_bin, local_bus, {"realtime.direct_send": False}, "direct_off")
    for node in on:
        assert on[node] < 1.5, (node, report_on, report_off)
        assert off[node] > 1.7, (node, report_on, report_off)


def test_a_reliable_reader_costs_the_writer_no_wake_up_per_sample(spawn, rust_bin, local_bus):
    """Wall clock, a reliable reader on controller_state at 1 kHz (RustDDS patch 25): the
    publisher thread still sends each sample itself, and a HEARTBEAT rides on at most one
    DATA per 5 ms, so the reader acknowledges ~200 times a second rather than a thousand.
    Upstream (a HEARTBEAT on every DATA, the event loop sending for reliable readers) the
    controller's event loop woke 2.95 times per command with this reader against 1.02
    without it; now ~1.2. Every sample still reaches the reader."""
    per, report = _event_loop_switches_per_command(spawn, rust_bin, local_bus, {}, "reliable_reader",
                                                   state_subscriber=True)
    assert per["rpp_controller"] < 1.6, report
