"""A ``control_msgs/action/FollowJointTrajectory`` client for the user scripts, on either bus
backend: rclpy's ``ActionClient`` when the bus runs on rclpy, else the Cyclone DDS peer
speaking the action as ``rmw_cyclonedds_cpp`` does — its three services' requests and replies
carry the Cyclone request header (client guid, sequence number) before the body, the
feedback and status are plain topics. The layouts come from the vendored ``.action`` file
(``msgs/ros2_std/control_msgs/action/FollowJointTrajectory.action``) through ``msgdefs``.

    client = FollowJointTrajectoryClient(bus, "/rpp_controller/follow_joint_trajectory")
    client.wait_for_server(10.0)
    handle = client.send_goal(goal_fields, feedback=lambda f: ...)
    status, error_code, error_string = client.get_result(handle, timeout=30.0)
"""
from __future__ import annotations

import os
import threading
import time
from typing import Any, Callable, Dict, Optional, Tuple

from . import msgdefs

ACTION_FILE = msgdefs.MSGS_DIR / "ros2_std" / "control_msgs" / "action" / "FollowJointTrajectory.action"
PKG, NAME = "control_msgs", "FollowJointTrajectory"
# the Cyclone request header rmw_cyclonedds_cpp puts before every request and reply body
HEADER = "uint64 client_guid\nint64 sequence_number\n"
STATUS_TEXT = {0: "UNKNOWN", 1: "ACCEPTED", 2: "EXECUTING", 3: "CANCELING", 4: "SUCCEEDED", 5: "CANCELED",
               6: "ABORTED"}


def _sections(text: str):
    parts, cur = [], []
    for line in text.splitlines():
        if line.strip() == "---":
            parts.append("\n".join(cur))
            cur = []
        else:
            cur.append(line)
    parts.append("\n".join(cur))
    return parts


class _Types:
    """cyclonedds classes of the action's endpoint types (built once per process)."""
    _built: Optional["_Types"] = None

    def __init__(self):
        lib = msgdefs.default_library()
        goal, result, feedback = _sections(ACTION_FILE.read_text(encoding="utf-8"))

        # internal names without `_` (the .msg grammar's), the DDS names rosidl gives them
        def spec(internal: str, dds: str, text: str, ns: str = "action", pkg: str = PKG):
            s = msgdefs.parse_msg(text, pkg, internal)
            s.dds_override = f"{pkg}::{ns}::dds_::{dds}_"
            lib._specs[(pkg, internal)] = s
            return lib.idl_class(f"{pkg}/{internal}")

        self.goal = spec("FjtGoal", f"{NAME}_Goal", goal)
        spec("FjtResult", f"{NAME}_Result", result)
        spec("FjtFeedback", f"{NAME}_Feedback", feedback)
        self.send_rq = spec("FjtSendGoalRequest", f"{NAME}_SendGoal_Request",
                            HEADER + "unique_identifier_msgs/UUID goal_id\nFjtGoal goal")
        self.send_rr = spec("FjtSendGoalResponse", f"{NAME}_SendGoal_Response",
                            HEADER + "bool accepted\nbuiltin_interfaces/Time stamp")
        self.result_rq = spec("FjtGetResultRequest", f"{NAME}_GetResult_Request",
                              HEADER + "unique_identifier_msgs/UUID goal_id")
        self.result_rr = spec("FjtGetResultResponse", f"{NAME}_GetResult_Response",
                              HEADER + "int8 status\nFjtResult result")
        self.feedback = spec("FjtFeedbackMessage", f"{NAME}_FeedbackMessage",
                             "unique_identifier_msgs/UUID goal_id\nFjtFeedback feedback")
        self.cancel_rq = spec("CancelGoalRequest", "CancelGoal_Request", HEADER + "action_msgs/GoalInfo goal_info",
                              "srv", "action_msgs")
        self.cancel_rr = spec("CancelGoalResponse", "CancelGoal_Response",
                              HEADER + "int8 return_code\naction_msgs/GoalInfo[] goals_canceling", "srv", "action_msgs")
        self.status = lib.idl_class("action_msgs/msg/GoalStatusArray")

    @classmethod
    def get(cls) -> "_Types":
        if cls._built is None:
            cls._built = cls()
        return cls._built


class Handle:
    def __init__(self, goal_id: bytes, accepted: bool, impl: Any = None):
        self.goal_id, self.accepted, self.impl = goal_id, accepted, impl


