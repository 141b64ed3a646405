"""Flight-log topics, their JSON Schemas, and the fast MAVLink -> JSON field encoding (pure).

Every ``/vehicle/*`` message carries its MAVLink fields under their MAVLink names (vectors
such as ``q`` or ``controls`` as JSON lists, ``char[]`` as strings) plus ``t_boot_s``: the
message's own ``time_boot_ms``/``time_usec`` in seconds, or, for messages without a boot
timestamp (HEARTBEAT, SYS_STATUS, ...), the receiver's vehicle-clock estimate at reception
(``null`` when there is none yet). Non-finite floats are written as ``null`` (strict JSON).

Integers beyond +-(2**53 - 1) (host nanoseconds such as ``t_send_ns``, TIMESYNC ``ts1``, any
64-bit MAVLink field) are written as their exact decimal string, so that no reader parsing
JSON numbers as doubles (JavaScript, Foxglove) rounds them; smaller integers stay numbers.
Their schema type is ``["integer", "string"]``; the reader turns both forms into exact ints.
"""

from __future__ import annotations

import json
import math
import operator
import re
from collections.abc import Callable
from typing import Any

from ddpi_mav.link.message_fields import message_fields
from ddpi_mav.samples import SETPOINT_KINDS

MESSAGE_ENCODING = "json"
SCHEMA_ENCODING = "jsonschema"
METADATA_NAME = "ddpi"

#: MAVLink message name -> topic; any other message goes to ``/vehicle/<lowercase name>``
VEHICLE_TOPICS: dict[str, str] = {
    "HEARTBEAT": "/vehicle/heartbeat",
    "ATTITUDE": "/vehicle/attitude",
    "ATTITUDE_QUATERNION": "/vehicle/attitude_quaternion",
    "LOCAL_POSITION_NED": "/vehicle/local_position",
    "GLOBAL_POSITION_INT": "/vehicle/global_position",
    "ATTITUDE_TARGET": "/vehicle/attitude_target",
    "ACTUATOR_CONTROL_TARGET": "/vehicle/actuator_control_target",
    "SYS_STATUS": "/vehicle/status",
    "EXTENDED_SYS_STATE": "/vehicle/extended_state",
    "HOME_POSITION": "/vehicle/home",
}
SETPOINT_TOPIC = "/ddpi/setpoint"
REFERENCE_TOPIC = "/ddpi/reference"
EXCITATION_TOPIC = "/ddpi/excitation"
EVENT_TOPIC = "/ddpi/event"
TRACKING_ERROR_TOPIC = "/ddpi/tracking_error"

#: the largest integer every IEEE double holds exactly (JavaScript's Number.MAX_SAFE_INTEGER)
MAX_SAFE_INT = 2**53 - 1

_NUM = {"type": ["number", "null"]}
_INT = {"type": "integer"}
_STR = {"type": "string"}
_T_BOOT = {"type": ["number", "null"], "description": "vehicle boot time [s]"}
_BIG_INT = {"type": ["integer", "string"], "pattern": "^-?[0-9]+$",
            "description": "integer; its exact decimal string beyond +-(2**53 - 1)"}
_HOST_NS = {**_BIG_INT, "description": "host time [ns since the Unix epoch], an exact decimal string"}


def _vec(n: int, description: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {"type": ["array", "null"], "items": _NUM, "minItems": n, "maxItems": n}
    if description:
        out["description"] = description
    return out


def _object(title: str, properties: dict[str, Any], required: list[str]) -> dict[str, Any]:
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", "title": title, "type": "object",
            "properties": properties, "required": required}


