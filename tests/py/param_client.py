#!/usr/bin/env python3
"""ROS 2 parameter-service client in rmw_cyclonedds_cpp's request mapping, in plain
cyclonedds Python (no ROS 2 install needed).

rmw_cyclonedds_cpp puts a 16-byte header in front of every request payload -- ``uint64``
client guid (the request writer's instance handle) and ``int64`` sequence number -- and
the server echoes it in front of the reply body; a client keeps only the replies that
carry its own guid and sequence number. The IdlStruct types below model that header as
two leading fields (16 bytes, 8-aligned, so the body's XCDR1 alignment is unchanged).

Reusable from other test scripts::

    import param_client as pc
    pc.list_parameters("/ns/node", prefixes=[], depth=0)  # {"names": [...], "prefixes": [...]}
    pc.get("/ns/node", ["kp"])                           # [12.5]  (None = NOT_SET)
    pc.set("/ns/node", {"kp": 12.5})                     # [{"successful": True, "reason": ""}]
    pc.describe("/ns/node", ["kp"])                      # [{"name": "kp", "type": 3, ...}]
    with pc.ParamClient("/ns/node") as client: ...      # same, one client object

The domain comes from ``ROS_DOMAIN_ID`` (default 0); set ``CYCLONEDDS_URI`` for the network
configuration (the tests use ``tests/py/cyclonedds_lo.xml``: loopback only).

Run as a script it executes a test scenario and prints one line ``RESULT <json>``::

    python3 param_client.py --node /ns/node full      # list/get/set/describe/get_types
    python3 param_client.py --node /ns/node garbage   # malformed set_parameters requests
"""

import argparse
import json
import os
import sys
import time
from dataclasses import dataclass, field

_MISSING = (
    "param_client.py needs the Python package 'cyclonedds' (Eclipse Cyclone DDS "
    "bindings): install it with `pip install cyclonedds`"
)
try:
    from cyclonedds.core import Policy, Qos
    from cyclonedds.domain import DomainParticipant
    from cyclonedds.idl import IdlStruct
    from cyclonedds.idl.types import float64, int64, sequence, uint8, uint32, uint64
    from cyclonedds.pub import DataWriter
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic
    from cyclonedds.util import duration
except ImportError as _exc:  # pragma: no cover - depends on the environment
    if __name__ == "__main__":
        sys.stderr.write(f"{_MISSING} ({_exc})\n")
        sys.exit(3)
    raise ImportError(f"{_MISSING} ({_exc})") from _exc

# rcl_interfaces/msg/ParameterType
NOT_SET, BOOL, INTEGER, DOUBLE, STRING = 0, 1, 2, 3, 4
BYTE_ARRAY, BOOL_ARRAY, INTEGER_ARRAY, DOUBLE_ARRAY, STRING_ARRAY = 5, 6, 7, 8, 9

DEFAULT_TIMEOUT = 10.0

# rmw_qos_profile_services_default: reliable, volatile, keep last 10; XCDR1 like ROS 2.
QOS = Qos(
    Policy.Reliability.Reliable(duration(milliseconds=100)),
    Policy.Durability.Volatile,
    Policy.History.KeepLast(10),
    Policy.DataRepresentation(use_cdrv0_representation=True),
)


# ---- rcl_interfaces/msg (field order = .msg order; CDR is positional) -------------------
@dataclass
class ParameterValue(IdlStruct, typename="rcl_interfaces::msg::dds_::ParameterValue_"):
    type: uint8 = NOT_SET
    bool_value: bool = False
    integer_value: int64 = 0
    double_value: float64 = 0.0
    string_value: str = ""
    byte_array_value: sequence[uint8] = field(default_factory=list)
    bool_array_value: sequence[bool] = field(default_factory=list)
    integer_array_value: sequence[int64] = field(default_factory=list)
    double_array_value: sequence[float64] = field(default_factory=list)
    string_array_value: sequence[str] = field(default_factory=list)


@dataclass
class Parameter(IdlStruct, typename="rcl_interfaces::msg::dds_::Parameter_"):
    name: str = ""
    value: ParameterValue = field(default_factory=ParameterValue)


@dataclass
class SetParametersResult(IdlStruct, typename="rcl_interfaces::msg::dds_::SetParametersResult_"):
    successful: bool = False
    reason: str = ""


