#!/usr/bin/env python3
"""A real-rclpy peer for the ROS 2 suite (run with the Jazzy environment, never imported
by pytest itself).

    rclpy_probe.py endpoints --topic /joint_states=sensor_msgs/msg/JointState ...
                             [--raw-topic rq/rpp_controller/get_parametersRequest ...]
                             [--hold 60] [--until-file PATH]

creates node ``/rpp_probe`` with a publisher and a subscription on every ``--topic``,
prints ``ready`` (stderr), spins for ``--hold`` s or until ``--until-file`` exists (so
the CLI can look at the graph meanwhile), then prints one JSON object: for every topic (and every ``--raw-topic``, a DDS topic
name looked up with ``no_mangle=True``, e.g. a service's request/reply topic) the
endpoints the graph API reports: node, namespace, type, type hash, kind.

    rclpy_probe.py listen --topic /rpp_controller/fuzzy_state --type rpp_msgs/msg/FuzzyPdState
                          [--timeout 10] [--best-effort]

prints the first message received as JSON (``{"message": {...}}``) and exits 0, or exits
1 after ``--timeout`` s without one.
"""
from __future__ import annotations

import argparse
import importlib
import json
import os
import sys
import time


def msg_class(type_name: str):
    pkg, kind, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def endpoint_dicts(infos):
    out = []
    for i in infos:
        out.append({"node": i.node_name, "namespace": i.node_namespace, "type": i.topic_type,
                    "hash": str(i.topic_type_hash), "kind": str(i.endpoint_type.name)})
    return out


def cmd_endpoints(a, rclpy, node) -> int:
    from rclpy.qos import QoSProfile
    keep = []
    for spec in a.topic:
        topic, type_name = spec.split("=", 1)
        cls = msg_class(type_name)
        keep.append(node.create_publisher(cls, topic, QoSProfile(depth=10)))
        keep.append(node.create_subscription(cls, topic, lambda m: None, QoSProfile(depth=10)))
    print("ready", file=sys.stderr, flush=True)
    end = time.monotonic() + a.hold
    while time.monotonic() < end and not (a.until_file and os.path.exists(a.until_file)):
        rclpy.spin_once(node, timeout_sec=0.05)
    res = {"rmw": rclpy.get_rmw_implementation_identifier(), "topics": {}, "raw": {}}
    for spec in a.topic:
        topic = spec.split("=", 1)[0]
        res["topics"][topic] = (endpoint_dicts(node.get_publishers_info_by_topic(topic))
                                + endpoint_dicts(node.get_subscriptions_info_by_topic(topic)))
    for raw in a.raw_topic:
        res["raw"][raw] = (endpoint_dicts(node.get_publishers_info_by_topic(raw, no_mangle=True))
                           + endpoint_dicts(node.get_subscriptions_info_by_topic(raw, no_mangle=True)))
    print(json.dumps(res), flush=True)
    return 0


def cmd_listen(a, rclpy, node) -> int:
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosidl_runtime_py import message_to_ordereddict
    got = []
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT if a.best_effort
                     else ReliabilityPolicy.RELIABLE)
    node.create_subscription(msg_class(a.type), a.topic, got.append, qos)
    print("ready", file=sys.stderr, flush=True)
    end = time.monotonic() + a.timeout
    while not got and time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    if not got:
        print(f"no {a.type} on {a.topic} within {a.timeout} s", file=sys.stderr)
        return 1
    print(json.dumps({"rmw": rclpy.get_rmw_implementation_identifier(),
                      "message": message_to_ordereddict(got[0])}, default=str), flush=True)
    return 0


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    e = sub.add_parser("endpoints")
    e.add_argument("--topic", action="append", default=[])
    e.add_argument("--raw-topic", action="append", default=[])
    e.add_argument("--hold", type=float, default=60.0)
    e.add_argument("--until-file", default=None)
    li = sub.add_parser("listen")
    li.add_argument("--topic", required=True)
    li.add_argument("--type", required=True)
    li.add_argument("--timeout", type=float, default=10.0)
    li.add_argument("--best-effort", action="store_true")
    a = p.parse_args()
    import rclpy
    rclpy.init()
    node = rclpy.create_node("rpp_probe")
    try:
        return cmd_endpoints(a, rclpy, node) if a.cmd == "endpoints" else cmd_listen(a, rclpy, node)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
