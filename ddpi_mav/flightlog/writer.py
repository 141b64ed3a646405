"""FlightLogWriter: an MCAP flight log (JSON messages, JSON Schemas) that survives a crash.

Chunks are closed by size *and* by time: at least every ``flush_interval_s`` of wall time
(default 0.5 s) the open chunk is written and flushed to the operating system, so a process
killed with SIGKILL loses at most about that much data; every completed chunk stays readable
(:func:`ddpi_mav.flightlog.reader.read_flight_log` recovers truncated files).

Next to the raw topics every writer logs the Foxglove-native ones (``/foxglove/*``: vehicle
pose and transform tree, reference, set-point attitude, location, log; see
:mod:`ddpi_mav.flightlog.mirror` and docs/foxglove.md) unless made with ``foxglove=False``.
"""

from __future__ import annotations

import json
import math
import threading
import time
from pathlib import Path
from typing import Any

from mcap.writer import CompressionType, Writer

from ddpi_mav import __version__
from ddpi_mav.errors import DdpiError
from ddpi_mav.flightlog import schema as sc
from ddpi_mav.flightlog.mirror import MAVLINK_NAMES, FoxgloveMirror, Output
from ddpi_mav.link.message_fields import boot_time_getter
from ddpi_mav.samples import SetpointSample


class LogWriteError(DdpiError, OSError):
    """The flight log cannot be created or written (path missing, not writable, disk full)."""


_COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}


