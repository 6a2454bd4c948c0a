"""A tiny publish/subscribe façade over rclpy or, where rclpy is absent, cyclonedds.

    from rpp_bus import Bus
    with Bus("my_script", namespace="/arm") as bus:
        states = []
        sub = bus.subscription("joint_states", "sensor_msgs/msg/JointState", states)
        pub = bus.publisher("rpp_controller/joint_trajectory", "trajectory_msgs/msg/JointTrajectory")
        bus.wait_for_matched(pub, timeout=5.0)
        pub.publish(bus.make("trajectory_msgs/msg/JointTrajectory", joint_names=["d2"],
                             points=[{"positions": [0.5]}]))
        bus.spin_once(0.1)          # delivers received samples to callbacks / queues

Backends
* ``rclpy`` (a sourced ROS 2 install): real ROS message classes (``from sensor_msgs.msg
  import JointState``), a real node, ROS names; the RMW chosen by ``RMW_IMPLEMENTATION``.
* ``cyclonedds`` (PyPI ``cyclonedds``, no ROS needed): classes generated from the
  vendored ``.msg`` files (``msgdefs``) with ROS 2's DDS type names, DDS topics
  ``"rt" + fully resolved name`` — what every ROS 2 RMW uses, so ``ros2 topic echo``
  and the Rust nodes (ros2-client) see them. No node appears in ``ros2 node list``.

``backend="auto"`` (default; or ``$RPP_BUS_BACKEND``) tries rclpy and falls back to
cyclonedds. The domain is ``domain_id`` or ``$ROS_DOMAIN_ID`` (default 0). With
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` (or ``OFF``) or ``ROS_LOCALHOST_ONLY=1``, and
no ``CYCLONEDDS_URI`` set, the cyclonedds participant is kept on the loopback interface
with a generated configuration (no multicast, unicast peer 127.0.0.1, plus
``$ROS_STATIC_PEERS``). DDS builtin topics are never read (cyclonedds' Python binding
crashed reading them).
"""
from __future__ import annotations

import importlib
import math
import os
import re
import sys
import threading
import time
from typing import Any, Callable, Dict, List, Optional, Tuple, Union

from . import msgdefs

__all__ = [
    "Bus", "Publisher", "Subscription", "BusError", "resolve_name", "dds_topic_name",
    "normalize_namespace", "make", "to_dict", "time_to_float", "float_to_time",
    "available_backends", "loopback_config_xml", "localhost_only_requested", "env_domain_id",
]


class BusError(RuntimeError):
    pass


# ----------------------------------------------------------------------------------------
# names (the rcl rules, minus remapping)

_TOKEN_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


def normalize_namespace(namespace: Optional[str]) -> str:
    """``None``/``""``/``"/"`` -> ``"/"``; ``"arm"``/``"/arm/"`` -> ``"/arm"``."""
    ns = (namespace or "/").strip()
    if not ns.startswith("/"):
        ns = "/" + ns
    if len(ns) > 1:
        ns = ns.rstrip("/")
    if ns != "/":
        for tok in ns[1:].split("/"):
            if not _TOKEN_RE.match(tok):
                raise BusError(f"invalid namespace {namespace!r}: bad token {tok!r}")
    return ns


def resolve_name(name: str, namespace: str = "/", node_name: Optional[str] = None) -> str:
    """Fully resolve a ROS topic name.

    ``"joint_states"`` in ``/arm`` -> ``/arm/joint_states``; ``"/diagnostics"`` stays;
    ``"rpp_controller/joint_trajectory"`` in ``/arm`` -> ``/arm/rpp_controller/joint_trajectory``;
    ``"~/x"`` -> ``/arm/<node_name>/x``; ``{node}`` and ``{ns}`` are substituted.
    """
    ns = normalize_namespace(namespace)
    if not isinstance(name, str) or not name.strip():
        raise BusError(f"invalid topic name {name!r}: empty")
    n = name.strip()
    if "{node}" in n:
        if not node_name:
            raise BusError(f"topic {name!r} uses {{node}} but no node name is known")
        n = n.replace("{node}", node_name)
    n = n.replace("{ns}", ns.rstrip("/") if ns != "/" else "").replace("{namespace}", ns.rstrip("/") if ns != "/" else "")
    if n == "~" or n.startswith("~/"):
        if not node_name:
            raise BusError(f"private topic {name!r} needs a node name")
        base = (ns.rstrip("/") + "/" + node_name) if ns != "/" else "/" + node_name
        n = base + n[1:]
    elif not n.startswith("/"):
        n = (ns if ns == "/" else ns + "/") + n
    if n.endswith("/") or "//" in n:
        raise BusError(f"invalid topic name {name!r}")
    for tok in n[1:].split("/"):
        if not _TOKEN_RE.match(tok):
            raise BusError(f"invalid topic name {name!r}: bad token {tok!r}")
    return n