DDPI_SCHEMAS: dict[str, dict[str, Any]] = {
    SETPOINT_TOPIC: _object("ddpi.Setpoint", {
        "t_boot_s": _T_BOOT, "t_send_ns": _HOST_NS, "kind": {"type": "string", "enum": list(SETPOINT_KINDS)},
        "q_wxyz": _vec(4, "attitude set-point, body FRD -> NED"), "thrust": _NUM,
        "torque": _vec(3, "normalised roll/pitch/yaw torque -1..1"), "mode": _STR,
        "p_ned_m": _vec(3, "position set-point, LOCAL_NED [m] (kind position; absent: ignored)"),
        "v_ned_m_s": _vec(3, "velocity set-point, NED [m/s] (kind position; absent: ignored)"),
        "a_ned_m_s2": _vec(3, "acceleration set-point, NED [m/s^2] (kind position; absent: ignored)"),
        "yaw_rad": {"type": ["number", "null"], "description": "yaw set-point [rad] (kind position)"},
    }, ["t_boot_s", "t_send_ns", "kind", "thrust"]),
    REFERENCE_TOPIC: _object("ddpi.Reference", {
        "t_boot_s": _T_BOOT, "t_send_ns": _HOST_NS, "p_ned_m": _vec(3), "v_ned_m_s": _vec(3),
        "a_ned_m_s2": _vec(3), "euler_d_rad": _vec(3), "euler_rate_d_rad_s": _vec(3),
    }, ["t_boot_s"]),
    EXCITATION_TOPIC: _object("ddpi.Excitation", {
        "t_boot_s": _T_BOOT, "loop": {"type": "string", "enum": ["position", "attitude"]},
        "value": {"type": "array", "items": _NUM},
    }, ["t_boot_s", "loop", "value"]),
    EVENT_TOPIC: _object("ddpi.Event", {
        "t_boot_s": _T_BOOT, "event": _STR, "stop_reason": {"type": ["string", "null"]},
        "t_detected_ns": _HOST_NS,
    }, ["t_boot_s", "event"]),
    TRACKING_ERROR_TOPIC: _object("ddpi.TrackingError", {
        "t_boot_s": _T_BOOT, "p_err_ned_m": _vec(3, "vehicle - reference position, NED [m]"),
        "p_err_m": {"type": ["number", "null"], "description": "|p_err_ned_m| [m]"},
        "att_err_rad": _vec(3, "vehicle - reference roll, pitch, yaw, wrapped to [-pi, pi) [rad]"),
    }, ["t_boot_s", "p_err_ned_m", "p_err_m"]),
}


def vehicle_topic(msg_name: str) -> str:
    """Topic of a MAVLink message name."""
    return VEHICLE_TOPICS.get(msg_name) or f"/vehicle/{msg_name.lower()}"


def ddpi_schema(topic: str) -> dict[str, Any]:
    """JSON Schema of a ``/ddpi/*`` (or any non-MAVLink) topic; permissive for unknown topics."""
    schema = DDPI_SCHEMAS.get(topic)
    if schema is None:
        name = "ddpi." + "".join(p.capitalize() for p in topic.strip("/").replace("/", "_").split("_"))
        schema = _object(name, {"t_boot_s": _T_BOOT}, [])
    return schema


_INT64 = ("uint64_t", "int64_t")


def mavlink_schema(msg_cls: type) -> dict[str, Any]:
    """JSON Schema of one MAVLink message class (fields in XML order, units in descriptions)."""
    props: dict[str, Any] = {}
    for f in message_fields(msg_cls):
        if f.c_type == "char":
            prop: dict[str, Any] = {"type": "string"}
        else:
            item = _NUM if f.c_type in ("float", "double") else _BIG_INT if f.c_type in _INT64 else _INT
            prop = dict(item) if f.array_length == 0 else {"type": "array", "items": item,
                                                            "maxItems": f.array_length}
        prop["description"] = f"{f.c_type}" + (f" [{f.units}]" if f.units else "")
        props[f.name] = prop
    props["t_boot_s"] = _T_BOOT
    return _object(f"mavlink.{msg_cls.msgname}", props, list(props))


def schema_bytes(schema: dict[str, Any]) -> bytes:
    """Compact UTF-8 JSON of a schema, as stored in the MCAP Schema record."""
    return json.dumps(schema, separators=(",", ":")).encode()


# -- encoding --------------------------------------------------------------------------------
def _default(value: Any) -> Any:
    tolist = getattr(value, "tolist", None)  # numpy arrays and scalars
    if tolist is not None:
        return tolist()
    if isinstance(value, (bytes, bytearray)):
        return value.decode("utf-8", errors="backslashreplace")
    if isinstance(value, (tuple, set, frozenset)):
        return list(value)
    raise TypeError(f"cannot log a value of type {type(value).__name__}")


_ENCODER = json.JSONEncoder(separators=(",", ":"), default=_default, allow_nan=True)
_encode = _ENCODER.encode


def _leaves(value: Any, leaf: Callable[[Any], Any]) -> Any:
    """``value`` with ``leaf`` applied to every scalar (dicts, lists, tuples and numpy values walked)."""
    if isinstance(value, dict):
        return {k: _leaves(v, leaf) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_leaves(v, leaf) for v in value]
    tolist = getattr(value, "tolist", None)
    return _leaves(tolist(), leaf) if tolist is not None else leaf(value)


