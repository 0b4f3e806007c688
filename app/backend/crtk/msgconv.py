"""rospy messages <-> plain dicts in rosbridge's JSON layout (the bridge's one message form).

Every transport hands the bridge messages as dicts shaped like rosbridge v2's JSON for ROS 1:
field names as in the ``.msg`` file, ``time``/``duration`` as ``{"secs", "nsecs"}``, nested
messages as dicts, arrays as lists, except ``uint8[]``/``char[]`` which are kept as ``bytes``
in memory (rosbridge sends them base64-encoded; :func:`json_default` does that on the way out,
:func:`decode_bytes` undoes it).
"""

from __future__ import annotations

import base64
import importlib
import math
from typing import Any

from app.backend.crtk._rospy import import_rospy

_BYTE_ARRAYS = ("uint8[", "char[")
_INTS = {"int8", "uint8", "int16", "uint16", "int32", "uint32", "int64", "uint64", "byte", "char"}
_FLOATS = {"float32", "float64"}


def normalise_type(name: str) -> str:
    """``"sensor_msgs/msg/JointState"`` (ROS 2 form) -> ``"sensor_msgs/JointState"``."""
    parts = [p for p in name.strip("/").split("/") if p]
    if len(parts) == 3 and parts[1] == "msg":
        parts = [parts[0], parts[2]]
    if len(parts) != 2:
        raise ValueError(f"message type {name!r} is not of the form 'package/Type'")
    return "/".join(parts)


def message_class(type_name: str) -> type:
    """The rospy class for ``"package/Type"`` (crtk_msgs generated on demand).

    Raises:
        ValueError: when the package or type cannot be imported in this process.
    """
    import_rospy()
    package, name = normalise_type(type_name).split("/")
    if name == "Header" and package in ("", "Header"):
        package = "std_msgs"
    if package == "crtk_msgs":
        from app.backend.crtk.crtk_msgs import ensure_crtk_msgs

        ensure_crtk_msgs()
    try:
        module = importlib.import_module(f"{package}.msg")
        return getattr(module, name)
    except (ImportError, AttributeError) as exc:
        raise ValueError(f"unknown message type {type_name!r} in this process: {exc}") from exc


def _base_type(slot_type: str) -> str:
    base = slot_type.split("[", 1)[0]
    return "std_msgs/Header" if base == "Header" else base


def to_dict(msg: Any) -> dict[str, Any]:
    """A rospy message as a dict (see the module docstring for the layout)."""
    out: dict[str, Any] = {}
    for name, slot_type in zip(msg.__slots__, msg._slot_types, strict=True):
        out[name] = _value_to_py(getattr(msg, name), slot_type)
    return out


def _value_to_py(value: Any, slot_type: str) -> Any:
    if slot_type in ("time", "duration"):
        return {"secs": int(value.secs), "nsecs": int(value.nsecs)}
    if slot_type.startswith(_BYTE_ARRAYS):
        return bytes(value) if not isinstance(value, bytes) else value
    if "[" in slot_type:
        base = _base_type(slot_type)
        if "/" in base:
            return [to_dict(v) for v in value]
        if base in ("time", "duration"):
            return [_value_to_py(v, base) for v in value]
        return list(value)
    if hasattr(value, "__slots__") and hasattr(value, "_slot_types"):
        return to_dict(value)
    return value


def decode_bytes(value: Any) -> bytes:
    """A ``uint8[]`` field as bytes, whether it came as bytes, base64 text or a list of ints."""
    if isinstance(value, bytes | bytearray | memoryview):
        return bytes(value)
    if isinstance(value, str):
        return base64.b64decode(value)
    return bytes(int(v) & 0xFF for v in value)


def stamp_from_dict(stamp: Any) -> float:
    """A ``time`` as seconds, from ``{"secs", "nsecs"}`` (ROS 1) or ``{"sec", "nanosec"}`` (ROS 2)."""
    if isinstance(stamp, int | float):
        return float(stamp)
    if not isinstance(stamp, dict):
        raise ValueError(f"not a time: {stamp!r}")
    secs = stamp.get("secs", stamp.get("sec", 0))
    nsecs = stamp.get("nsecs", stamp.get("nanosec", 0))
    return float(secs) + 1e-9 * float(nsecs)


def stamp_to_dict(t_s: float) -> dict[str, int]:
    """Seconds -> ``{"secs", "nsecs"}``."""
    secs = math.floor(t_s)
    return {"secs": int(secs), "nsecs": int(round((t_s - secs) * 1e9)) % 1_000_000_000}


def from_dict(cls: type, data: dict[str, Any]) -> Any:
    """Build a rospy message of class ``cls`` from a dict; missing fields keep their defaults.

    Raises:
        ValueError: on a field the message does not have or a value of the wrong kind, naming
            the field (bad input from a client must not pass silently).
    """
    if not isinstance(data, dict):
        raise ValueError(f"{cls._type}: expected an object, got {type(data).__name__}")
    msg = cls()
    slots = dict(zip(cls.__slots__, cls._slot_types, strict=True))
    for name, value in data.items():
        if name not in slots:
            raise ValueError(f"{cls._type} has no field {name!r}")
        try:
            setattr(msg, name, _value_from_py(value, slots[name], getattr(msg, name)))
        except (TypeError, ValueError, KeyError) as exc:
            raise ValueError(f"{cls._type}.{name}: {exc}") from exc
    return msg


def _value_from_py(value: Any, slot_type: str, default: Any) -> Any:
    if slot_type in ("time", "duration"):
        import genpy

        kind = genpy.Time if slot_type == "time" else genpy.Duration
        return kind.from_sec(stamp_from_dict(value))
    if slot_type.startswith(_BYTE_ARRAYS):
        return decode_bytes(value)
    if "[" in slot_type:
        if not isinstance(value, list | tuple):
            raise ValueError(f"expected a list, got {type(value).__name__}")
        base = _base_type(slot_type)
        if "/" in base:
            item_cls = message_class(base)
            return [from_dict(item_cls, v) for v in value]
        return [_primitive(v, base) for v in value]
    if "/" in _base_type(slot_type):
        return from_dict(type(default), value)
    return _primitive(value, slot_type)


def _primitive(value: Any, slot_type: str) -> Any:
    if slot_type in _FLOATS:
        return float("nan") if value is None else float(value)
    if slot_type in _INTS:
        if isinstance(value, float) and not value.is_integer():
            raise ValueError(f"expected an integer, got {value}")
        return int(value)
    if slot_type == "bool":
        if not isinstance(value, bool | int):
            raise ValueError(f"expected a bool, got {value!r}")
        return bool(value)
    if slot_type == "string":
        if not isinstance(value, str):
            raise ValueError(f"expected a string, got {type(value).__name__}")
        return value
    if slot_type in ("time", "duration"):
        return _value_from_py(value, slot_type, None)
    return value


def json_default(obj: Any) -> Any:
    """``json.dumps(..., default=json_default)``: bytes as base64 text, numpy scalars as numbers."""
    if isinstance(obj, bytes | bytearray | memoryview):
        return base64.b64encode(bytes(obj)).decode("ascii")
    if hasattr(obj, "tolist"):
        return obj.tolist()
    raise TypeError(f"{type(obj).__name__} is not JSON serialisable")