def dds_topic_name(name: str, namespace: str = "/", node_name: Optional[str] = None) -> str:
    """The DDS topic ROS 2 uses for a topic: ``"rt" + resolve_name(...)``."""
    return "rt" + resolve_name(name, namespace, node_name)


# ----------------------------------------------------------------------------------------
# environment

def env_domain_id(domain_id: Optional[int] = None) -> int:
    if domain_id is None:
        raw = os.environ.get("ROS_DOMAIN_ID", "").strip()
        if not raw:
            return 0
        try:
            domain_id = int(raw)
        except ValueError:
            raise BusError(f"ROS_DOMAIN_ID={raw!r} is not an integer") from None
    if not 0 <= int(domain_id) <= 232:
        raise BusError(f"domain id {domain_id} out of range 0..232")
    return int(domain_id)


def localhost_only_requested() -> bool:
    rng = os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "").strip().upper()
    if rng in ("LOCALHOST", "OFF"):
        return True
    return os.environ.get("ROS_LOCALHOST_ONLY", "").strip() == "1"


def loopback_config_xml(extra_peers: Optional[List[str]] = None) -> str:
    """Cyclone DDS configuration that keeps a participant on the loopback interface."""
    lo = "lo0" if sys.platform == "darwin" else "lo"
    peers = ["127.0.0.1"] + [p for p in (extra_peers or []) if p and p != "127.0.0.1"]
    peer_xml = "".join(f'<Peer address="{p}"/>' for p in peers)
    return (
        '<CycloneDDS xmlns="https://cdds.io/config"><Domain Id="any">'
        f'<General><Interfaces><NetworkInterface name="{lo}"/></Interfaces>'
        '<AllowMulticast>false</AllowMulticast></General>'
        f'<Discovery><ParticipantIndex>auto</ParticipantIndex><Peers>{peer_xml}</Peers></Discovery>'
        '</Domain></CycloneDDS>')


def _static_peers() -> List[str]:
    return [p.strip() for p in os.environ.get("ROS_STATIC_PEERS", "").split(";") if p.strip()]


# ----------------------------------------------------------------------------------------
# messages, independent of the backend

def time_to_float(t: Any) -> float:
    """builtin_interfaces Time/Duration (object or dict) -> seconds."""
    if isinstance(t, dict):
        return float(t.get("sec", 0)) + float(t.get("nanosec", 0)) * 1e-9
    return float(t.sec) + float(t.nanosec) * 1e-9


def float_to_time(seconds: float) -> Dict[str, int]:
    """seconds -> ``{"sec": s, "nanosec": ns}`` (0 <= nanosec < 1e9), for ``make``."""
    if not math.isfinite(seconds):
        raise ValueError(f"non-finite time {seconds!r}")
    sec = math.floor(seconds)
    ns = int(round((seconds - sec) * 1e9))
    if ns >= 1_000_000_000:
        sec, ns = sec + 1, ns - 1_000_000_000
    return {"sec": int(sec), "nanosec": ns}


def _scalar_in(base: str, v: Any, backend: str) -> Any:
    if base == "byte":
        if backend == "rclpy":
            return bytes([v]) if isinstance(v, int) else bytes(v)
        return v[0] if isinstance(v, (bytes, bytearray)) else int(v)
    if base in msgdefs.FLOAT_TYPES:
        return float(v)
    if base == "bool":
        return bool(v)
    if base in msgdefs.INTEGER_RANGES:
        return int(v)
    return v


def _scalar_out(base: str, v: Any) -> Any:
    if base == "byte" and isinstance(v, (bytes, bytearray)):
        return v[0] if len(v) == 1 else list(v)
    return v