class FollowJointTrajectoryClient:
    def __init__(self, bus, action: str):
        self.bus, self.action = bus, action
        self._impl = _RclpyImpl(bus, action) if bus.backend == "rclpy" else _CycloneImpl(bus, action)

    def wait_for_server(self, timeout: float) -> bool:
        return self._impl.wait_for_server(timeout)

    def send_goal(self, fields: Dict[str, Any], feedback: Optional[Callable[[Any], None]] = None,
                  timeout: float = 10.0) -> Optional[Handle]:
        """Send a goal (``fields`` of ``FollowJointTrajectory_Goal`` as a dict of plain values);
        None if no answer came within ``timeout``."""
        return self._impl.send_goal(fields, feedback, timeout)

    def get_result(self, handle: Handle, timeout: float) -> Optional[Tuple[int, int, str]]:
        """``(status, error_code, error_string)`` once the goal ended; None on timeout."""
        return self._impl.get_result(handle, timeout)

    def cancel(self, handle: Handle, timeout: float = 5.0) -> Optional[int]:
        return self._impl.cancel(handle, timeout)

    def request_result(self, handle: Handle) -> None:
        """Ask for the result without waiting ([`poll_result`] then, while spinning the bus)."""
        self._impl.request_result(handle)

    def poll_result(self, handle: Handle) -> Optional[Tuple[int, int, str]]:
        """The result asked for by [`request_result`], once it came (feedback is delivered
        meanwhile); never blocks."""
        return self._impl.poll_result(handle)


# ----------------------------------------------------------------------------------------


class _CycloneImpl:
    def __init__(self, bus, action: str):
        from cyclonedds.core import Policy, Qos
        from cyclonedds.pub import DataWriter
        from cyclonedds.sub import DataReader
        from cyclonedds.util import duration
        self.t = _Types.get()
        self.bus = bus
        dom = bus._backend.domain
        fqn = bus.resolve(action)
        qos = Qos(Policy.Reliability.Reliable(duration(milliseconds=100)), Policy.Durability.Volatile,
                  Policy.History.KeepLast(10), Policy.DataRepresentation(use_cdrv0_representation=True))
        status_qos = Qos(Policy.Reliability.Reliable(duration(milliseconds=100)), Policy.Durability.TransientLocal,
                         Policy.History.KeepLast(1), Policy.DataRepresentation(use_cdrv0_representation=True))

        def service(part: str, rq: type, rr: type):
            w = DataWriter(dom.participant, dom.topic(f"rq{fqn}/_action/{part}Request", rq), qos=qos)
            r = DataReader(dom.participant, dom.topic(f"rr{fqn}/_action/{part}Reply", rr), qos=qos)
            return w, r

        self.send = service("send_goal", self.t.send_rq, self.t.send_rr)
        self.result = service("get_result", self.t.result_rq, self.t.result_rr)
        self.cancel_ep = service("cancel_goal", self.t.cancel_rq, self.t.cancel_rr)
        self.feedback_r = DataReader(dom.participant, dom.topic(f"rt{fqn}/_action/feedback", self.t.feedback), qos=qos)
        self.status_r = DataReader(dom.participant, dom.topic(f"rt{fqn}/_action/status", self.t.status),
                                   qos=status_qos)
        self.guid = int.from_bytes(os.urandom(8), "little")
        self.seq = 0
        self.lock = threading.Lock()

    def _all(self):
        return [self.send, self.result, self.cancel_ep]

    def wait_for_server(self, timeout: float) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            ok = all(w.get_publication_matched_status().current_count > 0
                     and r.get_subscription_matched_status().current_count > 0 for w, r in self._all())
            ok = ok and self.feedback_r.get_subscription_matched_status().current_count > 0
            if ok:
                time.sleep(0.2)    # the server's side of the match, too
                return True
            time.sleep(0.02)
        return False

    def _call(self, ep, cls, timeout: float, **fields):
        w, r = ep
        with self.lock:
            self.seq += 1
            seq = self.seq
        w.write(cls(client_guid=self.guid, sequence_number=seq, **fields))
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            for s in r.take(N=16):
                if getattr(s, "client_guid", None) == self.guid and s.sequence_number == seq:
                    return s
            self._pump_feedback()
            time.sleep(0.005)
        return None

    def _pump_feedback(self):
        cb = getattr(self, "_feedback_cb", None)
        for s in self.feedback_r.take(N=64):
            if cb is not None and bytes(s.goal_id.uuid) == getattr(self, "_goal_id", None):
                cb(s.feedback)

    def send_goal(self, fields, feedback, timeout):
        goal_id = os.urandom(16)
        goal = _make(self.t.goal, fields)
        uuid = msgdefs.idl_class("unique_identifier_msgs/msg/UUID")(uuid=list(goal_id))
        self._goal_id, self._feedback_cb = goal_id, feedback
        rr = self._call(self.send, self.t.send_rq, timeout, goal_id=uuid, goal=goal)
        return None if rr is None else Handle(goal_id, bool(rr.accepted))

    def get_result(self, handle, timeout):
        uuid = msgdefs.idl_class("unique_identifier_msgs/msg/UUID")(uuid=list(handle.goal_id))
        rr = self._call(self.result, self.t.result_rq, timeout, goal_id=uuid)
        self._pump_feedback()
        return None if rr is None else (int(rr.status), int(rr.result.error_code), rr.result.error_string)

    def request_result(self, handle):
        uuid = msgdefs.idl_class("unique_identifier_msgs/msg/UUID")(uuid=list(handle.goal_id))
        with self.lock:
            self.seq += 1
            handle.result_seq = self.seq
        self.result[0].write(self.t.result_rq(client_guid=self.guid, sequence_number=handle.result_seq, goal_id=uuid))

    def poll_result(self, handle):
        self._pump_feedback()
        for s in self.result[1].take(N=16):
            if getattr(s, "client_guid", None) == self.guid and s.sequence_number == getattr(handle, "result_seq", -1):
                handle.result = (int(s.status), int(s.result.error_code), s.result.error_string)
        return getattr(handle, "result", None)

    def cancel(self, handle, timeout):
        info = msgdefs.idl_class("action_msgs/msg/GoalInfo")(
            goal_id=msgdefs.idl_class("unique_identifier_msgs/msg/UUID")(uuid=list(handle.goal_id)))
        rr = self._call(self.cancel_ep, self.t.cancel_rq, timeout, goal_info=info)
        return None if rr is None else int(rr.return_code)