class FlightLogWriter:
    """Write a ddpi-mav flight log; a context manager (the file is valid after :meth:`close`).

    Parameters
    ----------
    path : str or Path
        Output ``.mcap`` file (created or truncated).
    metadata : dict, optional
        Entries of the ``ddpi`` metadata record; non-string values are stored as JSON.
        ``software_version`` is filled in unless given.
    chunk_size : int
        Uncompressed bytes after which a chunk is closed.
    flush_interval_s : float
        Wall seconds after which an open chunk is closed and flushed on the next write or
        :meth:`flush_if_due` call.
    compression : str
        ``"zstd"`` (default), ``"lz4"`` or ``"none"``.
    foxglove : bool
        Also log the Foxglove-native topics (default True).
    """

    def __init__(self, path: str | Path, metadata: dict[str, Any] | None = None, *, chunk_size: int = 512 * 1024,
                 flush_interval_s: float = 0.5, compression: str = "zstd", foxglove: bool = True) -> None:
        self.path = Path(path)
        self.mirror = FoxgloveMirror() if foxglove else None
        self.flush_interval_s = float(flush_interval_s)
        self.counts: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._topic_of: dict[int, str] = {}
        self._mavlink: dict[type, tuple[int, Any, Any, bool]] = {}
        self._lock = threading.RLock()
        self._closed = False
        try:
            self._file = open(self.path, "wb")  # noqa: SIM115 - closed in close()
        except OSError as error:
            raise LogWriteError(f"cannot create flight log {str(self.path)!r}: {error.strerror or error}") from None
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=_COMPRESSION[compression])
        self._guard(self._writer.start, "", f"ddpi-mav {__version__}")
        self._last_flush = time.monotonic()
        meta = {"software_version": __version__}
        meta.update(metadata or {})
        self.add_metadata(sc.METADATA_NAME, meta)
        self._guard(self._flush_now)

    # -- context manager -----------------------------------------------------------------------
    def __enter__(self) -> FlightLogWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- writing -------------------------------------------------------------------------------
    def write_mavlink(self, msg: Any, t_recv_ns: int, t_boot_s: float | None = None) -> None:
        """Log one pymavlink message on its ``/vehicle/*`` topic at host time ``t_recv_ns``.

        ``t_boot_s`` is used only when the message carries no boot timestamp of its own (pass
        the vehicle-clock estimate at reception, e.g. for HEARTBEAT).
        """
        cls = type(msg)
        entry = self._mavlink.get(cls)
        if entry is None:
            entry = self._register_mavlink(cls)
        channel, boot_of, encode, mirrored = entry
        own = boot_of(msg)
        if own is not None:
            t_boot_s = own
        elif t_boot_s is not None and not math.isfinite(t_boot_s):
            t_boot_s = None
        data = encode(msg, t_boot_s)
        publish = round(t_boot_s * 1e9) if t_boot_s is not None else 0
        self._add(channel, t_recv_ns, publish, data)
        if mirrored:
            self._write_derived(self.mirror.mavlink(cls.msgname, msg, t_recv_ns, t_boot_s))

    def write(self, topic: str, fields: dict[str, Any], log_time_ns: int, publish_time_ns: int | None = None) -> None:
        """Log a field dict on any topic (``/ddpi/*``); ``publish_time`` defaults to ``t_boot_s`` in ns."""
        channel = self._channels.get(topic)
        if channel is None:
            channel = self._register(topic, sc.ddpi_schema(topic))
        if publish_time_ns is None:
            t_boot = fields.get("t_boot_s")
            finite = isinstance(t_boot, (int, float)) and math.isfinite(t_boot)
            publish_time_ns = round(t_boot * 1e9) if finite else 0
        self._add(channel, int(log_time_ns), int(publish_time_ns), sc.encode_fields(fields))
        if self.mirror is not None:
            self._write_derived(self.mirror.fields(topic, fields, int(log_time_ns)))

    def write_setpoint(self, sample: SetpointSample, mode: str | None = None) -> None:
        """Log a set-point exactly as sent on ``/ddpi/setpoint`` (log time = its send time)."""
        fields: dict[str, Any] = {"t_boot_s": sample.t_boot_s, "t_send_ns": sample.t_send_ns,
                                  "kind": sample.kind, "thrust": sample.thrust}
        if sample.q_wxyz is not None:
            fields["q_wxyz"] = list(sample.q_wxyz)
        if sample.torque is not None:
            fields["torque"] = list(sample.torque)
        for name in ("p_ned_m", "v_ned_m_s", "a_ned_m_s2"):
            value = getattr(sample, name)
            if value is not None:
                fields[name] = list(value)
        if sample.yaw_rad is not None:
            fields["yaw_rad"] = sample.yaw_rad
        if mode is not None:
            fields["mode"] = mode
        self.write(sc.SETPOINT_TOPIC, fields, sample.t_send_ns)

    def write_event(self, t_boot_s: float | None, event: str, stop_reason: str | None = None,
                    log_time_ns: int | None = None, **extra: Any) -> None:
        """Log an event (mode change, arming, stop) on ``/ddpi/event``."""
        fields: dict[str, Any] = {"t_boot_s": t_boot_s, "event": event}
        if stop_reason is not None:
            fields["stop_reason"] = getattr(stop_reason, "name", stop_reason)
        fields.update(extra)
        self.write(sc.EVENT_TOPIC, fields, time.time_ns() if log_time_ns is None else log_time_ns)

    def write_reference(self, t_boot_s: float, p_ned_m: Any, v_ned_m_s: Any, a_ned_m_s2: Any, *,
                        euler_d_rad: Any = None, euler_rate_d_rad_s: Any = None,
                        log_time_ns: int | None = None) -> None:
        """Log the reference state of one control step on ``/ddpi/reference``."""
        fields: dict[str, Any] = {"t_boot_s": t_boot_s, "p_ned_m": p_ned_m, "v_ned_m_s": v_ned_m_s,
                                  "a_ned_m_s2": a_ned_m_s2}
        if euler_d_rad is not None:
            fields["euler_d_rad"] = euler_d_rad
        if euler_rate_d_rad_s is not None:
            fields["euler_rate_d_rad_s"] = euler_rate_d_rad_s
        self.write(sc.REFERENCE_TOPIC, fields, time.time_ns() if log_time_ns is None else log_time_ns)

    def write_excitation(self, t_boot_s: float, loop: str, value: Any, log_time_ns: int | None = None) -> None:
        """Log the exploration signal added in one loop (``"position"`` or ``"attitude"``)."""
        self.write(sc.EXCITATION_TOPIC, {"t_boot_s": t_boot_s, "loop": loop, "value": value},
                   time.time_ns() if log_time_ns is None else log_time_ns)

    def add_metadata(self, name: str, data: dict[str, Any]) -> None:
        """Add a metadata record (values stored as strings; non-strings as JSON)."""
        record = {str(k): v if isinstance(v, str) else json.dumps(v, default=sc._default) for k, v in data.items()}
        with self._lock:
            self._check_open()
            self._guard(self._writer.add_metadata, name, record)

    # -- flushing and closing ------------------------------------------------------------------
    def flush_if_due(self) -> bool:
        """Close and flush the open chunk if ``flush_interval_s`` has passed; True if it did."""
        if time.monotonic() - self._last_flush < self.flush_interval_s:
            return False
        with self._lock:
            if self._closed:
                return False
            self._guard(self._flush_now)
        return True

    def flush(self) -> None:
        """Close the open chunk now and hand everything to the operating system."""
        with self._lock:
            self._check_open()
            self._guard(self._flush_now)

    def close(self) -> None:
        """Write the complete paths, the summary, and close the file (idempotent)."""
        with self._lock:
            if self._closed:
                return
            if self.mirror is not None:
                try:
                    self._write_derived(self.mirror.finish())
                except LogWriteError:
                    pass  # the same failure is raised by finishing the file below
            self._closed = True
            try:
                self._guard(self._writer.finish)
            finally:
                self._file.close()

    @property
    def closed(self) -> bool:
        """True once :meth:`close` ran."""
        return self._closed

    @property
    def message_count(self) -> int:
        """Messages written so far."""
        return sum(self.counts.values())

    # -- internals -----------------------------------------------------------------------------
    def _add(self, channel: int, log_time: int, publish_time: int, data: bytes) -> None:
        with self._lock:
            self._check_open()
            self._guard(self._writer.add_message, channel, log_time, data, publish_time)
            self.counts[self._topic_of[channel]] += 1
            if time.monotonic() - self._last_flush >= self.flush_interval_s:
                self._guard(self._flush_now)

    def _flush_now(self) -> None:
        self._writer.flush()
        self._last_flush = time.monotonic()

    def _register_mavlink(self, cls: type) -> tuple[int, Any, Any, bool]:
        channel = self._register(sc.vehicle_topic(cls.msgname), sc.mavlink_schema(cls))
        mirrored = self.mirror is not None and cls.msgname in MAVLINK_NAMES
        entry = (channel, boot_time_getter(cls), sc.message_encoder(cls), mirrored)
        self._mavlink[cls] = entry
        return entry

    def _write_derived(self, outputs: list[Output]) -> None:
        """Log the mirror's messages (topics registered with the schema that comes with them; small ints only)."""
        for topic, schema, message, log_time_ns, publish_time_ns in outputs:
            channel = self._channels.get(topic)
            if channel is None:
                channel = self._register(topic, schema)
            self._add(channel, log_time_ns, publish_time_ns, sc.encode_fields(message, safe_ints=True))

    def _register(self, topic: str, schema: dict[str, Any]) -> int:
        with self._lock:
            self._check_open()
            if topic in self._channels:
                return self._channels[topic]
            schema_id = self._guard(self._writer.register_schema, schema["title"], sc.SCHEMA_ENCODING,
                                    sc.schema_bytes(schema))
            channel = self._guard(self._writer.register_channel, topic, sc.MESSAGE_ENCODING, schema_id)
            self._channels[topic] = channel
            self._topic_of[channel] = topic
            self.counts.setdefault(topic, 0)
            return channel

    def _check_open(self) -> None:
        if self._closed:
            raise LogWriteError(f"flight log {str(self.path)!r} is already closed")

    def _guard(self, fn: Any, *args: Any) -> Any:
        try:
            return fn(*args)
        except OSError as error:
            raise LogWriteError(f"cannot write flight log {str(self.path)!r}: {error.strerror or error}") from None
