"""The nodes' threads under the scheduler they were asked for (`realtime.priority`,
`realtime.io_priority`), read from /proc/PID/task/*/stat of the running processes.

* defaults (wall clock): the controller's loop SCHED_FIFO 50, its publisher 49, the plant
  loop 50; every other thread — the I/O thread and RustDDS's event loop and discovery threads,
  which inherit it — SCHED_FIFO 40 (`priority` − 10);
* `realtime.io_priority:=0`: the loops keep theirs, every other thread the default scheduler;
* `realtime.priority:=0`: every thread the default scheduler (also the loops, which would
  otherwise have inherited the I/O thread's);
* `use_sim_time` (lockstep): no thread real-time.

Where SCHED_FIFO is not permitted the nodes say so and run on: then the warnings are asserted.

Run: python3 -m pytest -q tests/py/test_realtime.py   (cargo build --workspace first)
"""
from __future__ import annotations

import os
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