def _make(cls: type, fields: Dict[str, Any]) -> Any:
    """An instance of the msgdefs class ``cls`` from plain values (dicts for nested types,
    lists of dicts for sequences of them)."""
    spec = cls.__msg_spec__
    kw = {}
    for f in spec.fields:
        if f.name not in fields:
            continue
        v = fields[f.name]
        if not f.type.is_builtin:
            sub = msgdefs.idl_class(f.type.base) if "/" in f.type.base else msgdefs.idl_class(f"{spec.package}/{f.type.base}")
            v = [_make(sub, x) if isinstance(x, dict) else x for x in v] if f.type.is_array else \
                (_make(sub, v) if isinstance(v, dict) else v)
        kw[f.name] = v
    return cls(**kw)


# ----------------------------------------------------------------------------------------


def _fill(msg: Any, fields: Dict[str, Any]) -> None:
    """Set an rclpy message's fields from plain values (dicts for nested messages, lists of
    dicts for sequences of them)."""
    import importlib
    types = msg.get_fields_and_field_types()
    for k, v in fields.items():
        if isinstance(v, dict):
            _fill(getattr(msg, k), v)
        elif isinstance(v, list) and v and isinstance(v[0], dict):
            t = types[k]
            pkg, name = t[t.index("<") + 1:t.rindex(">")].split(",")[0].split("/")
            cls = getattr(importlib.import_module(f"{pkg}.msg"), name)
            items = []
            for x in v:
                m = cls()
                _fill(m, x)
                items.append(m)
            setattr(msg, k, items)
        else:
            setattr(msg, k, v)


class _RclpyImpl:
    def __init__(self, bus, action: str):
        from control_msgs.action import FollowJointTrajectory
        from rclpy.action import ActionClient
        self.bus = bus
        self.FJT = FollowJointTrajectory
        self.client = ActionClient(bus._backend.node, FollowJointTrajectory, bus.resolve(action))

    def _wait(self, fut, timeout):
        end = time.monotonic() + timeout
        while not fut.done() and time.monotonic() < end:
            self.bus.spin_for(0.01)
        return fut.result() if fut.done() else None

    def wait_for_server(self, timeout: float) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if self.client.server_is_ready():
                return True
            self.bus.spin_for(0.05)
        return False

    def send_goal(self, fields, feedback, timeout):
        goal = self.FJT.Goal()
        _fill(goal, fields)
        cb = (lambda m: feedback(m.feedback)) if feedback else None
        h = self._wait(self.client.send_goal_async(goal, feedback_callback=cb), timeout)
        return None if h is None else Handle(bytes(h.goal_id.uuid), bool(h.accepted), h)

    def get_result(self, handle, timeout):
        r = self._wait(handle.impl.get_result_async(), timeout)
        return None if r is None else (int(r.status), int(r.result.error_code), r.result.error_string)

    def cancel(self, handle, timeout):
        r = self._wait(handle.impl.cancel_goal_async(), timeout)
        return None if r is None else int(r.return_code)

    def request_result(self, handle):
        handle.future = handle.impl.get_result_async()

    def poll_result(self, handle):
        f = getattr(handle, "future", None)
        if f is None or not f.done():
            return None
        r = f.result()
        return int(r.status), int(r.result.error_code), r.result.error_string