def _build(spec_lib: msgdefs.MsgLibrary, type_name: str, cls_for: Callable[[str], type],
           backend: str, fields: Dict[str, Any]) -> Any:
    cls = cls_for(type_name)
    try:
        spec = spec_lib.spec(type_name)
    except msgdefs.MsgDefError:
        return cls(**fields)        # a type we have no .msg for (rclpy only): as given
    known = {f.name: f for f in spec.fields}
    bad = [k for k in fields if k not in known]
    if bad:
        raise TypeError(f"{spec.full_name} has no field(s) {', '.join(bad)}; fields: {', '.join(known)}")
    kwargs = {}
    for k, v in fields.items():
        f = known[k]
        kwargs[k] = _convert_field(spec_lib, f.type, v, cls_for, backend)
    return cls(**kwargs)


def _convert_field(spec_lib, ftype: msgdefs.FieldType, v: Any, cls_for, backend: str) -> Any:
    def one(x):
        if ftype.is_builtin:
            return _scalar_in(ftype.base, x, backend)
        if isinstance(x, dict):
            return _build(spec_lib, ftype.base, cls_for, backend, x)
        return x
    if ftype.is_array:
        if hasattr(v, "tolist") and not isinstance(v, (list, tuple)):
            v = v.tolist()
        if ftype.base in ("byte", "uint8") and isinstance(v, (bytes, bytearray)):
            return bytes(v) if backend == "rclpy" and ftype.base == "byte" else list(v)
        vals = [one(x) for x in v]
        if backend == "rclpy" and ftype.base == "byte":
            return [bytes([x]) if isinstance(x, int) else x for x in vals]
        return vals
    if hasattr(v, "item") and not isinstance(v, (dict, list)):
        v = v.item()      # numpy scalar
    return one(v)


def to_dict(msg: Any) -> Any:
    """A message object (either backend) -> plain dicts/lists/numbers, field order kept."""
    spec = _spec_of(msg)
    if spec is None:
        return msg
    out = {}
    for f in spec.fields:
        v = getattr(msg, f.name)
        if f.type.is_array:
            if f.type.base in ("byte", "uint8") and isinstance(v, (bytes, bytearray)):
                out[f.name] = list(v)
            elif f.type.is_builtin:
                out[f.name] = [_scalar_out(f.type.base, x) for x in v]
            else:
                out[f.name] = [to_dict(x) for x in v]
        elif f.type.is_builtin:
            out[f.name] = _scalar_out(f.type.base, v)
        else:
            out[f.name] = to_dict(v)
    return out


def _spec_of(msg: Any) -> Optional[msgdefs.MsgSpec]:
    spec = getattr(type(msg), "__msg_spec__", None)
    if spec is not None:
        return spec
    mod = type(msg).__module__ or ""
    if ".msg" in mod:           # rclpy: sensor_msgs.msg._joint_state.JointState
        try:
            return msgdefs.get_spec(f"{mod.split('.')[0]}/{type(msg).__name__}")
        except msgdefs.MsgDefError:
            return None
    return None


def _rclpy_class(type_name: str) -> type:
    pkg, name = msgdefs.split_type_name(type_name)
    try:
        mod = importlib.import_module(f"{pkg}.msg")
        return getattr(mod, name)
    except (ImportError, AttributeError) as e:
        hint = (" (build and source the rpp_msgs package: colcon build --paths msgs, or use the "
                "cyclonedds backend)" if pkg == "rpp_msgs" else "")
        raise BusError(f"rclpy message class {pkg}.msg.{name} not importable: {e}{hint}") from None


def make(type_name: str, _backend: str = "cyclonedds", **fields: Any) -> Any:
    """Build a message of ``type_name`` for a backend; nested messages may be dicts."""
    cls_for = _rclpy_class if _backend == "rclpy" else msgdefs.idl_class
    return _build(msgdefs.default_library(), type_name, cls_for, _backend, fields)


def available_backends() -> List[str]:
    out = []
    try:
        importlib.import_module("rclpy")
        out.append("rclpy")
    except Exception:
        pass
    try:
        importlib.import_module("cyclonedds")
        out.append("cyclonedds")
    except Exception:
        pass
    return out


# ----------------------------------------------------------------------------------------
# endpoints

class _Qos:
    def __init__(self, reliable: bool, depth: int, transient_local: bool):
        if int(depth) < 1:
            raise BusError(f"depth must be >= 1, got {depth}")
        self.reliable, self.depth, self.transient_local = bool(reliable), int(depth), bool(transient_local)

    def __repr__(self):
        return (f"{'reliable' if self.reliable else 'best_effort'}, "
                f"{'transient_local' if self.transient_local else 'volatile'}, keep_last({self.depth})")