def _finite_leaf(value: Any) -> Any:
    return None if isinstance(value, float) and not math.isfinite(value) else value


def _finite(value: Any) -> Any:
    """``value`` with NaN and infinities as None."""
    return _leaves(value, _finite_leaf)


#: an integer of 16 or more digits (2**53 has 16; shorter ones are safe), not part of a float's text
_LONG_INT = re.compile(r"(?<![\d.])\d{16,}(?![\d.eE])")


def safe_int(value: int) -> int | str:
    """``value``, or its exact decimal string when a double cannot hold it (beyond +-(2**53 - 1))."""
    return value if -MAX_SAFE_INT <= value <= MAX_SAFE_INT else str(value)


def _safe_int_text(value: int) -> str:
    """JSON text of an integer: the number, or the quoted decimal string beyond +-(2**53 - 1)."""
    return "%d" % value if -MAX_SAFE_INT <= value <= MAX_SAFE_INT else '"%d"' % value


def _safe_int_leaf(value: Any) -> Any:
    return safe_int(value) if isinstance(value, int) and not isinstance(value, bool) else value


def encode_fields(fields: dict[str, Any], safe_ints: bool = False) -> bytes:
    """Strict-JSON bytes of a field dict (NaN/inf -> null, numpy values converted, unsafe ints as strings).

    ``safe_ints``: the caller knows every integer is within +-(2**53 - 1) (skips the check).
    """
    text = _encode(fields)
    if "NaN" in text or "Infinity" in text:
        fields = _finite(fields)
        text = _encode(fields)
    if not safe_ints and _LONG_INT.search(text):
        text = _encode(_leaves(fields, _safe_int_leaf))
    return text.encode()


def message_encoder(msg_cls: type) -> Callable[[Any, float | None], bytes]:
    """A fast encoder ``(msg, t_boot_s) -> JSON bytes`` for one MAVLink message class.

    Hot path of the recorder: a %-format template generated per class (``float`` fields as
    ``%.9g``, which round-trips float32 exactly; ``double`` as ``repr``; integers as ``%d``)
    is about 3x faster than building a dict for ``json``. Anything the template cannot write
    as strict JSON (NaN, infinities, ``char[]`` strings) takes the general path.
    """
    fields = message_fields(msg_cls)
    if any(f.c_type == "char" for f in fields):
        return _general_encoder(msg_cls)
    slots, args = [], []
    for f in fields:
        big = f.c_type in _INT64  # written by safe_int: a number, or the exact string beyond 2**53
        spec = "%.9g" if f.c_type == "float" else "%r" if f.c_type == "double" else "%s" if big else "%d"
        if f.array_length:
            slots.append(f'"{f.name}":[' + ",".join([spec] * f.array_length) + "]")
            args.append(f"*map(safe_int, m.{f.name})" if big else f"*m.{f.name}")
        else:
            slots.append(f'"{f.name}":{spec}')
            args.append(f"safe_int(m.{f.name})" if big else f"m.{f.name}")
    template = "{" + ",".join(slots) + ',"t_boot_s":%s}'
    general = _general_encoder(msg_cls)
    source = (f"def encode(m, t_boot_s):\n"
              f"    text = TEMPLATE % ({', '.join(args)}, 'null' if t_boot_s is None else repr(t_boot_s))\n"
              f"    if 'nan' in text or 'inf' in text:\n"
              f"        return general(m, t_boot_s)\n"
              f"    return text.encode()\n")
    namespace: dict[str, Any] = {"TEMPLATE": template, "general": general, "safe_int": _safe_int_text}
    try:
        exec(source, namespace)  # noqa: S102 - code generated from the dialect's own field names
    except SyntaxError:
        return general
    encode = namespace["encode"]

    def checked(msg: Any, t_boot_s: float | None) -> bytes:
        try:
            return encode(msg, t_boot_s)
        except (TypeError, ValueError):  # e.g. an array shorter than declared
            return general(msg, t_boot_s)
    return checked


def _general_encoder(msg_cls: type) -> Callable[[Any, float | None], bytes]:
    names = tuple(msg_cls.fieldnames)
    get = operator.attrgetter(*names)
    single = len(names) == 1

    def encode(msg: Any, t_boot_s: float | None) -> bytes:
        values = (get(msg),) if single else get(msg)
        fields = dict(zip(names, values))
        fields["t_boot_s"] = t_boot_s
        return encode_fields(fields)
    return encode