@dataclass
class FloatingPointRange(IdlStruct, typename="rcl_interfaces::msg::dds_::FloatingPointRange_"):
    from_value: float64 = 0.0
    to_value: float64 = 0.0
    step: float64 = 0.0


@dataclass
class IntegerRange(IdlStruct, typename="rcl_interfaces::msg::dds_::IntegerRange_"):
    from_value: int64 = 0
    to_value: int64 = 0
    step: int64 = 0


@dataclass
class ParameterDescriptor(IdlStruct, typename="rcl_interfaces::msg::dds_::ParameterDescriptor_"):
    name: str = ""
    type: uint8 = NOT_SET
    description: str = ""
    additional_constraints: str = ""
    read_only: bool = False
    dynamic_typing: bool = False
    floating_point_range: sequence[FloatingPointRange] = field(default_factory=list)
    integer_range: sequence[IntegerRange] = field(default_factory=list)


@dataclass
class ListParametersResult(IdlStruct, typename="rcl_interfaces::msg::dds_::ListParametersResult_"):
    names: sequence[str] = field(default_factory=list)
    prefixes: sequence[str] = field(default_factory=list)


# ---- rcl_interfaces/srv, with the rmw_cyclonedds header (client_guid, seq) --------------
def _srv(name):
    return f"rcl_interfaces::srv::dds_::{name}"


@dataclass
class ListParameters_Request(IdlStruct, typename=_srv("ListParameters_Request_")):
    client_guid: uint64 = 0
    seq: int64 = 0
    prefixes: sequence[str] = field(default_factory=list)
    depth: uint64 = 0


@dataclass
class ListParameters_Response(IdlStruct, typename=_srv("ListParameters_Response_")):
    client_guid: uint64 = 0
    seq: int64 = 0
    result: ListParametersResult = field(default_factory=ListParametersResult)


@dataclass
class GetParameters_Request(IdlStruct, typename=_srv("GetParameters_Request_")):
    client_guid: uint64 = 0
    seq: int64 = 0
    names: sequence[str] = field(default_factory=list)


@dataclass
class GetParameters_Response(IdlStruct, typename=_srv("GetParameters_Response_")):
    client_guid: uint64 = 0
    seq: int64 = 0
    values: sequence[ParameterValue] = field(default_factory=list)


@dataclass
class GetParameterTypes_Request(IdlStruct, typename=_srv("GetParameterTypes_Request_")):
    client_guid: uint64 = 0
    seq: int64 = 0
    names: sequence[str] = field(default_factory=list)


@dataclass
class GetParameterTypes_Response(IdlStruct, typename=_srv("GetParameterTypes_Response_")):
    client_guid: uint64 = 0
    seq: int64 = 0
    types: sequence[uint8] = field(default_factory=list)


@dataclass
class SetParameters_Request(IdlStruct, typename=_srv("SetParameters_Request_")):
    client_guid: uint64 = 0
    seq: int64 = 0
    parameters: sequence[Parameter] = field(default_factory=list)


@dataclass
class SetParameters_Response(IdlStruct, typename=_srv("SetParameters_Response_")):
    client_guid: uint64 = 0
    seq: int64 = 0
    results: sequence[SetParametersResult] = field(default_factory=list)


@dataclass
class SetParametersAtomically_Request(IdlStruct, typename=_srv("SetParametersAtomically_Request_")):
    client_guid: uint64 = 0
    seq: int64 = 0
    parameters: sequence[Parameter] = field(default_factory=list)


@dataclass
class SetParametersAtomically_Response(
    IdlStruct, typename=_srv("SetParametersAtomically_Response_")
):
    client_guid: uint64 = 0
    seq: int64 = 0
    result: SetParametersResult = field(default_factory=SetParametersResult)


@dataclass
class DescribeParameters_Request(IdlStruct, typename=_srv("DescribeParameters_Request_")):
    client_guid: uint64 = 0
    seq: int64 = 0
    names: sequence[str] = field(default_factory=list)


@dataclass
class DescribeParameters_Response(IdlStruct, typename=_srv("DescribeParameters_Response_")):
    client_guid: uint64 = 0
    seq: int64 = 0
    descriptors: sequence[ParameterDescriptor] = field(default_factory=list)