class Publisher:
    def __init__(self, bus: "Bus", topic: str, type_name: str, qos: _Qos, handle: Any):
        self.bus, self.topic, self.type_name, self.qos, self._handle = bus, topic, type_name, qos, handle

    @property
    def dds_topic(self) -> str:
        return "rt" + self.topic

    def publish(self, msg: Any = None, **fields: Any) -> None:
        """Publish a message object, a dict of fields, or keyword fields."""
        if msg is None:
            msg = self.bus.make(self.type_name, **fields)
        elif isinstance(msg, dict):
            msg = self.bus.make(self.type_name, **msg)
        self.bus._backend.publish(self._handle, msg)

    def matched_count(self) -> int:
        return self.bus._backend.matched(self._handle)

    def wait_for_acked(self, timeout: float) -> bool:
        """Block until every matched reliable subscriber acknowledged what was published
        (True), or ``timeout`` s passed (False). Before closing a bus right after a publish:
        a reliable sample lost on the wire is repaired only while the writer exists."""
        return self.bus._backend.wait_acked(self._handle, max(0.0, timeout))

    def __repr__(self):
        return f"Publisher({self.topic}, {self.type_name}, {self.qos})"


class Subscription:
    def __init__(self, bus: "Bus", topic: str, type_name: str, qos: _Qos, handle: Any):
        self.bus, self.topic, self.type_name, self.qos, self._handle = bus, topic, type_name, qos, handle
        self.received = 0

    @property
    def dds_topic(self) -> str:
        return "rt" + self.topic

    def matched_count(self) -> int:
        return self.bus._backend.matched(self._handle)

    def __repr__(self):
        return f"Subscription({self.topic}, {self.type_name}, {self.qos})"


def _deliverer(target: Any, sub_ref: List[Any]) -> Callable[[Any], None]:
    if hasattr(target, "put_nowait"):
        import queue as _q

        def deliver(m, target=target):
            try:
                target.put_nowait(m)
            except _q.Full:
                try:
                    target.get_nowait()          # keep the newest, like KeepLast
                except _q.Empty:
                    pass
                target.put_nowait(m)
    elif hasattr(target, "append"):
        deliver = target.append
    elif callable(target):
        deliver = target
    else:
        raise BusError(f"subscription target must be a callable, a queue or a list, got {type(target).__name__}")

    def wrapped(m):
        if sub_ref:
            sub_ref[0].received += 1
        deliver(m)
    return wrapped


# ----------------------------------------------------------------------------------------
# cyclonedds backend

class _CycloneDomain:
    """One participant per domain per process, shared by every Bus on that domain."""
    _lock = threading.Lock()
    _domains: Dict[int, "_CycloneDomain"] = {}

    def __init__(self, domain_id: int):
        from cyclonedds.domain import Domain, DomainParticipant
        self.domain_id = domain_id
        self.domain = None
        self.config_note = "CYCLONEDDS_URI" if os.environ.get("CYCLONEDDS_URI") else "default"
        if not os.environ.get("CYCLONEDDS_URI") and localhost_only_requested():
            self.domain = Domain(domain_id, loopback_config_xml(_static_peers()))
            self.config_note = "generated loopback config"
        self.participant = DomainParticipant(domain_id)
        self.topics: Dict[Tuple[str, type], Any] = {}
        self.refs = 0

    @classmethod
    def acquire(cls, domain_id: int) -> "_CycloneDomain":
        with cls._lock:
            d = cls._domains.get(domain_id)
            if d is None:
                d = cls._domains[domain_id] = _CycloneDomain(domain_id)
            d.refs += 1
            return d

    def topic(self, name: str, msg_cls: type):
        from cyclonedds.topic import Topic
        key = (name, msg_cls)
        t = self.topics.get(key)
        if t is None:
            t = self.topics[key] = Topic(self.participant, name, msg_cls)
        return t

    def release(self) -> None:
        with self._lock:
            self.refs -= 1
            if self.refs > 0:
                return
            self._domains.pop(self.domain_id, None)
        for t in self.topics.values():
            _delete_entity(t)
        self.topics.clear()
        _delete_entity(self.participant)
        if self.domain is not None:
            _delete_entity(self.domain)
        self.participant = self.domain = None


def _delete_entity(e: Any) -> None:
    try:
        e.__del__()     # cyclonedds Entity.__del__ deletes once and is idempotent
    except Exception:
        pass


