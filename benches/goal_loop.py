#!/usr/bin/env python3
"""Goals back to back against rpp_controller's `~/follow_joint_trajectory`, for measuring the
loop with the action server busy: run beside `bus_bench.py` (its 1 kHz wall-clock run uses
ROS_DOMAIN_ID 150, LOCALHOST):

    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST python3 benches/goal_loop.py --seconds 30 --domain 150 &
    python3 benches/bus_bench.py --seconds 8 --rates 1000 --lockstep-seconds 5 --floor-during

Each goal moves d2 between 0.3 and 0.7 m in 0.4 s (goal tolerance 0.02 m) and is awaited;
prints `goals N, succeeded M` to stderr at the end. Uses the Cyclone peer (rpp_bus.action).
`--poll-only` runs the same client without goals (its polling alone), for telling the client's
share of the cost from the server's.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "launch_scripts"))


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--domain", type=int, default=150)
    ap.add_argument("--action", default="/rpp_controller/follow_joint_trajectory")
    ap.add_argument("--poll-only", action="store_true",
                    help="the client's own load without goals: match the server, then poll its readers "
                         "every 5 ms as while awaiting a result (separates the client's cost from the server's)")
    a = ap.parse_args()
    from rpp_bus import Bus
    from rpp_bus.action import FollowJointTrajectoryClient
    end = time.monotonic() + a.seconds
    bus = Bus("goal_loop", domain_id=a.domain, backend="cyclonedds")
    c = FollowJointTrajectoryClient(bus, a.action)
    n = ok = polls = 0
    while a.poll_only and time.monotonic() < end:
        c.wait_for_server(1.0)
        while time.monotonic() < end:
            c._impl._pump_feedback()
            c._impl.result[1].take(N=16)
            polls += 1
            time.sleep(0.005)
    while not a.poll_only and time.monotonic() < end:
        if not c.wait_for_server(1.0):
            continue
        goal = {"trajectory": {"joint_names": ["d2"], "points": [
                    {"positions": [0.3 if n % 2 else 0.7], "time_from_start": {"sec": 0, "nanosec": 400_000_000}}]},
                "goal_tolerance": [{"name": "d2", "position": 0.02}]}
        h = c.send_goal(goal, timeout=2.0)
        if h and h.accepted:
            r = c.get_result(h, 5.0)
            n += 1
            ok += bool(r and r[0] == 4)
        else:
            time.sleep(0.1)
    bus.close()
    print(f"goals {n}, succeeded {ok}" + (f", polls {polls}" if a.poll_only else ""), file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