SERVICES = {
    "list_parameters": (ListParameters_Request, ListParameters_Response),
    "get_parameters": (GetParameters_Request, GetParameters_Response),
    "get_parameter_types": (GetParameterTypes_Request, GetParameterTypes_Response),
    "set_parameters": (SetParameters_Request, SetParameters_Response),
    "set_parameters_atomically": (SetParametersAtomically_Request, SetParametersAtomically_Response),
    "describe_parameters": (DescribeParameters_Request, DescribeParameters_Response),
}


# ---- Python values <-> ParameterValue ----------------------------------------------------
def to_parameter_value(value):
    """A Python value as a ParameterValue (a ParameterValue passes through unchanged)."""
    if isinstance(value, ParameterValue):
        return value
    if value is None:
        return ParameterValue(type=NOT_SET)
    if isinstance(value, bool):
        return ParameterValue(type=BOOL, bool_value=value)
    if isinstance(value, int):
        return ParameterValue(type=INTEGER, integer_value=value)
    if isinstance(value, float):
        return ParameterValue(type=DOUBLE, double_value=value)
    if isinstance(value, str):
        return ParameterValue(type=STRING, string_value=value)
    if isinstance(value, (bytes, bytearray)):
        return ParameterValue(type=BYTE_ARRAY, byte_array_value=list(value))
    if isinstance(value, (list, tuple)) and value:
        items = list(value)
        if all(isinstance(v, bool) for v in items):
            return ParameterValue(type=BOOL_ARRAY, bool_array_value=items)
        if all(isinstance(v, int) and not isinstance(v, bool) for v in items):
            return ParameterValue(type=INTEGER_ARRAY, integer_array_value=items)
        if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in items):
            return ParameterValue(type=DOUBLE_ARRAY, double_array_value=[float(v) for v in items])
        if all(isinstance(v, str) for v in items):
            return ParameterValue(type=STRING_ARRAY, string_array_value=items)
    raise TypeError(f"cannot infer a parameter type for {value!r}; pass a ParameterValue")


def from_parameter_value(value):
    """The Python value of a ParameterValue (None for NOT_SET or an unknown type)."""
    return {
        BOOL: lambda v: v.bool_value,
        INTEGER: lambda v: v.integer_value,
        DOUBLE: lambda v: v.double_value,
        STRING: lambda v: v.string_value,
        BYTE_ARRAY: lambda v: bytes(v.byte_array_value),
        BOOL_ARRAY: lambda v: list(v.bool_array_value),
        INTEGER_ARRAY: lambda v: list(v.integer_array_value),
        DOUBLE_ARRAY: lambda v: list(v.double_array_value),
        STRING_ARRAY: lambda v: list(v.string_array_value),
    }.get(value.type, lambda v: None)(value)


def _parameters(params):
    items = params.items() if isinstance(params, dict) else params
    return [Parameter(name=name, value=to_parameter_value(value)) for name, value in items]


def _result(r):
    return {"successful": bool(r.successful), "reason": r.reason}


def _descriptor(d):
    return {
        "name": d.name,
        "type": int(d.type),
        "description": d.description,
        "additional_constraints": d.additional_constraints,
        "read_only": bool(d.read_only),
        "dynamic_typing": bool(d.dynamic_typing),
    }


def domain_id():
    return int(os.environ.get("ROS_DOMAIN_ID", "0"))


class ServiceTimeout(TimeoutError):
    pass