class _CycloneBackend:
    name = "cyclonedds"

    def __init__(self, node_name: str, namespace: str, domain_id: int):
        import cyclonedds  # noqa: F401  (ImportError -> caller reports it)
        self.domain = _CycloneDomain.acquire(domain_id)
        self.readers: List[Tuple[Any, type, Callable]] = []
        self.writers: List[Any] = []
        self._closed = False

    def msg_class(self, type_name: str) -> type:
        return msgdefs.idl_class(type_name)

    def _qos(self, q: _Qos):
        from cyclonedds.core import Qos, Policy
        from cyclonedds.util import duration
        rel = Policy.Reliability.Reliable(duration(milliseconds=100)) if q.reliable else Policy.Reliability.BestEffort
        dur = Policy.Durability.TransientLocal if q.transient_local else Policy.Durability.Volatile
        return Qos(rel, dur, Policy.History.KeepLast(q.depth),
                   Policy.DataRepresentation(use_cdrv0_representation=True))

    def create_publisher(self, fqn: str, type_name: str, q: _Qos):
        from cyclonedds.pub import DataWriter
        cls = self.msg_class(type_name)
        w = DataWriter(self.domain.participant, self.domain.topic("rt" + fqn, cls), qos=self._qos(q))
        self.writers.append(w)
        return (w, cls)

    def create_subscription(self, fqn: str, type_name: str, deliver: Callable, q: _Qos):
        from cyclonedds.sub import DataReader
        cls = self.msg_class(type_name)
        r = DataReader(self.domain.participant, self.domain.topic("rt" + fqn, cls), qos=self._qos(q))
        self.readers.append((r, cls, deliver))
        return (r, cls)

    def matched(self, handle) -> int:
        ent = handle[0]
        if hasattr(ent, "get_publication_matched_status"):
            return ent.get_publication_matched_status().current_count
        return ent.get_subscription_matched_status().current_count

    def wait_acked(self, handle, timeout: float) -> bool:
        return bool(handle[0].wait_for_acks(int(timeout * 1e9)))

    def matched_participants(self, handle) -> set:
        """The participant GUIDs (uuid.UUID) of the endpoints ``handle`` has matched. (Read
        from the matched endpoints' data: Cyclone's built-in DCPSPublication reader crashes
        this binding, 11.0.1, on read.)"""
        ent = handle[0]
        out = set()
        if hasattr(ent, "get_matched_subscriptions"):
            hs, data = ent.get_matched_subscriptions(), ent.get_matched_subscription_data
        else:
            hs, data = ent.get_matched_publications(), ent.get_matched_publication_data
        for h in hs:
            try:
                d = data(h)
            except Exception:         # unmatched between the two calls
                continue
            if d is not None:
                out.add(d.participant_key)
        return out

    def publish(self, handle, msg) -> None:
        w, cls = handle
        if not isinstance(msg, cls):
            raise TypeError(f"expected a {cls.__ros_type__} message, got {type(msg).__name__}")
        w.write(msg)

    def _poll(self) -> int:
        n = 0
        for r, cls, deliver in list(self.readers):
            # bounded: at most 64k samples and about 50 ms per reader a call, so a reader with
            # a backlog larger than this process can decode never holds the caller for long
            until = time.monotonic() + 0.05
            for _ in range(1000):
                if time.monotonic() > until:
                    break
                samples = r.take(N=64)
                if not samples:
                    break
                for s in samples:
                    if isinstance(s, cls):           # skip invalid samples (dispose/unregister)
                        n += 1
                        deliver(s)
                if len(samples) < 64:
                    break
        return n

    def spin_once(self, timeout: float) -> int:
        deadline = time.monotonic() + max(0.0, timeout)
        while True:
            n = self._poll()
            now = time.monotonic()
            if n or now >= deadline:
                return n
            time.sleep(min(0.002, deadline - now))

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        for r, _, _ in self.readers:
            _delete_entity(r)
        for w in self.writers:
            _delete_entity(w)
        self.readers.clear()
        self.writers.clear()
        self.domain.release()


# ----------------------------------------------------------------------------------------
# rclpy backend

