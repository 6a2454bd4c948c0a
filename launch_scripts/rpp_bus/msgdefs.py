"""Parse ROS 2 ``.msg`` files and build cyclonedds ``IdlStruct`` classes from them.

The vendored definitions in ``msgs/`` are the single source of truth for message layouts
(CDR is positional, so field order and types matter): nothing here hard-codes a layout.

Grammar handled (the rosidl ``.msg`` format):

* fields ``TYPE NAME`` with an optional default value ``TYPE NAME DEFAULT``
  (``float64 w 1``, ``int32[] a [1, 2]``, ``string s "text"``);
* constants ``TYPE NAME=VALUE`` (exposed as class attributes of the generated class);
* builtin types ``bool byte char int8 uint8 int16 uint16 int32 uint32 int64 uint64
  float32 float64 string``, bounded strings ``string<=N``;
* arrays ``T[]`` (sequence), ``T[<=N]`` (bounded sequence), ``T[N]`` (fixed array);
* nested types ``pkg/Type`` or ``Type`` (same package); ``Header`` means ``std_msgs/Header``;
* comments ``# ...`` (a ``#`` inside a quoted value is not a comment).

``byte`` is an unsigned octet and ``char`` an unsigned 8-bit integer, as in ROS 2's
.msg-to-IDL mapping (``byte`` -> ``octet``, ``char`` -> ``uint8``).

Usage::

    from rpp_bus import msgdefs
    spec = msgdefs.get_spec("sensor_msgs/msg/JointState")
    JointState = msgdefs.idl_class("sensor_msgs/JointState")
    m = JointState(name=["theta1"], position=[0.1])
"""
from __future__ import annotations

import dataclasses
import math
import os
import re
from pathlib import Path
from typing import Any, Dict, Iterable, List, Optional, Tuple

__all__ = [
    "BUILTIN_TYPES", "FieldType", "Field", "Constant", "MsgSpec", "MsgDefError",
    "MsgLibrary", "default_library", "parse_msg", "parse_type", "split_type_name",
    "get_spec", "idl_class", "dds_type_name", "REPO_ROOT", "MSGS_DIR",
]

REPO_ROOT = Path(__file__).resolve().parents[2]
MSGS_DIR = REPO_ROOT / "msgs"

INTEGER_RANGES = {
    "byte": (0, 255), "char": (0, 255),
    "int8": (-2**7, 2**7 - 1), "uint8": (0, 2**8 - 1),
    "int16": (-2**15, 2**15 - 1), "uint16": (0, 2**16 - 1),
    "int32": (-2**31, 2**31 - 1), "uint32": (0, 2**32 - 1),
    "int64": (-2**63, 2**63 - 1), "uint64": (0, 2**64 - 1),
}
FLOAT_TYPES = ("float32", "float64")
BUILTIN_TYPES = ("bool",) + tuple(INTEGER_RANGES) + FLOAT_TYPES + ("string", "wstring")

_FIELD_NAME_RE = re.compile(r"^[a-z][a-z0-9_]*$")
_CONST_NAME_RE = re.compile(r"^[A-Z][A-Z0-9_]*$")
_PKG_RE = re.compile(r"^[a-z][a-z0-9_]*$")
_MSG_NAME_RE = re.compile(r"^[A-Z][A-Za-z0-9]*$")
_TYPE_RE = re.compile(
    r"^(?P<base>[A-Za-z][A-Za-z0-9_]*(?:/[A-Za-z][A-Za-z0-9_]*)?)"
    r"(?:<=(?P<strbound>\d+))?"
    r"(?:\[(?P<arr>(?:<=)?\d*)\])?$")


class MsgDefError(ValueError):
    """A .msg file (or a type name) that cannot be parsed or resolved."""


@dataclasses.dataclass(frozen=True)
class FieldType:
    """A field's type: ``base`` is a builtin name or ``pkg/Type``."""
    base: str
    string_bound: Optional[int] = None     # string<=N
    array: Optional[str] = None            # None | "sequence" | "bounded" | "fixed"
    array_size: Optional[int] = None       # bound (bounded) or length (fixed)

    @property
    def is_builtin(self) -> bool:
        return self.base in BUILTIN_TYPES

    @property
    def is_array(self) -> bool:
        return self.array is not None

    @property
    def package(self) -> Optional[str]:
        return None if self.is_builtin else self.base.split("/")[0]

    @property
    def msg_name(self) -> Optional[str]:
        return None if self.is_builtin else self.base.split("/")[1]

    def element(self) -> "FieldType":
        """The type of one element (the type itself when not an array)."""
        return FieldType(self.base, self.string_bound)

    def __str__(self) -> str:
        s = self.base
        if self.string_bound is not None:
            s += f"<={self.string_bound}"
        if self.array == "sequence":
            s += "[]"
        elif self.array == "bounded":
            s += f"[<={self.array_size}]"
        elif self.array == "fixed":
            s += f"[{self.array_size}]"
        return s


