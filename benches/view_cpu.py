#!/usr/bin/env python3
"""CPU of rpp_view relaying the live nodes (release build, loopback, own domain).

Starts rpp_sim + rpp_controller (1 kHz) and rpp_view, waits for discovery, then measures
rpp_view's utime+stime (/proc/<pid>/stat) over --seconds twice: with no client, and with
one Foxglove WebSocket client (tests/py/test_view.py's) subscribed to joint_states,
joint_commands and controller_state and reading everything. Prints % of one core and the
client's message rate.

Run: python3 benches/view_cpu.py [--seconds 20] [--bin-dir target/release]
"""
import argparse
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests" / "py"))
sys.path.insert(0, str(REPO / "launch_scripts"))

from procstat import CLK_TCK, cpu_ticks  # noqa: E402  (benches/, the script's own directory)


def cpu_s(pid: int) -> float:
    return cpu_ticks(pid) / CLK_TCK


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--bin-dir", default=str(REPO / "target" / "release"))
    ap.add_argument("--domain", type=int, default=91)
    ap.add_argument("--port", type=int, default=8799)
    ap.add_argument("--topics", default="", help="comma-separated topics for rpp_view --topics "
                    "(default: the project's topics, 4 of them at 1 kHz)")
    a = ap.parse_args()
    b = Path(a.bin_dir)
    env = dict(os.environ, ROS_DOMAIN_ID=str(a.domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               RUST_LOG="warn,rustdds=off,ros2_client=off")
    procs = []
    try:
        for cmd in ([b / "rpp_sim"], [b / "rpp_controller"], [b / "rpp_view", "--port", str(a.port)]
                    + (["--topics", *a.topics.split(",")] if a.topics else [])):
            procs.append(subprocess.Popen([str(c) for c in cmd], env=env, stdout=subprocess.DEVNULL,
                                          stderr=subprocess.DEVNULL, start_new_session=True))
        view = procs[-1]
        time.sleep(3.0)
        c0 = cpu_s(view.pid)
        time.sleep(a.seconds)
        idle = (cpu_s(view.pid) - c0) / a.seconds * 100
        print(f"rpp_view, no client: {idle:.1f} % of one core over {a.seconds:.0f} s", flush=True)

        from test_view import FoxgloveClient
        cl = FoxgloveClient(f"ws://127.0.0.1:{a.port}")
        topics = ["/joint_states", "/joint_commands", "/rpp_controller/controller_state"]
        cl.wait_topics(topics, 10)
        for t in topics:
            cl.subscribe(t)
        n = [0]
        stop = threading.Event()

        def reader():
            while not stop.is_set():
                f = cl.recv(0.2)
                if f and f[0] == "data":
                    n[0] += 1
        th = threading.Thread(target=reader)
        th.start()
        time.sleep(1.0)
        c0, n0 = cpu_s(view.pid), n[0]
        time.sleep(a.seconds)
        one = (cpu_s(view.pid) - c0) / a.seconds * 100
        rate = (n[0] - n0) / a.seconds
        stop.set()
        th.join(5)
        cl.close()
        print(f"rpp_view, one client on 3 topics: {one:.1f} % of one core over {a.seconds:.0f} s, "
              f"client received {rate:.0f} msg/s", flush=True)
    finally:
        for p in procs:
            try:
                os.killpg(p.pid, signal.SIGINT)
            except ProcessLookupError:
                pass
        for p in procs:
            try:
                p.wait(5)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)


if __name__ == "__main__":
    main()
