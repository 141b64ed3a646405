"""Read a PX4 onboard log (ULog, ``.ulg``) into the :class:`~ddpi_mav.flightlog.FlightLog` the package consumes.

Two kinds of topics come out, all on the vehicle clock (``t_boot_s``: PX4's ``timestamp``, boot time,
in seconds):

- ``/px4/<topic>`` (``/px4/<topic>/<instance>`` for instances > 0): the uORB topics as PX4 logged them,
  under their ULog field names (arrays such as ``q[0..3]`` become one (N, 4) column ``q``).
- MAVLink-style topics built from them, under the field names the MCAP logs use, so that the dataset,
  the report metrics and the summary read a ULog as they read an MCAP log:
  ``/vehicle/attitude`` (ATTITUDE: ZYX Euler angles of ``vehicle_attitude.q``, body rates of
  ``vehicle_angular_velocity`` interpolated linearly at the attitude times), ``/vehicle/local_position``
  (LOCAL_POSITION_NED, NED m and m/s), ``/vehicle/attitude_target`` (ATTITUDE_TARGET from
  ``vehicle_attitude_setpoint``: ``q`` body FRD -> NED, ``thrust`` = -thrust_body[2], normalised),
  ``/vehicle/heartbeat`` (HEARTBEAT from ``vehicle_status``: PX4 ``custom_mode`` of ``nav_state``,
  the armed bit of ``base_mode`` from ``arming_state``, one extra row at each ``nav_state_timestamp``),
  ``/vehicle/statustext`` (the ULog's logged messages).

A ULog has no host clock: ``log_time_ns`` is the boot time in ns (pairing with an MCAP log maps it to
the MCAP's host clock, :mod:`ddpi_mav.flightlog.sources`). ``*_groundtruth`` topics (SITL only) are
read for ``report`` and ``inspect``; nothing that trains or flies uses them.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import re
from pathlib import Path
from typing import Any

import numpy as np

from ddpi_mav import frames
from ddpi_mav.errors import LogFormatError
from ddpi_mav.flightlog.reader import FlightLog, TopicData
from ddpi_mav.link.px4_modes import encode_custom_mode

ULOG_MAGIC = b"ULog\x01\x12\x35"
PX4_PREFIX = "/px4/"
#: the uORB topics the package reads (issue 12); the first two are the states a log must hold
PX4_TOPICS = ("vehicle_attitude", "vehicle_local_position", "vehicle_angular_velocity", "vehicle_attitude_setpoint",
              "vehicle_thrust_setpoint", "vehicle_torque_setpoint", "vehicle_rates_setpoint", "actuator_motors",
              "vehicle_status")
GROUNDTRUTH_TOPICS = ("vehicle_local_position_groundtruth", "vehicle_attitude_groundtruth",
                      "vehicle_angular_velocity_groundtruth")
MAV_AUTOPILOT_PX4 = 12
ARMING_STATE_ARMED = 2
#: PX4 vehicle_status.nav_state -> PX4 mode name (as the HEARTBEAT custom_mode reports it)
NAV_STATE_MODES = {0: "MANUAL", 1: "ALTCTL", 2: "POSCTL", 3: "MISSION", 4: "HOLD", 5: "RTL", 6: "POSCTL",
                   10: "ACRO", 12: "LAND", 13: "TERMINATION", 14: "OFFBOARD", 15: "STABILIZED", 17: "TAKEOFF",
                   18: "LAND", 19: "FOLLOW_TARGET", 20: "PRECLAND", 21: "ORBIT"}
_KNOWN_TYPES = bytes(int(chr(c) in "BFIMPQARDLCSO") for c in range(256))
_ARRAY_FIELD = re.compile(r"^([A-Za-z0-9_]+)\[(\d+)\]$")


def is_ulog(head: bytes) -> bool:
    """True if ``head`` (the first bytes of a file) starts with the ULog magic."""
    return head.startswith(ULOG_MAGIC)


def read_ulog(path: str | Path, all_topics: bool = False) -> FlightLog:
    """Read a ULog; ``all_topics`` reads every logged topic (else :data:`PX4_TOPICS` and ground truth).

    LogFormatError for a file that is not a ULog, one whose framing is corrupt, or (unless
    ``all_topics``) one without ``vehicle_attitude`` and ``vehicle_local_position``. A file cut short
    is read up to its last complete message and marked ``truncated``.
    """
    p = Path(path)
    try:
        buf = p.read_bytes()
    except OSError as error:
        raise LogFormatError(f"cannot read flight log {str(p)!r}: {error.strerror or error}") from None
    if not is_ulog(buf):
        raise LogFormatError(f"{str(p)!r} is not a ULog (bad magic)")
    end, bad = _framing(buf)
    if bad is not None:
        raise LogFormatError(f"{p}: the ULog is corrupt at byte {bad} of {len(buf)} (a message of unknown type: its "
                             "framing breaks there, and a ULog has no checksums to tell good data from bad)")
    ulog = _parse(p, buf, None if all_topics else [*PX4_TOPICS, *GROUNDTRUTH_TOPICS], cut=end < len(buf))
    raw = {_topic_name(d.name, d.multi_id): _raw_topic(_topic_name(d.name, d.multi_id), d.data) for d in ulog.data_list}
    if not raw and end < len(buf):
        raise LogFormatError(f"{p}: the ULog is cut short at byte {end} of its {len(buf)}, before any data")
    if not all_topics and not any(PX4_PREFIX + t in raw for t in PX4_TOPICS[:2]):
        have = ", ".join(sorted({d.name for d in _parse(p, buf, None, end < len(buf)).data_list})) or "none"
        raise LogFormatError(f"{p}: the ULog has no vehicle_attitude or vehicle_local_position (it logged: {have})")
    topics = {**raw, **_mavlink_topics(raw, ulog.logged_messages)}
    return FlightLog(path=p, digest=hashlib.sha256(buf).hexdigest(), metadata={"ulog": _info(ulog)}, topics=topics,
                     truncated=end < len(buf), dropped_bytes=len(buf) - end,
                     message_count=sum(len(t) for t in raw.values()), size_bytes=len(buf))


def _parse(p: Path, buf: bytes, names: list[str] | None, cut: bool) -> Any:
    """pyulog's parse of ``buf``, its prints silenced; LogFormatError for what it cannot read or finds corrupt
    (what it flags at the end of a file ``cut`` short is the cut, not corruption)."""
    from pyulog import ULog

    try:
        with contextlib.redirect_stdout(io.StringIO()):
            ulog = ULog(io.BytesIO(buf), names, True)
    except Exception as error:  # noqa: BLE001 - pyulog raises ULogException, struct.error, ValueError, ...
        raise LogFormatError(f"cannot parse ULog {str(p)!r}: {error}") from None
    if ulog.file_corruption and not cut:
        raise LogFormatError(f"{p}: the ULog is corrupt (its message framing breaks; pyulog had to skip bytes to "
                             "resynchronise, and a ULog has no checksums to tell good data from bad)")
    return ulog


def _framing(buf: bytes) -> tuple[int, int | None]:
    """(offset after the last complete message, offset of the first message of unknown type or None).

    Every ULog message is ``uint16 size, uint8 type, payload[size]`` after the 16-byte header; a file cut
    mid-message ends before ``len(buf)``.
    """
    pos, n, known = 16, len(buf), _KNOWN_TYPES
    try:
        while True:
            if not known[buf[pos + 2]]:
                return pos, pos
            nxt = pos + 3 + (buf[pos] | buf[pos + 1] << 8)
            if nxt > n:
                return pos, None
            pos = nxt
    except IndexError:  # fewer than 3 bytes left: a header cut short, or the end of the file
        return pos, None


def _topic_name(name: str, multi_id: int) -> str:
    return f"{PX4_PREFIX}{name}" + (f"/{multi_id}" if multi_id else "")


def _raw_topic(topic: str, data: dict[str, np.ndarray]) -> TopicData:
    """A uORB topic as logged: arrays ``x[i]`` collapsed into (N, k) columns, ``t_boot_s`` added."""
    stamp = np.asarray(data["timestamp"], np.int64)
    fields: dict[str, np.ndarray] = {}
    groups: dict[str, list[tuple[int, np.ndarray]]] = {}
    for key, values in data.items():
        m = _ARRAY_FIELD.match(key)
        if m:
            groups.setdefault(m.group(1), []).append((int(m.group(2)), values))
        else:
            fields[key] = np.asarray(values, np.float64)
    for base, items in groups.items():
        fields[base] = np.stack([np.asarray(v, np.float64) for _, v in sorted(items, key=lambda kv: kv[0])], axis=1)
    fields["t_boot_s"] = stamp * 1e-6
    return _topic(topic, stamp, fields, "px4." + topic[len(PX4_PREFIX):].split("/")[0])


def _topic(name: str, stamp_us: np.ndarray, fields: dict[str, np.ndarray], schema: str) -> TopicData:
    t_ns = np.asarray(stamp_us, np.int64) * 1000
    return TopicData(name, t_ns, t_ns.copy(), fields, schema_name=schema, message_encoding="ulog",
                     schema_encoding="ulog")


def euler_angles(q: np.ndarray) -> np.ndarray:
    """ZYX Euler angles (N, 3) of quaternions (N, 4) [w, x, y, z]; NaN where a quaternion has no norm."""
    out = np.full((q.shape[0], 3), np.nan)
    ok = np.all(np.isfinite(q), axis=1) & (np.linalg.norm(q, axis=1) > 0)
    if ok.any():
        out[ok] = frames.euler_from_quat(q[ok])
    return out


def interpolate(t: np.ndarray, t_src: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Linear interpolation of (M, k) ``values`` at ``t``; NaN outside the samples."""
    out = np.stack([np.interp(t, t_src, values[:, j]) for j in range(values.shape[1])], axis=1)
    out[(t < t_src[0]) | (t > t_src[-1])] = np.nan
    return out