class ParamClient:
    """Parameter-service client for one node, Cyclone request mapping."""

    def __init__(self, node_fqn, domain=None, participant=None, timeout=DEFAULT_TIMEOUT, poll_s=0.01):
        self.node = "/" + node_fqn.strip("/")
        self.timeout = timeout
        # how often a reply is looked for (s): the resolution of a measured round trip
        self.poll_s = poll_s
        self.participant = participant or DomainParticipant(domain_id() if domain is None else domain)
        self._endpoints = {}
        self._seq = 0

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self):
        self._endpoints.clear()

    def _endpoint(self, srv):
        if srv not in self._endpoints:
            req_t, resp_t = SERVICES[srv]
            dp = self.participant
            name = f"{self.node}/{srv}"
            writer = DataWriter(dp, Topic(dp, f"rq{name}Request", req_t), qos=QOS)
            reader = DataReader(dp, Topic(dp, f"rr{name}Reply", resp_t), qos=QOS)
            self._endpoints[srv] = (writer, reader)
        return self._endpoints[srv]

    def wait_for_service(self, srv, timeout=None):
        """True once a request reader and a reply writer of `srv` are matched."""
        writer, reader = self._endpoint(srv)
        deadline = time.monotonic() + (self.timeout if timeout is None else timeout)
        while time.monotonic() < deadline:
            if (
                writer.get_publication_matched_status().current_count > 0
                and reader.get_subscription_matched_status().current_count > 0
            ):
                return True
            time.sleep(0.05)
        return False

    def call(self, srv, timeout=None, **fields):
        """Send one request of service `srv` and return its reply (header fields included)."""
        timeout = self.timeout if timeout is None else timeout
        if not self.wait_for_service(srv, timeout):
            raise ServiceTimeout(f"service {self.node}/{srv} not available")
        writer, reader = self._endpoint(srv)
        req_t, resp_t = SERVICES[srv]
        self._seq += 1
        seq = self._seq
        # What rmw_cyclonedds_cpp puts in the header: the request writer's instance handle
        # (the Python binding returns it as a signed integer).
        guid = writer.instance_handle & 0xFFFFFFFFFFFFFFFF
        request = req_t(client_guid=guid, seq=seq, **fields)
        writer.write(request)
        start = time.monotonic()
        deadline = start + timeout
        resent = False
        while time.monotonic() < deadline:
            for reply in reader.take(N=16):
                if isinstance(reply, resp_t) and reply.client_guid == guid and reply.seq == seq:
                    return reply
            # one resend of the same request (same seq; the parameter services are
            # idempotent) if a sample was lost on this loaded VM — seen once in CI
            if not resent and time.monotonic() - start > timeout / 2:
                writer.write(request)
                resent = True
            time.sleep(self.poll_s)
        raise ServiceTimeout(f"no reply from {self.node}/{srv} (seq {seq})")

    def list_parameters(self, prefixes=(), depth=0):
        r = self.call("list_parameters", prefixes=list(prefixes), depth=depth).result
        return {"names": list(r.names), "prefixes": list(r.prefixes)}

    def get_parameters(self, names):
        r = self.call("get_parameters", names=list(names))
        return [from_parameter_value(v) for v in r.values]

    def get_parameter_types(self, names):
        return [int(t) for t in self.call("get_parameter_types", names=list(names)).types]

    def set_parameters(self, params):
        r = self.call("set_parameters", parameters=_parameters(params))
        return [_result(x) for x in r.results]

    def set_parameters_atomically(self, params):
        return _result(self.call("set_parameters_atomically", parameters=_parameters(params)).result)

    def describe_parameters(self, names):
        r = self.call("describe_parameters", names=list(names))
        return [_descriptor(d) for d in r.descriptors]


_clients = {}


def client(node_fqn, domain=None):
    """A cached ParamClient for `node_fqn` (one DomainParticipant per domain)."""
    domain = domain_id() if domain is None else domain
    key = (node_fqn, domain)
    if key not in _clients:
        same_domain = [c for (_, d), c in _clients.items() if d == domain]
        dp = same_domain[0].participant if same_domain else None
        _clients[key] = ParamClient(node_fqn, domain=domain, participant=dp)
    return _clients[key]


def list_parameters(node_fqn, prefixes=(), depth=0):
    return client(node_fqn).list_parameters(prefixes, depth)


def get(node_fqn, names):
    return client(node_fqn).get_parameters(names)


def get_types(node_fqn, names):
    return client(node_fqn).get_parameter_types(names)


def set(node_fqn, params):  # noqa: A001 - the name the other test scripts use
    return client(node_fqn).set_parameters(params)


def set_atomically(node_fqn, params):
    return client(node_fqn).set_parameters_atomically(params)


def describe(node_fqn, names):
    return client(node_fqn).describe_parameters(names)