class _RclpyBackend:
    name = "rclpy"

    def __init__(self, node_name: str, namespace: str, domain_id: Optional[int]):
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        self.rclpy = rclpy
        self.context = Context()
        kw: Dict[str, Any] = {} if domain_id is None else {"domain_id": domain_id}
        try:   # leave SIGINT/SIGTERM to the script (KeyboardInterrupt / its own handler)
            from rclpy.signals import SignalHandlerOptions
            kw["signal_handler_options"] = SignalHandlerOptions.NO
        except ImportError:
            pass
        rclpy.init(context=self.context, **kw)
        try:
            self.node = rclpy.create_node(node_name, namespace=namespace, context=self.context)
            self.executor = SingleThreadedExecutor(context=self.context)
            self.executor.add_node(self.node)
        except Exception:
            self.context.try_shutdown()
            raise
        self.delivered = 0
        self._closed = False

    def msg_class(self, type_name: str) -> type:
        return _rclpy_class(type_name)

    def _qos(self, q: _Qos):
        from rclpy.qos import QoSProfile, ReliabilityPolicy, DurabilityPolicy, HistoryPolicy
        return QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=q.depth,
            reliability=ReliabilityPolicy.RELIABLE if q.reliable else ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if q.transient_local else DurabilityPolicy.VOLATILE)

    def create_publisher(self, fqn: str, type_name: str, q: _Qos):
        return ("pub", self.node.create_publisher(self.msg_class(type_name), fqn, self._qos(q)), fqn)

    def create_subscription(self, fqn: str, type_name: str, deliver: Callable, q: _Qos):
        def cb(m):
            self.delivered += 1
            deliver(m)
        return ("sub", self.node.create_subscription(self.msg_class(type_name), fqn, cb, self._qos(q)), fqn)

    def matched(self, handle) -> int:
        kind, ent, fqn = handle
        if kind == "pub":
            return ent.get_subscription_count()
        if hasattr(ent, "get_publisher_count"):
            return ent.get_publisher_count()
        return self.node.count_publishers(fqn)

    def wait_acked(self, handle, timeout: float) -> bool:
        from rclpy.duration import Duration
        return bool(handle[1].wait_for_all_acked(Duration(nanoseconds=int(timeout * 1e9))))

    def matched_participants(self, handle) -> set:
        """rclpy does not list an endpoint's matched peers, only their count: the graph's
        endpoints on the topic (their GIDs' 12-byte GUID prefixes: the participant) are
        returned once the endpoint has matched as many as the graph lists, else none."""
        kind, ent, fqn = handle
        if kind == "pub":
            infos = self.node.get_subscriptions_info_by_topic(fqn)
        else:
            infos = self.node.get_publishers_info_by_topic(fqn)
        peers = [bytes(i.endpoint_gid)[:12] for i in infos]
        if not peers or self.matched(handle) < len(peers):
            return set()
        return set(peers)

    def publish(self, handle, msg) -> None:
        handle[1].publish(msg)

    def spin_once(self, timeout: float) -> int:
        before = self.delivered
        self.executor.spin_once(timeout_sec=max(0.0, timeout))
        for _ in range(1000):                        # drain what is ready, bounded
            n = self.delivered
            self.executor.spin_once(timeout_sec=0.0)
            if self.delivered == n:
                break
        return self.delivered - before

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        try:
            self.executor.shutdown(timeout_sec=1.0)
        except Exception:
            pass
        try:
            self.node.destroy_node()
        finally:
            self.context.try_shutdown()


# ----------------------------------------------------------------------------------------