def _mavlink_topics(raw: dict[str, TopicData], messages: list[Any]) -> dict[str, TopicData]:
    out: dict[str, TopicData] = {}
    att, rates = raw.get(PX4_PREFIX + "vehicle_attitude"), raw.get(PX4_PREFIX + "vehicle_angular_velocity")
    if att is not None:
        euler = euler_angles(att["q"])
        t = att["t_boot_s"]
        have_rates = rates is not None and len(rates) >= 2 and "xyz" in rates
        omega = interpolate(t, rates["t_boot_s"], rates["xyz"]) if have_rates else np.full((len(t), 3), np.nan)
        names = ("roll", "pitch", "yaw", "rollspeed", "pitchspeed", "yawspeed")
        cols = dict(zip(names, np.concatenate([euler, omega], axis=1).T))
        out["/vehicle/attitude"] = _mavlink("/vehicle/attitude", att, "ATTITUDE", cols)
    pos = raw.get(PX4_PREFIX + "vehicle_local_position")
    if pos is not None:
        out["/vehicle/local_position"] = _mavlink("/vehicle/local_position", pos, "LOCAL_POSITION_NED",
                                                  {k: pos[k] for k in ("x", "y", "z", "vx", "vy", "vz")})
    sp = raw.get(PX4_PREFIX + "vehicle_attitude_setpoint")
    if sp is not None and "q_d" in sp and "thrust_body" in sp:  # PX4 >= 1.10
        out["/vehicle/attitude_target"] = _mavlink("/vehicle/attitude_target", sp, "ATTITUDE_TARGET",
                                                   {"q": sp["q_d"], "thrust": -sp["thrust_body"][:, 2]})
    status = raw.get(PX4_PREFIX + "vehicle_status")
    if status is not None:
        out["/vehicle/heartbeat"] = _heartbeat(status)
    if messages:
        stamp = np.array([m.timestamp for m in messages], np.int64)
        text = np.empty(len(messages), object)
        text[:] = [m.message.strip() for m in messages]
        out["/vehicle/statustext"] = _topic("/vehicle/statustext", stamp, {
            "severity": np.array([float(m.log_level) for m in messages]), "text": text, "t_boot_s": stamp * 1e-6},
            "mavlink.STATUSTEXT")
    return out


def _mavlink(name: str, src: TopicData, msg: str, cols: dict[str, np.ndarray]) -> TopicData:
    stamp_us = src.log_time_ns // 1000
    fields = {"time_boot_ms": np.floor(stamp_us / 1000.0), **cols, "t_boot_s": src["t_boot_s"]}
    return _topic(name, stamp_us, fields, f"mavlink.{msg}")


def _heartbeat(status: TopicData) -> TopicData:
    """HEARTBEAT rows from vehicle_status, plus one at each mode change's ``nav_state_timestamp``."""
    stamp = status.log_time_ns // 1000
    nav, arming = status["nav_state"].astype(int), status["arming_state"].astype(int)
    idx = list(range(len(status)))
    times = [int(s) for s in stamp]
    if "nav_state_timestamp" in status:
        change = status["nav_state_timestamp"].astype(np.int64)
        for k in range(1, len(status)):
            if nav[k] != nav[k - 1] and stamp[k - 1] < change[k] < stamp[k]:
                idx.append(k)
                times.append(int(change[k]))
    order = np.argsort(np.array(times), kind="stable")
    rows, t_us = np.array(idx)[order], np.array(times, np.int64)[order]
    armed = arming[rows] == ARMING_STATE_ARMED
    mav_type = status["system_type"][rows] if "system_type" in status else np.full(len(rows), 2.0)
    custom = np.array([float(encode_custom_mode(NAV_STATE_MODES[n])) if n in NAV_STATE_MODES else 0.0
                       for n in nav[rows]])
    fields = {"type": mav_type, "autopilot": np.full(len(rows), float(MAV_AUTOPILOT_PX4)),
              "base_mode": np.where(armed, 129.0, 1.0), "custom_mode": custom,
              "system_status": np.where(armed, 4.0, 3.0), "mavlink_version": np.full(len(rows), 3.0),
              "nav_state": nav[rows].astype(float), "arming_state": arming[rows].astype(float),
              "t_boot_s": t_us * 1e-6}
    return _topic("/vehicle/heartbeat", t_us, fields, "mavlink.HEARTBEAT")


def _info(ulog: Any) -> dict[str, str]:
    """The ULog's identification (as strings, like MCAP metadata) and its logging dropouts."""
    info = {k: str(v) for k, v in ulog.msg_info_dict.items() if k.startswith(("sys_", "ver_")) or k == "time_ref_utc"}
    info["start_timestamp_us"] = str(ulog.start_timestamp)
    info["dropouts"] = str(len(ulog.dropouts))
    info["dropout_ms"] = str(sum(d.duration for d in ulog.dropouts))
    return info