@dataclasses.dataclass(frozen=True)
class Field:
    name: str
    type: FieldType
    default: Any = None            # parsed default value, or None
    default_text: Optional[str] = None


@dataclasses.dataclass(frozen=True)
class Constant:
    name: str
    type: str                      # builtin type name
    value: Any
    value_text: str


@dataclasses.dataclass
class MsgSpec:
    package: str
    name: str
    fields: List[Field]
    constants: List[Constant]
    path: Optional[Path] = None
    text: str = ""
    # the DDS type name when it is not the ``.msg`` one (an action's synthesised types,
    # ``control_msgs::action::dds_::FollowJointTrajectory_SendGoal_Request_``)
    dds_override: Optional[str] = None

    @property
    def full_name(self) -> str:
        """``pkg/msg/Type``, the ROS 2 interface name."""
        return f"{self.package}/msg/{self.name}"

    @property
    def dds_type_name(self) -> str:
        """The DDS type name ROS 2 uses, e.g. ``sensor_msgs::msg::dds_::JointState_``."""
        return self.dds_override or dds_type_name(self.package, self.name)

    def field(self, name: str) -> Field:
        for f in self.fields:
            if f.name == name:
                return f
        raise KeyError(f"{self.full_name} has no field {name!r}")

    @property
    def field_names(self) -> List[str]:
        return [f.name for f in self.fields]

    def dependencies(self) -> List[str]:
        """``pkg/Type`` of every nested type, in field order, without duplicates."""
        out: List[str] = []
        for f in self.fields:
            if not f.type.is_builtin and f.type.base not in out:
                out.append(f.type.base)
        return out


def dds_type_name(package: str, name: str) -> str:
    return f"{package}::msg::dds_::{name}_"


def split_type_name(type_name: str) -> Tuple[str, str]:
    """``sensor_msgs/msg/JointState``, ``sensor_msgs/JointState``,
    ``sensor_msgs::msg::JointState`` or the DDS name -> ``("sensor_msgs", "JointState")``."""
    if not isinstance(type_name, str):
        raise MsgDefError(f"type name must be a string, got {type_name!r}")
    t = type_name.strip()
    if "::" in t:
        parts = [p for p in t.split("::") if p not in ("msg", "dds_")]
        if len(parts) == 2 and parts[1].endswith("_") and "dds_" in t:
            parts[1] = parts[1][:-1]
    else:
        parts = [p for p in t.split("/") if p]
        if len(parts) == 3 and parts[1] == "msg":
            parts = [parts[0], parts[2]]
    if len(parts) != 2 or not _PKG_RE.match(parts[0]) or not re.match(r"^[A-Za-z][A-Za-z0-9_]*$", parts[1]):
        raise MsgDefError(f"not a message type name: {type_name!r} (expected e.g. 'sensor_msgs/msg/JointState')")
    return parts[0], parts[1]


# ----------------------------------------------------------------------------------------
# parsing

def _strip_comment(line: str) -> str:
    """Drop a trailing ``# comment``; a ``#`` inside quotes is kept."""
    quote = None
    for i, ch in enumerate(line):
        if quote:
            if ch == "\\":
                continue
            if ch == quote:
                quote = None
        elif ch in "\"'":
            quote = ch
        elif ch == "#":
            return line[:i]
    return line