class Bus:
    """A node-like handle: publishers, subscriptions, ``spin_once``, ``close``.

    ``backend``: ``"auto"`` (default, or ``$RPP_BUS_BACKEND``), ``"rclpy"`` or
    ``"cyclonedds"``. ``bus.backend`` tells which one is in use.
    """

    def __init__(self, node_name: str, namespace: str = "/", domain_id: Optional[int] = None,
                 backend: Optional[str] = None):
        if not _TOKEN_RE.match(node_name or ""):
            raise BusError(f"invalid node name {node_name!r}")
        self.node_name = node_name
        self.namespace = normalize_namespace(namespace)
        choice = (backend or os.environ.get("RPP_BUS_BACKEND") or "auto").strip().lower()
        if choice not in ("auto", "rclpy", "cyclonedds"):
            raise BusError(f"unknown backend {choice!r} (auto, rclpy, cyclonedds)")
        explicit_domain = None if domain_id is None else env_domain_id(domain_id)
        self.domain_id = env_domain_id(domain_id)
        self.fallback_reason: Optional[str] = None
        self._backend: Any = None
        if choice in ("auto", "rclpy"):
            try:
                self._backend = _RclpyBackend(node_name, self.namespace, explicit_domain)
            except ImportError as e:
                if choice == "rclpy":
                    raise BusError(f"rclpy backend requested but rclpy is not importable: {e}") from None
                self.fallback_reason = f"rclpy not importable ({e})"
        if self._backend is None:
            try:
                self._backend = _CycloneBackend(node_name, self.namespace, self.domain_id)
            except ImportError as e:
                raise BusError(f"neither rclpy nor cyclonedds is importable ({e}); "
                               "source ROS 2 or `pip install -r requirements.txt`") from None
        self.backend: str = self._backend.name
        self._endpoints: List[Union[Publisher, Subscription]] = []
        self._closed = False

    # --- names and messages ----------------------------------------------------------------
    def resolve(self, topic: str) -> str:
        return resolve_name(topic, self.namespace, self.node_name)

    def dds_topic(self, topic: str) -> str:
        return "rt" + self.resolve(topic)

    def msg_class(self, type_name: str) -> type:
        return self._backend.msg_class(type_name)

    def make(self, type_name: str, **fields: Any) -> Any:
        """A message of ``type_name`` for this bus' backend (nested messages may be dicts)."""
        return make(type_name, _backend=self.backend, **fields)

    def describe(self) -> str:
        if self.backend == "cyclonedds":
            return f"cyclonedds (domain {self.domain_id}, {self._backend.domain.config_note})"
        return f"rclpy (domain {self.domain_id}, RMW {os.environ.get('RMW_IMPLEMENTATION', 'default')})"

    # --- endpoints -------------------------------------------------------------------------
    def publisher(self, topic: str, type_name: str, reliable: bool = True, depth: int = 10,
                  transient_local: bool = False) -> Publisher:
        self._check_open()
        fqn, q = self.resolve(topic), _Qos(reliable, depth, transient_local)
        p = Publisher(self, fqn, type_name, q, self._backend.create_publisher(fqn, type_name, q))
        self._endpoints.append(p)
        return p

    def subscription(self, topic: str, type_name: str, callback: Any, reliable: bool = False,
                     depth: int = 10, transient_local: bool = False) -> Subscription:
        """``callback``: a callable(msg), a ``queue.Queue`` or a list (messages appended)."""
        self._check_open()
        fqn, q = self.resolve(topic), _Qos(reliable, depth, transient_local)
        ref: List[Any] = []
        handle = self._backend.create_subscription(fqn, type_name, _deliverer(callback, ref), q)
        s = Subscription(self, fqn, type_name, q, handle)
        ref.append(s)
        self._endpoints.append(s)
        return s

    def wait_for_matched(self, endpoint: Union[Publisher, Subscription], timeout: float,
                         count: int = 1) -> bool:
        """Spin until ``endpoint`` has at least ``count`` matched peers, or ``timeout`` s."""
        deadline = time.monotonic() + max(0.0, timeout)
        while True:
            if endpoint.matched_count() >= count:
                return True
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return False
            self.spin_once(min(0.02, remaining))

    def wait_for_same_participant(self, a: Union[Publisher, Subscription],
                                  b: Union[Publisher, Subscription], timeout: float) -> bool:
        """Spin until ``a`` and ``b`` have matched endpoints of one same participant, or
        ``timeout`` s (False). E.g. a setpoint publisher and a controller_state subscription:
        True once the writer has matched the reader *of the node that publishes the state*,
        not just any reader of the topic (a recorder's)."""
        deadline = time.monotonic() + max(0.0, timeout)
        while True:
            if self._backend.matched_participants(a._handle) & self._backend.matched_participants(b._handle):
                return True
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return False
            self.spin_once(min(0.02, remaining))

    def spin_once(self, timeout: float = 0.0) -> int:
        """Deliver received messages (waiting up to ``timeout`` s for the first); returns how many."""
        self._check_open()
        return self._backend.spin_once(timeout)

    def spin_for(self, seconds: float) -> int:
        deadline, n = time.monotonic() + max(0.0, seconds), 0
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return n
            n += self.spin_once(min(0.05, remaining))

    def _check_open(self):
        if self._closed:
            raise BusError("bus is closed")

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._endpoints.clear()
        self._backend.close()

    def __enter__(self) -> "Bus":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass
