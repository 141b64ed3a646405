"""Read a ddpi-mav flight log into typed, columnar numpy arrays (one :class:`TopicData` per topic).

Works on finished files and on files cut short by a crash: every complete record is
recovered (plus the complete messages of a partly written last chunk), and the loss is
reported in :attr:`FlightLog.dropped_bytes` and :attr:`FlightLog.truncated`.
"""

from __future__ import annotations

import hashlib
import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ddpi_mav.errors import LogFormatError
from ddpi_mav.flightlog.mcap_scan import MAGIC, ScanResult, scan


_MAX_SAFE_INT = 2**53 - 1  # integers beyond this lose precision in float64
_INT_TEXT = re.compile(r"-?[0-9]+")
#: fields read as exact integers when they hold decimal strings, even where the schema does not say so
_INT_SUFFIXES = ("_ns", "_usec", "_us")


@dataclass
class TopicData:
    """Columnar data of one topic; ``fields`` maps each JSON field to an array of length N.

    Numeric scalars -> (N,) float64 (NaN where absent/null), except integer columns holding values
    beyond 2**53 (``t_send_ns``), which stay exact: int64 (uint64 above 2**63; object where some
    are null). Such integers are read alike whether a log wrote them as JSON numbers (logs before
    0.1.1) or as exact decimal strings (schema type ``["integer", "string"]``, fields named
    ``*_ns``/``*_usec``). Lists -> (N, k) float64 (NaN-padded); strings and anything else -> (N,) object.
    """

    name: str
    log_time_ns: np.ndarray
    publish_time_ns: np.ndarray
    fields: dict[str, np.ndarray]
    schema_name: str = ""
    schema: dict[str, Any] = field(default_factory=dict)
    message_encoding: str = "json"
    schema_encoding: str = "jsonschema"

    def __len__(self) -> int:
        return int(self.log_time_ns.shape[0])

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.fields[name]
        except KeyError:
            raise LogFormatError(f"topic {self.name} has no field {name!r}; "
                                 f"fields: {', '.join(self.fields)}") from None

    def __contains__(self, name: object) -> bool:
        return name in self.fields


@dataclass
class FlightLog:
    """A flight log as read back (see :func:`read_flight_log`)."""

    path: Path
    digest: str
    metadata: dict[str, dict[str, str]]
    topics: dict[str, TopicData]
    truncated: bool
    dropped_bytes: int
    message_count: int
    salvaged_messages: int = 0
    dropped_messages_estimate: int = 0
    damaged_chunks: int = 0
    size_bytes: int = 0

    def topic(self, name: str) -> TopicData:
        """The data of one topic; LogFormatError naming it if the log has none."""
        try:
            return self.topics[name]
        except KeyError:
            have = ", ".join(sorted(self.topics)) or "none"
            raise LogFormatError(f"flight log {self.path} has no topic {name}; topics: {have}") from None


def read_flight_log(path: str | Path) -> FlightLog:
    """Read (and, if truncated, recover) a flight log; LogFormatError for non-MCAP or unreadable files."""
    p = Path(path)
    try:
        buf = p.read_bytes()
    except OSError as error:
        raise LogFormatError(f"cannot read flight log {str(p)!r}: {error.strerror or error}") from None
    if not buf.startswith(MAGIC):
        raise LogFormatError(f"{str(p)!r} is not an MCAP file (bad magic)")
    try:
        result = scan(buf)
    except Exception as error:  # noqa: BLE001 - malformed records in an otherwise MCAP-looking file
        raise LogFormatError(f"cannot parse MCAP file {str(p)!r}: {error}") from None
    topics = _columnar(result)
    truncated = not result.footer_found
    dropped = len(buf) - result.end_offset if truncated else 0
    return FlightLog(
        path=p, digest=hashlib.sha256(buf).hexdigest(), metadata=_metadata(result), topics=topics,
        truncated=truncated, dropped_bytes=dropped, message_count=len(result.messages),
        salvaged_messages=result.salvaged_messages, dropped_messages_estimate=_estimate_lost(result),
        damaged_chunks=result.damaged_chunks, size_bytes=len(buf),
    )


def _estimate_lost(result: ScanResult) -> int:
    if not result.lost_chunk_bytes or not result.messages:
        return 0
    mean = sum(len(m[3]) + 31 for m in result.messages[-200:]) / min(len(result.messages), 200)
    return int(round(result.lost_chunk_bytes / mean))


def _metadata(result: ScanResult) -> dict[str, dict[str, str]]:
    out: dict[str, dict[str, str]] = {}
    for record in result.metadata:
        out.setdefault(record.name, {}).update(record.metadata)
    return out


def _columnar(result: ScanResult) -> dict[str, TopicData]:
    by_channel: dict[int, list[tuple[int, int, int, bytes]]] = {}
    for m in result.messages:
        by_channel.setdefault(m[0], []).append(m)
    topics: dict[str, TopicData] = {}
    for channel_id, msgs in by_channel.items():
        channel = result.channels.get(channel_id)
        if channel is None:
            continue  # its Channel record was in a damaged chunk
        schema_rec = result.schemas.get(channel.schema_id)
        schema = _schema_dict(schema_rec)
        rows = [_loads(m[3]) for m in msgs]
        data = TopicData(
            name=channel.topic,
            log_time_ns=np.fromiter((m[1] for m in msgs), dtype=np.int64, count=len(msgs)),
            publish_time_ns=np.fromiter((m[2] for m in msgs), dtype=np.int64, count=len(msgs)),
            fields=_columns(rows, schema.get("properties", {})),
            schema_name=schema_rec.name if schema_rec else "", schema=schema,
            message_encoding=channel.message_encoding,
            schema_encoding=schema_rec.encoding if schema_rec else "",
        )
        if channel.topic in topics:  # same topic on two channels: concatenate
            data = _concat(topics[channel.topic], data)
        topics[channel.topic] = data
    return topics


