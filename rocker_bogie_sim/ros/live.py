"""What the live view (``nodes/live_view.py``) translates between ROS and the Foxglove
WebSocket protocol, kept apart from the server so that it can be tested alone.

* Channels: a topic is served as it is on the wire, CDR bytes, with its ``ros2msg`` schema
  (the definition text with every dependency after a ``====`` line, the same text a bag's
  MCAP schema embeds: ``bags.typestore.message_definition``).
* Client publishing: a client may publish only to the allow-list, a subset of the topics the
  one topic table (``ros/topics.py``) says a user sends, and only with the table's type.
* Parameters: a node's parameter appears to the app as ``<node's full name>.<parameter>``
  (``/simulator.real_time_factor``), as foxglove_bridge names them. A value from the app
  becomes a ROS ParameterValue of the parameter's own type where that is lossless (the app
  sends 20 for 20.0), and otherwise of the type it came as, so that the node's own
  validation refuses it with the words a ROS client would get.
* Services: a ROS service's request and response definitions as ``ros2msg`` text.
"""

from __future__ import annotations

import math
from typing import Any

from rcl_interfaces.msg import ParameterType, ParameterValue

from ..bags.typestore import message_definition
from ..errors import RockerBogieError
from . import topics as T

__all__ = [
    "USER_TOPICS",
    "CLIENT_TOPICS",
    "schema_text",
    "client_topic_refusal",
    "parameter_name",
    "split_parameter_name",
    "to_native",
    "to_ros_value",
    "service_definitions",
    "check_client_topics",
    "nonfinite_field",
    "canonical_type",
    "live_url",
]

#: Topics a user sends (the table's ``by`` names "user"): what an allow-list may hold.
USER_TOPICS: tuple[str, ...] = tuple(t.name for t in T.TABLE if "user" in t.by)

#: The default allow-list: the app's Publish panel (cmd_vel) and its 3D panel's goal (goal_pose).
CLIENT_TOPICS: tuple[str, ...] = (T.CMD_VEL, T.GOAL_POSE)

_TYPES = {t.name: t.type for t in T.TABLE}


def live_url(host: str, port: int) -> str:
    """The address to open for a server on ``host``:``port`` (all interfaces: this machine's)."""
    return f"ws://{'127.0.0.1' if host in ('0.0.0.0', '') else host}:{port}"


def schema_text(msgtype: str) -> bytes:
    """The ``ros2msg`` schema of ``pkg/msg/Name``: the definition with its dependencies."""
    text, _ = message_definition(msgtype)
    return text.encode()


def check_client_topics(names: list[str]) -> None:
    """RockerBogieError naming the entry and the allowed topics when ``names`` (the
    ``client_topics`` parameter) holds a topic a user does not send."""
    for name in names:
        if name.lstrip("/") not in {u.lstrip("/") for u in USER_TOPICS}:
            raise RockerBogieError(
                f"client_topics entry '{name}': not a topic a user sends; allowed: {', '.join(USER_TOPICS)}"
            )


def client_topic_refusal(topic: str, encoding: str, schema_name: str, allowed: dict[str, str]) -> str | None:
    """Why a client's advertised channel is refused, or None: ``topic`` (as the client writes
    it, absolute) must be in ``allowed`` (absolute name -> its table name), ``encoding`` cdr and
    ``schema_name`` the table's type (``pkg/msg/Name``, or ``pkg/Name`` for the same)."""
    if topic not in allowed:
        shown = ", ".join(sorted(allowed)) or "none"
        return f"client channel on '{topic}': not on the allow-list; allowed: {shown}"
    if encoding != "cdr":
        return f"client channel on '{topic}': encoding '{encoding}'; allowed: cdr"
    want = _TYPES[allowed[topic]]
    if canonical_type(schema_name) != want:
        return f"client channel on '{topic}': type '{schema_name}'; allowed: {want}"
    return None


def canonical_type(name: str) -> str:
    """``pkg/Name`` (how some clients write a ROS 2 type) as ``pkg/msg/Name``; others as given."""
    parts = name.split("/")
    return f"{parts[0]}/msg/{parts[1]}" if len(parts) == 2 and all(parts) else name


def parameter_name(node: str, name: str) -> str:
    """``/simulator`` and ``real_time_factor`` -> ``/simulator.real_time_factor``."""
    return f"{node}.{name}"


def split_parameter_name(full: str, nodes: list[str]) -> tuple[str, str] | None:
    """``/simulator.real_time_factor`` -> (``/simulator``, ``real_time_factor``) for a node
    of ``nodes`` (full names); None when it names none of them."""
    for node in sorted(nodes, key=len, reverse=True):
        if full.startswith(node + ".") and len(full) > len(node) + 1:
            return node, full[len(node) + 1 :]
    return None