def parse_type(type_string: str, package: Optional[str] = None) -> FieldType:
    """Parse a .msg type string (``float64[<=3]``, ``Header``, ``pkg/Type[]`` ...)."""
    m = _TYPE_RE.match(type_string)
    if not m:
        raise MsgDefError(f"invalid type {type_string!r}")
    base = m.group("base")
    strbound = m.group("strbound")
    arr = m.group("arr")
    if strbound is not None and base not in ("string", "wstring"):
        raise MsgDefError(f"invalid type {type_string!r}: only strings can be bounded with <=")
    if "/" not in base and base not in BUILTIN_TYPES:
        if base == "Header":
            base = "std_msgs/Header"
        elif package:
            base = f"{package}/{base}"
        else:
            raise MsgDefError(f"type {type_string!r} needs a package")
    if "/" in base:
        pkg, name = base.split("/")
        if not _PKG_RE.match(pkg) or not _MSG_NAME_RE.match(name):
            raise MsgDefError(f"invalid type {type_string!r}")
    array = size = None
    if arr is not None:
        if arr == "":
            array = "sequence"
        elif arr.startswith("<="):
            if arr == "<=":
                raise MsgDefError(f"invalid type {type_string!r}: missing bound")
            array, size = "bounded", int(arr[2:])
        else:
            array, size = "fixed", int(arr)
            if size == 0:
                raise MsgDefError(f"invalid type {type_string!r}: fixed array of size 0")
    return FieldType(base, int(strbound) if strbound is not None else None, array, size)


def _parse_string_value(text: str) -> str:
    t = text.strip()
    if len(t) >= 2 and t[0] == t[-1] and t[0] in "\"'":
        body = t[1:-1]
        return re.sub(r"\\(.)", lambda m: {"n": "\n", "t": "\t"}.get(m.group(1), m.group(1)), body)
    return t


def _parse_scalar(base: str, text: str, where: str) -> Any:
    t = text.strip()
    if base == "bool":
        if t in ("true", "True", "1"):
            return True
        if t in ("false", "False", "0"):
            return False
        raise MsgDefError(f"{where}: invalid bool value {t!r}")
    if base in INTEGER_RANGES:
        try:
            v = int(t, 0)
        except ValueError:
            raise MsgDefError(f"{where}: invalid {base} value {t!r}") from None
        lo, hi = INTEGER_RANGES[base]
        if not lo <= v <= hi:
            raise MsgDefError(f"{where}: {base} value {v} out of range [{lo}, {hi}]")
        return v
    if base in FLOAT_TYPES:
        try:
            return float(t)
        except ValueError:
            raise MsgDefError(f"{where}: invalid {base} value {t!r}") from None
    if base in ("string", "wstring"):
        return _parse_string_value(t)
    raise MsgDefError(f"{where}: type {base} cannot have a value")


def _split_list(text: str) -> List[str]:
    t = text.strip()
    if not (t.startswith("[") and t.endswith("]")):
        raise MsgDefError(f"array default must be [a, b, ...], got {text!r}")
    body = t[1:-1].strip()
    if not body:
        return []
    items, cur, quote = [], "", None
    for ch in body:
        if quote:
            cur += ch
            if ch == quote:
                quote = None
        elif ch in "\"'":
            quote = ch
            cur += ch
        elif ch == ",":
            items.append(cur.strip())
            cur = ""
        else:
            cur += ch
    items.append(cur.strip())
    return items


def _parse_default(ftype: FieldType, text: str, where: str) -> Any:
    if not ftype.is_builtin:
        raise MsgDefError(f"{where}: nested type {ftype.base} cannot have a default value")
    if ftype.is_array:
        vals = [_parse_scalar(ftype.base, x, where) for x in _split_list(text)]
        if ftype.array == "fixed" and len(vals) != ftype.array_size:
            raise MsgDefError(f"{where}: default needs {ftype.array_size} values, got {len(vals)}")
        if ftype.array == "bounded" and len(vals) > ftype.array_size:
            raise MsgDefError(f"{where}: default has more than {ftype.array_size} values")
        return vals
    return _parse_scalar(ftype.base, text, where)