def _schema_dict(schema_rec: Any) -> dict[str, Any]:
    if schema_rec is None or schema_rec.encoding != "jsonschema":
        return {}
    try:
        return json.loads(schema_rec.data)
    except ValueError:
        return {}


def _loads(data: bytes) -> dict[str, Any]:
    try:
        value = json.loads(data)
    except ValueError:
        return {}
    return value if isinstance(value, dict) else {}


def _columns(rows: list[dict[str, Any]], properties: dict[str, Any]) -> dict[str, np.ndarray]:
    keys = list(properties)
    seen = set(keys)
    for row in rows:
        for k in row:
            if k not in seen:
                seen.add(k)
                keys.append(k)
    out = {}
    for k in keys:
        values = [row.get(k) for row in rows]
        if k in properties and not any(k in row for row in rows):
            out[k] = _empty_column(properties[k], len(rows))
        elif _exact_int_field(k, properties.get(k)) and any(type(v) is str for v in values):
            out[k] = _exact_int_column(values)
        else:
            out[k] = _column(values)
    return out


def _exact_int_field(name: str, prop: dict[str, Any] | None) -> bool:
    """True for a field whose decimal strings are exact integers (schema ``integer``, or ``*_ns``...)."""
    kinds = (prop or {}).get("type", [])
    return "integer" in ([kinds] if isinstance(kinds, str) else kinds) or name.endswith(_INT_SUFFIXES)


def _exact_int_column(values: list[Any]) -> np.ndarray:
    """A column of integers given as JSON numbers or exact decimal strings (None allowed)."""
    ints: list[Any] = []
    for v in values:
        if isinstance(v, str) and _INT_TEXT.fullmatch(v):
            ints.append(int(v))
        elif v is None or (isinstance(v, int) and not isinstance(v, bool)):
            ints.append(v)
        else:
            return _column(values)  # not an integer column after all
    if not any(v is not None and abs(v) > _MAX_SAFE_INT for v in ints):
        return _column(ints)
    if any(v is None for v in ints):
        return _objects(ints)
    if all(-2**63 <= v < 2**63 for v in ints):
        return np.array(ints, dtype=np.int64)  # e.g. t_send_ns: keep every nanosecond
    if all(0 <= v < 2**64 for v in ints):
        return np.array(ints, dtype=np.uint64)
    return _objects(ints)


def _empty_column(prop: dict[str, Any], n: int) -> np.ndarray:
    """The column of a schema field no message carried: NaN of the schema's shape, or None objects."""
    kinds = prop.get("type", [])
    kinds = [kinds] if isinstance(kinds, str) else kinds
    if "array" in kinds:
        return np.full((n, int(prop.get("maxItems", 0))), np.nan)
    if "number" in kinds or "integer" in kinds:
        return np.full(n, np.nan)
    return _objects([None] * n)


def _column(values: list[Any]) -> np.ndarray:
    if any(isinstance(v, list) for v in values):
        width = max((len(v) for v in values if isinstance(v, list)), default=0)
        arr = np.full((len(values), width), np.nan)
        try:
            for i, v in enumerate(values):
                if isinstance(v, list) and v:
                    arr[i, :len(v)] = [np.nan if x is None else x for x in v]
            return arr
        except (TypeError, ValueError):
            return _objects(values)
    if all(v is None or isinstance(v, (int, float)) for v in values):
        if all(isinstance(v, int) for v in values) and any(abs(v) > _MAX_SAFE_INT for v in values):
            return _exact_int_column(values)
        return np.array([np.nan if v is None else v for v in values], dtype=np.float64)
    return _objects(values)


def _objects(values: list[Any]) -> np.ndarray:
    arr = np.empty(len(values), dtype=object)
    arr[:] = values
    return arr


def _concat(a: TopicData, b: TopicData) -> TopicData:
    n_a, n_b = len(a), len(b)
    fields = {}
    for k in dict.fromkeys([*a.fields, *b.fields]):
        fa = a.fields.get(k, _column([None] * n_a))
        fb = b.fields.get(k, _column([None] * n_b))
        if fa.dtype == object or fb.dtype == object or fa.ndim != fb.ndim:
            fields[k] = _objects(list(fa) + list(fb))
        elif fa.ndim == 2 and fa.shape[1] != fb.shape[1]:
            fields[k] = _column([list(r) for r in fa] + [list(r) for r in fb])
        else:
            fields[k] = np.concatenate([fa, fb])
    order = np.argsort(np.concatenate([a.log_time_ns, b.log_time_ns]), kind="stable")
    return TopicData(a.name, np.concatenate([a.log_time_ns, b.log_time_ns])[order],
                     np.concatenate([a.publish_time_ns, b.publish_time_ns])[order],
                     {k: v[order] for k, v in fields.items()}, a.schema_name, a.schema,
                     a.message_encoding, a.schema_encoding)
