#!/usr/bin/env python3
"""One reliable subscriber on `/rpp_controller/controller_state` (Eclipse Cyclone DDS for
Python, no ROS), for bus_bench.py's `--state-sub-pairs`: what the controller's CPU is with a
plotting or logging client attached. Reads until SIGINT/SIGTERM, then prints
`state_sub: received N in T s` (T from its first sample).

Usage: python3 benches/state_sub.py DOMAIN_ID [DEPTH]
"""
import signal
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "launch_scripts"))

from rpp_bus import Bus  # noqa: E402

TOPIC = "/rpp_controller/controller_state"
TYPE = "control_msgs/msg/JointTrajectoryControllerState"


def main() -> int:
    domain = int(sys.argv[1])
    depth = int(sys.argv[2]) if len(sys.argv) > 2 else 100
    stop = []
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, lambda *_: stop.append(1))
    bus = Bus("bench_state_sub", domain_id=domain, backend="cyclonedds")
    seen = {"n": 0, "t0": None}

    def cb(_msg):
        if seen["t0"] is None:
            seen["t0"] = time.monotonic()
        seen["n"] += 1
    bus.subscription(TOPIC, TYPE, cb, reliable=True, depth=depth)
    end = time.monotonic() + 3600.0   # bounded: a bench run is far shorter
    while not stop and time.monotonic() < end:
        bus.spin_once(0.05)
    t = time.monotonic() - seen["t0"] if seen["t0"] is not None else 0.0
    print(f"state_sub: received {seen['n']} in {t:.2f} s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