def parse_msg(text: str, package: str, name: str, path: Optional[Path] = None) -> MsgSpec:
    """Parse the text of ``<package>/msg/<name>.msg``."""
    fields: List[Field] = []
    constants: List[Constant] = []
    seen = set()
    for lineno, raw in enumerate(text.splitlines(), 1):
        where = f"{path or (package + '/' + name)}:{lineno}"
        line = _strip_comment(raw).strip()
        if not line:
            continue
        if line.startswith("---"):
            raise MsgDefError(f"{where}: '---' separator: not a .msg file (service/action)")
        parts = line.split(None, 1)
        if len(parts) < 2:
            raise MsgDefError(f"{where}: expected 'TYPE NAME', got {raw.strip()!r}")
        type_string, rest = parts[0], parts[1].strip()
        # a constant is "TYPE NAME=VALUE" (the '=' right after the name, spaces allowed)
        cm = re.match(r"^([A-Za-z_][A-Za-z0-9_]*)\s*=(.*)$", rest)
        if cm:
            cname, ctext = cm.group(1), cm.group(2).strip()
            ftype = parse_type(type_string, package)
            if not ftype.is_builtin or ftype.is_array:
                raise MsgDefError(f"{where}: constant {cname} must have a builtin non-array type")
            if not _CONST_NAME_RE.match(cname):
                raise MsgDefError(f"{where}: invalid constant name {cname!r}")
            if cname in seen:
                raise MsgDefError(f"{where}: duplicate name {cname!r}")
            seen.add(cname)
            if ftype.base in ("string", "wstring"):
                value = _parse_string_value(ctext)
            else:
                value = _parse_scalar(ftype.base, ctext, where)
            constants.append(Constant(cname, ftype.base if ftype.string_bound is None else str(ftype), value, ctext))
            continue
        fparts = rest.split(None, 1)
        fname = fparts[0]
        dtext = fparts[1].strip() if len(fparts) > 1 else None
        ftype = parse_type(type_string, package)
        if not _FIELD_NAME_RE.match(fname) or "__" in fname or fname.endswith("_"):
            raise MsgDefError(f"{where}: invalid field name {fname!r}")
        if fname in seen:
            raise MsgDefError(f"{where}: duplicate name {fname!r}")
        seen.add(fname)
        default = _parse_default(ftype, dtext, where) if dtext else None
        fields.append(Field(fname, ftype, default, dtext))
    return MsgSpec(package, name, fields, constants, path, text)


# ----------------------------------------------------------------------------------------
# finding .msg files

def _package_name(pkg_dir: Path) -> Optional[str]:
    try:
        m = re.search(r"<name>\s*([^<\s]+)\s*</name>", (pkg_dir / "package.xml").read_text())
    except OSError:
        return None
    return m.group(1) if m else None


def _default_roots() -> List[Path]:
    roots = [MSGS_DIR, MSGS_DIR / "ros2_std"]
    for p in os.environ.get("RPP_MSG_PATH", "").split(os.pathsep):
        if p:
            roots.append(Path(p))
    # installed ROS 2 interface packages as a last resort (types not vendored here)
    for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if p:
            roots.append(Path(p) / "share")
    return roots


class MsgLibrary:
    """Finds, parses and caches .msg definitions, and builds IdlStruct classes from them.

    ``roots`` are searched in order; a root is either a directory of packages
    (``<root>/<pkg>/msg/<Type>.msg``) or a package itself (``<root>/package.xml`` naming
    the package, ``<root>/msg/<Type>.msg``). Default: the repo's ``msgs/`` (rpp_msgs),
    ``msgs/ros2_std/``, then ``$RPP_MSG_PATH`` and ``$AMENT_PREFIX_PATH/share``.
    """

    def __init__(self, roots: Optional[Iterable[os.PathLike]] = None):
        self.roots = [Path(r) for r in (roots if roots is not None else _default_roots())]
        self._specs: Dict[Tuple[str, str], MsgSpec] = {}
        self._classes: Dict[Tuple[str, str], type] = {}
        self._pkg_names: Dict[Path, Optional[str]] = {}

    def _root_package(self, root: Path) -> Optional[str]:
        if root not in self._pkg_names:
            self._pkg_names[root] = _package_name(root)
        return self._pkg_names[root]

    def find(self, package: str, name: str) -> Path:
        tried = []
        for root in self.roots:
            cand = root / package / "msg" / f"{name}.msg"
            tried.append(str(cand))
            if cand.is_file():
                return cand
            if self._root_package(root) == package:
                cand = root / "msg" / f"{name}.msg"
                tried.append(str(cand))
                if cand.is_file():
                    return cand
        raise MsgDefError(f"no definition of {package}/msg/{name} (looked in: {', '.join(tried)})")

    def spec(self, type_name: str) -> MsgSpec:
        key = split_type_name(type_name)
        if key not in self._specs:
            path = self.find(*key)
            self._specs[key] = parse_msg(path.read_text(encoding="utf-8"), key[0], key[1], path)
        return self._specs[key]

    def vendored(self) -> List[str]:
        """``pkg/msg/Type`` of every .msg file under the repo's ``msgs/``."""
        out = []
        for path in sorted(MSGS_DIR.rglob("*.msg")):
            if path.parent.name != "msg":
                continue
            pkg_dir = path.parent.parent
            pkg = _package_name(pkg_dir) or pkg_dir.name
            out.append(f"{pkg}/msg/{path.stem}")
        return out

    # --- cyclonedds classes --------------------------------------------------------------

    def idl_class(self, type_name: str) -> type:
        """The cyclonedds IdlStruct dataclass for a message type (built once, cached)."""
        key = split_type_name(type_name)
        cls = self._classes.get(key)
        if cls is None:
            cls = self._build_class(self.spec(type_name), ())
        return cls

    def _build_class(self, spec: MsgSpec, stack: Tuple[Tuple[str, str], ...]) -> type:
        from cyclonedds.idl import IdlStruct
        from cyclonedds.idl._main import IdlMeta

        key = (spec.package, spec.name)
        if key in self._classes:
            return self._classes[key]
        if key in stack:
            raise MsgDefError(f"recursive message definition: {' -> '.join('/'.join(k) for k in stack + (key,))}")
        bases = (IdlStruct,)
        annotations: Dict[str, Any] = {}
        defaults: Dict[str, Any] = {}
        for f in spec.fields:
            elem_cls = None
            if not f.type.is_builtin:
                elem_cls = self._build_class(self.spec(f.type.base), stack + (key,))
            annotations[f.name] = _idl_annotation(f.type, elem_cls)
            defaults[f.name] = _dataclass_default(f, elem_cls)
        namespace = IdlMeta.__prepare__(spec.name, bases, typename=spec.dds_type_name)
        namespace["__annotations__"].update(annotations)
        namespace.update(defaults)
        for c in spec.constants:
            namespace[c.name] = c.value
        namespace["__msg_spec__"] = spec
        namespace["__ros_type__"] = spec.full_name
        namespace["__module__"] = f"rpp_bus.generated.{spec.package}.msg"
        namespace["__qualname__"] = spec.name
        cls = IdlMeta(spec.name, bases, namespace)
        cls = dataclasses.dataclass(cls)
        self._classes[key] = cls
        return cls


