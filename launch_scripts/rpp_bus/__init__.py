"""rpp_bus: talk to the rpp_control nodes from Python, with rclpy or plain cyclonedds.

* ``msgdefs`` — parses the vendored ``.msg`` files (``msgs/``) and builds cyclonedds
  ``IdlStruct`` classes with ROS 2 DDS type names from them.
* ``bus`` — ``Bus(node_name, namespace, domain_id)``: publishers, subscriptions,
  ``wait_for_matched``, ``spin_once``, ``make``; rclpy when importable, else cyclonedds.

Topic and type names follow the bus contract in the README (see docs of the scripts in
``launch_scripts/``).
"""
from . import msgdefs
from .bus import (Bus, BusError, Publisher, Subscription, available_backends, dds_topic_name,
                  env_domain_id, float_to_time, localhost_only_requested, loopback_config_xml,
                  make, normalize_namespace, resolve_name, time_to_float, to_dict)

# Topic names (relative to the node namespace) and types of the rpp_control bus.
TOPICS = {
    "joint_states": "sensor_msgs/msg/JointState",
    "joint_commands": "sensor_msgs/msg/JointState",
    "rpp_controller/joint_trajectory": "trajectory_msgs/msg/JointTrajectory",
    "rpp_controller/controller_state": "control_msgs/msg/JointTrajectoryControllerState",
    "rpp_controller/fuzzy_state": "rpp_msgs/msg/FuzzyPdState",
    "rpp_controller/adaptive_state": "rpp_msgs/msg/AdaptiveState",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
    "/clock": "rosgraph_msgs/msg/Clock",
}

__all__ = ["msgdefs", "Bus", "BusError", "Publisher", "Subscription", "available_backends",
           "dds_topic_name", "env_domain_id", "float_to_time", "localhost_only_requested",
           "loopback_config_xml", "make", "normalize_namespace", "resolve_name",
           "time_to_float", "to_dict", "TOPICS"]