def to_native(value: ParameterValue) -> Any:
    """A ROS ParameterValue as a plain Python value (None when not set)."""
    t = value.type
    return {
        ParameterType.PARAMETER_BOOL: lambda: bool(value.bool_value),
        ParameterType.PARAMETER_INTEGER: lambda: int(value.integer_value),
        ParameterType.PARAMETER_DOUBLE: lambda: float(value.double_value),
        ParameterType.PARAMETER_STRING: lambda: str(value.string_value),
        ParameterType.PARAMETER_BYTE_ARRAY: lambda: bytes(
            b[0] if isinstance(b, bytes) else b for b in value.byte_array_value
        ),
        ParameterType.PARAMETER_BOOL_ARRAY: lambda: [bool(v) for v in value.bool_array_value],
        ParameterType.PARAMETER_INTEGER_ARRAY: lambda: [int(v) for v in value.integer_array_value],
        ParameterType.PARAMETER_DOUBLE_ARRAY: lambda: [float(v) for v in value.double_array_value],
        ParameterType.PARAMETER_STRING_ARRAY: lambda: [str(v) for v in value.string_array_value],
    }.get(t, lambda: None)()


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def to_ros_value(value: Any, current_type: int) -> ParameterValue:
    """A value from the app as a ROS ParameterValue: of the parameter's ``current_type`` when
    that loses nothing (an integer for a double, an empty list for any array), else of the
    value's own type. ValueError for a value no parameter can hold (a dict, a mixed list)."""
    out = ParameterValue()
    arrays = {
        ParameterType.PARAMETER_BOOL_ARRAY: ("bool_array_value", lambda v: isinstance(v, bool)),
        ParameterType.PARAMETER_INTEGER_ARRAY: ("integer_array_value", _is_int),
        ParameterType.PARAMETER_DOUBLE_ARRAY: (
            "double_array_value",
            lambda v: isinstance(v, float) or _is_int(v),
        ),
        ParameterType.PARAMETER_STRING_ARRAY: ("string_array_value", lambda v: isinstance(v, str)),
    }
    if isinstance(value, bool):
        out.type, out.bool_value = ParameterType.PARAMETER_BOOL, value
    elif _is_int(value) and current_type == ParameterType.PARAMETER_DOUBLE:
        out.type, out.double_value = ParameterType.PARAMETER_DOUBLE, float(value)
    elif _is_int(value):
        out.type, out.integer_value = ParameterType.PARAMETER_INTEGER, value
    elif isinstance(value, float):
        out.type, out.double_value = ParameterType.PARAMETER_DOUBLE, value
    elif isinstance(value, str):
        out.type, out.string_value = ParameterType.PARAMETER_STRING, value
    elif isinstance(value, (bytes, bytearray)):
        out.type, out.byte_array_value = ParameterType.PARAMETER_BYTE_ARRAY, [bytes([b]) for b in value]
    elif isinstance(value, list):
        kinds = [current_type] if current_type in arrays else []
        kinds += [k for k in arrays if k not in kinds]
        for kind in kinds:
            field, fits = arrays[kind]
            if all(fits(v) for v in value):
                out.type = kind
                cast = float if kind == ParameterType.PARAMETER_DOUBLE_ARRAY else (lambda v: v)
                setattr(out, field, [cast(v) for v in value])
                break
        else:
            raise ValueError("a list of mixed types: no parameter type holds it")
    else:
        raise ValueError(f"a {type(value).__name__}: no parameter type holds it")
    return out  # a NaN or an out-of-range value is the node's to refuse, in its own words


def nonfinite_field(msg, prefix: str = "") -> str | None:
    """The first float field of ``msg`` (an rclpy message, nested ones walked) that is NaN or
    infinite, as ``linear.x = nan``; None when all are finite."""
    for name in msg.get_fields_and_field_types():
        value = getattr(msg, name)
        if isinstance(value, float):
            if not math.isfinite(value):
                return f"{prefix}{name} = {value}"
        elif hasattr(value, "get_fields_and_field_types"):
            found = nonfinite_field(value, f"{prefix}{name}.")
            if found:
                return found
        elif hasattr(value, "__len__") and not isinstance(value, (str, bytes)):
            for k, item in enumerate(value):
                if isinstance(item, float) and not math.isfinite(item):
                    return f"{prefix}{name}[{k}] = {item}"
                if hasattr(item, "get_fields_and_field_types"):
                    found = nonfinite_field(item, f"{prefix}{name}[{k}].")
                    if found:
                        return found
    return None


#: rosidl's field type names as .msg writes them (the services served have only these).
_FIELD_TYPES = {
    "boolean": "bool",
    "string": "string",
    "double": "float64",
    "float": "float32",
    "int8": "int8",
    "uint8": "uint8",
    "int16": "int16",
    "uint16": "uint16",
    "int32": "int32",
    "uint32": "uint32",
    "int64": "int64",
    "uint64": "uint64",
}


def _fields_text(cls) -> str:
    lines = []
    for name, kind in cls.get_fields_and_field_types().items():
        if kind not in _FIELD_TYPES:
            raise RockerBogieError(f"{cls.__name__}.{name}: field type {kind} is not served")
        lines.append(f"{_FIELD_TYPES[kind]} {name}")
    return "\n".join(lines)


def service_definitions(srv_cls) -> tuple[str, str, str]:
    """(service type ``pkg/srv/Name``, request ``ros2msg`` text, response text) of an rclpy
    service class with primitive fields (std_srvs' Trigger, SetBool)."""
    module = srv_cls.__module__.split(".")[0]
    return f"{module}/srv/{srv_cls.__name__}", _fields_text(srv_cls.Request), _fields_text(srv_cls.Response)