def _idl_scalar(base: str, string_bound: Optional[int], elem_cls: Optional[type]):
    from cyclonedds.idl import types as T
    if elem_cls is not None:
        return elem_cls
    if base == "bool":
        return bool
    if base == "byte":
        return T.byte
    if base == "char":
        return T.uint8
    if base in ("string",):
        return T.bounded_str[string_bound] if string_bound is not None else str
    if base == "wstring":
        raise MsgDefError("wstring is not supported by the cyclonedds backend")
    return getattr(T, base)


def _idl_annotation(ftype: FieldType, elem_cls: Optional[type]):
    from cyclonedds.idl import types as T
    inner = _idl_scalar(ftype.base, ftype.string_bound, elem_cls)
    if ftype.array == "sequence":
        return T.sequence[inner]
    if ftype.array == "bounded":
        return T.sequence[inner, ftype.array_size]
    if ftype.array == "fixed":
        return T.array[inner, ftype.array_size]
    return inner


def zero_value(base: str) -> Any:
    if base == "bool":
        return False
    if base in INTEGER_RANGES:
        return 0
    if base in FLOAT_TYPES:
        return 0.0
    if base in ("string", "wstring"):
        return ""
    raise MsgDefError(f"no zero value for {base}")


def _dataclass_default(f: Field, elem_cls: Optional[type]):
    t = f.type
    if t.is_array:
        if f.default is not None:
            vals = list(f.default)
            return dataclasses.field(default_factory=lambda vals=vals: list(vals))
        if t.array == "fixed":
            n = t.array_size
            if elem_cls is not None:
                return dataclasses.field(default_factory=lambda: [elem_cls() for _ in range(n)])
            if t.base in ("char", "uint8"):
                # cyclonedds carries array[uint8, N] as bytes (rmw_dds_common/Gid's char[16])
                return dataclasses.field(default_factory=lambda: bytes(n))
            z = zero_value(t.base)
            return dataclasses.field(default_factory=lambda: [z] * n)
        return dataclasses.field(default_factory=list)
    if elem_cls is not None:
        return dataclasses.field(default_factory=elem_cls)
    return f.default if f.default is not None else zero_value(t.base)


_DEFAULT: Optional[MsgLibrary] = None


def default_library() -> MsgLibrary:
    global _DEFAULT
    if _DEFAULT is None:
        _DEFAULT = MsgLibrary()
    return _DEFAULT


def get_spec(type_name: str) -> MsgSpec:
    return default_library().spec(type_name)


def idl_class(type_name: str) -> type:
    return default_library().idl_class(type_name)


def is_finite_number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