# ---- test scenarios --------------------------------------------------------------------
def scenario_full(node):
    c = client(node)
    out = {"participant_guid": str(c.participant.guid).replace("-", "")}
    out["list_all"] = c.list_parameters()
    out["list_depth1"] = c.list_parameters(depth=1)
    out["list_limits"] = c.list_parameters(prefixes=["limits"])
    out["list_limits_depth1"] = c.list_parameters(prefixes=["limits"], depth=1)
    out["get_before"] = c.get_parameters(["kp", "frame_id", "limits.max_position", "nope"])
    out["set_ok"] = c.set_parameters({"kp": 12.5})
    out["set_negative"] = c.set_parameters({"kp": -1.0})
    out["set_undeclared"] = c.set_parameters({"nope": 1})
    out["get_after"] = c.get_parameters(["kp"])
    out["atomic_refused"] = c.set_parameters_atomically({"frame_id": "tool0", "kp": -3.0})
    out["get_after_atomic_refused"] = c.get_parameters(["kp", "frame_id"])
    out["atomic_ok"] = c.set_parameters_atomically({"frame_id": "tool0", "limits.soft.margin": 0.2})
    out["get_after_atomic_ok"] = c.get_parameters(["frame_id", "limits.soft.margin"])
    out["describe"] = c.describe_parameters(["kp", "frame_id", "limits.max_position", "nope"])
    out["types"] = c.get_parameter_types(["kp", "frame_id", "limits.max_position", "nope"])
    return out


# Malformed set_parameters requests, each a struct with SetParameters_Request_'s type
# name but another layout. Each goes through its own participant (a participant cannot
# hold two types of one name).
@dataclass
class _Truncated(IdlStruct, typename=_srv("SetParameters_Request_")):
    client_guid: uint32 = 0  # 4 bytes: shorter than the 16-byte header


@dataclass
class _BadCount(IdlStruct, typename=_srv("SetParameters_Request_")):
    client_guid: uint64 = 0
    seq: int64 = 0
    count: uint32 = 1000  # claims 1000 parameters, carries none


@dataclass
class _Trailing(IdlStruct, typename=_srv("SetParameters_Request_")):
    client_guid: uint64 = 0
    seq: int64 = 0
    parameters: sequence[Parameter] = field(default_factory=list)
    junk: uint64 = 0xDEADBEEFDEADBEEF  # 8 bytes after a valid body


@dataclass
class _NoHeader(IdlStruct, typename=_srv("SetParameters_Request_")):
    parameters: sequence[Parameter] = field(default_factory=list)  # Fast DDS layout


def _kp(value):
    return [Parameter(name="kp", value=ParameterValue(type=DOUBLE, double_value=value))]


def scenario_garbage(node, wait_replies=1.5):
    guid = 0x0123456789ABCDEF
    cases = [
        ("truncated", _Truncated(client_guid=0x01234567)),
        ("bad_count", _BadCount(client_guid=guid, seq=1)),
        ("trailing", _Trailing(client_guid=guid, seq=2, parameters=_kp(99.0))),
        ("no_header", _NoHeader(parameters=_kp(98.0))),
    ]
    out = {}
    for name, sample in cases:
        dp = DomainParticipant(domain_id())
        writer = DataWriter(dp, Topic(dp, f"rq{node}/set_parametersRequest", type(sample)), qos=QOS)
        reader = DataReader(
            dp, Topic(dp, f"rr{node}/set_parametersReply", SetParameters_Response), qos=QOS
        )
        deadline = time.monotonic() + DEFAULT_TIMEOUT
        while time.monotonic() < deadline and (
            writer.get_publication_matched_status().current_count == 0
            or reader.get_subscription_matched_status().current_count == 0
        ):
            time.sleep(0.05)
        matched = writer.get_publication_matched_status().current_count > 0
        writer.write(sample)
        replies = 0
        end = time.monotonic() + wait_replies
        while time.monotonic() < end:
            replies += sum(1 for r in reader.take(N=16) if isinstance(r, SetParameters_Response))
            time.sleep(0.02)
        out[name] = {"matched": matched, "replies": replies}
        del reader, writer, dp
    # The node must still answer well-formed requests afterwards.
    out["get_after"] = client(node).get_parameters(["kp"])
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--node", required=True, help="fully qualified node name, e.g. /ns/node")
    ap.add_argument("scenario", choices=["full", "garbage"])
    args = ap.parse_args()
    node = "/" + args.node.strip("/")
    scenario = {"full": scenario_full, "garbage": scenario_garbage}[args.scenario]
    try:
        out = scenario(node)
    except ServiceTimeout as e:
        print("RESULT " + json.dumps({"error": str(e)}), flush=True)
        return 2
    print("RESULT " + json.dumps(out), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
