"""FoxgloveMirror: the Foxglove-native topics derived from what a flight log records (no I/O).

The :class:`~ddpi_mav.flightlog.writer.FlightLogWriter` hands it every MAVLink message and
every ``/ddpi/*`` field dict it logs; it returns the messages to log next to them (the raw
topics stay as they are). Rates are capped on vehicle time (``rate_hz``, default 25 Hz, the
location at ``fix_rate_hz``); paths keep a point every ``path_step_s`` and are re-published
every ``path_period_s`` and when the log closes. Topics (docs/foxglove.md):

``/foxglove/tf`` (FrameTransforms), ``/foxglove/pose`` and ``/foxglove/path`` (the vehicle),
``/foxglove/reference/pose`` and ``/foxglove/reference/path``, ``/foxglove/setpoint/attitude``
(the attitude asked for, drawn at the vehicle's position), ``/foxglove/location``
(LocationFix), ``/foxglove/log`` (status texts, mode changes, flight events), and
``/ddpi/tracking_error`` (position and attitude errors for plots).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from ddpi_mav.flightlog import foxglove as fx
from ddpi_mav.flightlog import schema as sc
from ddpi_mav.frames import euler_from_quat, quat_from_euler, wrap_pi
from ddpi_mav.link.px4_modes import decode_custom_mode
from ddpi_mav.link.statustext import StatusTextJoiner

TF_TOPIC = "/foxglove/tf"
POSE_TOPIC = "/foxglove/pose"
PATH_TOPIC = "/foxglove/path"
REFERENCE_POSE_TOPIC = "/foxglove/reference/pose"
REFERENCE_PATH_TOPIC = "/foxglove/reference/path"
SETPOINT_ATTITUDE_TOPIC = "/foxglove/setpoint/attitude"
LOCATION_TOPIC = "/foxglove/location"
LOG_TOPIC = "/foxglove/log"

#: (topic, JSON Schema, message, log_time_ns, publish_time_ns)
Output = tuple[str, dict[str, Any], dict[str, Any], int, int]

MAVLINK_NAMES = frozenset({"ATTITUDE", "ATTITUDE_QUATERNION", "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT",
                           "STATUSTEXT", "HEARTBEAT"})
_MAV_AUTOPILOT_PX4, _MAV_AUTOPILOT_INVALID, _ARMED_FLAG = 12, 8, 128
_IDENTITY = (1.0, 0.0, 0.0, 0.0)
_QUIET_STOPS = ("DURATION_ELAPSED",)


def _ns(t_s: float | None) -> int:
    return round(t_s * 1e9) if t_s is not None and math.isfinite(t_s) else 0


def _finite(*vectors: Sequence[float] | None) -> bool:
    """True when every vector is given and all its components are finite (Foxglove wants numbers)."""
    return all(v is not None and all(x is not None and math.isfinite(x) for x in v) for v in vectors)


def _q_of_euler(euler: Sequence[float]) -> tuple[float, ...]:
    return tuple(float(x) for x in quat_from_euler(*euler[:3]))


class _Path:
    """A decimated path (a point every ``step_s``, at most ``max_points``: thinned by 2 when full).

    Each message holds the whole path so far (Foxglove draws the latest one), so it is re-sent
    every ``period_s`` or ``growth`` times the time since the first point, whichever is longer:
    the log holds a few times the final path, not its square.
    """

    def __init__(self, topic: str, step_s: float, period_s: float, max_points: int, growth: float = 0.2) -> None:
        self.topic, self.step_s, self.period_s, self.max_points = topic, step_s, period_s, max_points
        self.growth = growth
        self.poses: list[dict[str, Any]] = []
        self._t_point = self._t_sent = self._t_first = -math.inf
        self.last: tuple[int, float] | None = None

    def add(self, t_s: float, t_ns: int, p: Sequence[float], q: Sequence[float]) -> Output | None:
        if t_s < self._t_point:  # the vehicle clock went back (reboot): start again
            self.poses, self._t_point, self._t_sent = [], -math.inf, -math.inf
        if t_s - self._t_point >= self.step_s:
            self._t_point = t_s
            self.poses.append(fx.pose(p, q))
            if len(self.poses) > self.max_points:
                self.poses, self.step_s = self.poses[::2], 2 * self.step_s
        if len(self.poses) == 1:
            self._t_first = t_s
        self.last = (t_ns, t_s)
        if t_s - self._t_sent >= max(self.period_s, self.growth * (t_s - self._t_first)):
            self._t_sent = t_s
            return self.message(t_ns, t_s)
        return None

    def message(self, t_ns: int, t_s: float) -> Output:
        return (self.topic, fx.SCHEMAS["foxglove.PosesInFrame"], fx.poses_in_frame(t_ns, list(self.poses)),
                t_ns, _ns(t_s))


class FoxgloveMirror:
    """Derive Foxglove messages from logged MAVLink messages and ``/ddpi/*`` fields (see module doc)."""

    def __init__(self, rate_hz: float = 25.0, fix_rate_hz: float = 10.0, path_step_s: float = 0.1,
                 path_period_s: float = 1.0, path_max_points: int = 1000) -> None:
        self.period_s, self.fix_period_s = 1.0 / rate_hz, 1.0 / fix_rate_hz
        self.paths = {k: _Path(k, path_step_s, path_period_s, path_max_points) for k in (PATH_TOPIC,
                                                                                       REFERENCE_PATH_TOPIC)}
        self.p_ned: tuple[float, float, float] | None = None
        self.euler: tuple[float, float, float] | None = None
        self.q: tuple[float, ...] | None = None
        self._q_messages = False
        self._setpoint_q = False
        self._due_at: dict[str, float] = {}
        self._text = StatusTextJoiner()
        self._mode: tuple[str, bool] | None = None

    # -- inputs --------------------------------------------------------------------------------
    def mavlink(self, name: str, msg: Any, t_ns: int, t_boot_s: float | None) -> list[Output]:
        """Messages derived from one MAVLink message (``name`` its type) logged at ``t_ns``."""
        if name == "LOCAL_POSITION_NED":
            self.p_ned = (msg.x, msg.y, msg.z)
            return self._vehicle(t_ns, t_boot_s)
        if name == "ATTITUDE":
            self.euler = (msg.roll, msg.pitch, msg.yaw)
            if not self._q_messages:
                self.q = None  # computed when needed
        elif name == "ATTITUDE_QUATERNION":
            self._q_messages, self.q = True, (msg.q1, msg.q2, msg.q3, msg.q4)
        elif name == "GLOBAL_POSITION_INT":
            return self._location(msg, t_ns, t_boot_s)
        elif name == "STATUSTEXT":
            return self._statustext(msg, t_ns, t_boot_s)
        elif name == "HEARTBEAT":
            return self._heartbeat(msg, t_ns, t_boot_s)
        return []

    def fields(self, topic: str, fields: dict[str, Any], t_ns: int) -> list[Output]:
        """Messages derived from one ``/ddpi/*`` field dict logged at ``t_ns``."""
        if topic == sc.REFERENCE_TOPIC:
            return self._reference(fields, t_ns)
        if topic == sc.SETPOINT_TOPIC:
            q = fields.get("q_wxyz")
            self._setpoint_q = q is not None
            return self._setpoint(q, fields.get("t_boot_s"), t_ns) if q is not None else []
        if topic == sc.EVENT_TOPIC:
            return [self._event(fields, t_ns)]
        return []

    def finish(self) -> list[Output]:
        """The complete paths, for the end of the log."""
        return [path.message(*path.last) for path in self.paths.values() if path.last is not None]

    # -- the vehicle ---------------------------------------------------------------------------
    def attitude_q(self) -> tuple[float, ...] | None:
        """The latest vehicle attitude quaternion [w, x, y, z] (body FRD -> NED), if any."""
        if self.q is None and self.euler is not None:
            self.q = _q_of_euler(self.euler)
        return self.q

    def _due(self, key: str, t_s: float | None, period_s: float) -> bool:
        """True (and remembered) when ``period_s`` of vehicle time passed since ``key`` was last due.

        Without a vehicle time always due; a clock going back (a reboot) restarts the count.
        """
        t = t_s if t_s is not None and math.isfinite(t_s) else math.inf
        last = self._due_at.get(key, -math.inf)
        if t == math.inf or t - last >= period_s - 1e-6 or t < last:  # 1 us: rounding of ms stamps
            self._due_at[key] = t
            return True
        return False

    def _vehicle(self, t_ns: int, t_s: float | None) -> list[Output]:
        q = self.attitude_q()
        if not _finite(q, self.p_ned) or not self._due(POSE_TOPIC, t_s, self.period_s):
            return []
        p, publish = self.p_ned, _ns(t_s)
        out: list[Output] = [
            (TF_TOPIC, fx.SCHEMAS["foxglove.FrameTransforms"], fx.frame_transforms(t_ns, p, q), t_ns, publish),
            (POSE_TOPIC, fx.SCHEMAS["foxglove.PoseInFrame"], fx.pose_in_frame(t_ns, p, q), t_ns, publish)]
        if t_s is not None:
            path = self.paths[PATH_TOPIC].add(t_s, t_ns, p, q)
            if path is not None:
                out.append(path)
        return out

    def _location(self, msg: Any, t_ns: int, t_s: float | None) -> list[Output]:
        if (msg.lat == 0 and msg.lon == 0) or not self._due(LOCATION_TOPIC, t_s, self.fix_period_s):
            return []  # no fix yet
        fix = fx.location_fix(t_ns, msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3)
        return [(LOCATION_TOPIC, fx.SCHEMAS["foxglove.LocationFix"], fix, t_ns, _ns(t_s))]

    def _statustext(self, msg: Any, t_ns: int, t_s: float | None) -> list[Output]:
        """One Log per status text (MAVLink 2 chunks joined first)."""
        text = self._text.feed(msg)
        if text is None:
            return []
        return [self._log(t_ns, t_s, fx.severity_level(int(msg.severity)), text, "vehicle")]

    def _heartbeat(self, msg: Any, t_ns: int, t_s: float | None) -> list[Output]:
        if msg.autopilot == _MAV_AUTOPILOT_INVALID:
            return []  # a ground station or companion, not the autopilot
        mode = decode_custom_mode(msg.custom_mode) if msg.autopilot == _MAV_AUTOPILOT_PX4 else str(msg.custom_mode)
        state = (mode, bool(msg.base_mode & _ARMED_FLAG))
        if state == self._mode:
            return []
        self._mode = state
        text = f"mode {mode}, {'armed' if state[1] else 'disarmed'}"
        return [self._log(t_ns, t_s, fx.LOG_LEVELS["INFO"], text, "vehicle")]

    # -- the companion -------------------------------------------------------------------------
    def _reference(self, f: dict[str, Any], t_ns: int) -> list[Output]:
        p, t_s, euler_d = f.get("p_ned_m"), f.get("t_boot_s"), f.get("euler_d_rad")
        if t_s is None or not _finite(p):
            return []
        if euler_d is not None and not _finite(euler_d):
            euler_d = None
        yaw = f.get("yaw_d_rad", euler_d[2] if euler_d is not None else None)
        q_ref = _q_of_euler((0.0, 0.0, yaw)) if _finite((yaw,)) else _IDENTITY
        out: list[Output] = []
        if self._due(REFERENCE_POSE_TOPIC, t_s, self.period_s):
            out.append((REFERENCE_POSE_TOPIC, fx.SCHEMAS["foxglove.PoseInFrame"], fx.pose_in_frame(t_ns, p, q_ref),
                        t_ns, _ns(t_s)))
            out.extend(self._error(p, euler_d, t_s, t_ns))
            if euler_d is not None and not self._setpoint_q:  # torque set-points: the attitude asked of them
                out.extend(self._setpoint(_q_of_euler(euler_d), t_s, t_ns, due=True))
        path = self.paths[REFERENCE_PATH_TOPIC].add(t_s, t_ns, p, q_ref)
        return out + ([path] if path is not None else [])

    def _setpoint(self, q: Sequence[float], t_s: float | None, t_ns: int, due: bool = False) -> list[Output]:
        if not _finite(self.p_ned, q) or not (due or self._due(SETPOINT_ATTITUDE_TOPIC, t_s, self.period_s)):
            return []
        return [(SETPOINT_ATTITUDE_TOPIC, fx.SCHEMAS["foxglove.PoseInFrame"], fx.pose_in_frame(t_ns, self.p_ned, q),
                 t_ns, _ns(t_s))]

    def _error(self, p_ref: Sequence[float], euler_d: Sequence[float] | None, t_s: float,
               t_ns: int) -> list[Output]:
        """Position error (vehicle - reference, NED m) and attitude error (rad, wrapped) at the latest state."""
        if not _finite(self.p_ned):
            return []
        e_p = [float(a - b) for a, b in zip(self.p_ned, p_ref)]
        fields: dict[str, Any] = {"t_boot_s": t_s, "p_err_ned_m": e_p, "p_err_m": math.sqrt(sum(e * e for e in e_p))}
        euler = self.euler
        if euler is None and self.q is not None:
            euler = tuple(euler_from_quat(self.q))
        if euler_d is not None and euler is not None:
            fields["att_err_rad"] = [float(wrap_pi(a - b)) for a, b in zip(euler, euler_d)]
        return [(sc.TRACKING_ERROR_TOPIC, sc.ddpi_schema(sc.TRACKING_ERROR_TOPIC), fields, t_ns, _ns(t_s))]

    def _event(self, f: dict[str, Any], t_ns: int) -> Output:
        reason = f.get("stop_reason")
        level = fx.LOG_LEVELS["INFO"]
        if reason is not None and reason not in _QUIET_STOPS:
            level = fx.LOG_LEVELS["ERROR" if reason == "ERROR" else "WARNING"]
        text = str(f.get("event", "?")) + (f": {reason}" if reason is not None else "")
        if f.get("detail"):
            text += f" ({f['detail']})"
        return self._log(t_ns, f.get("t_boot_s"), level, text, "ddpi")

    def _log(self, t_ns: int, t_s: float | None, level: int, text: str, name: str) -> Output:
        return (LOG_TOPIC, fx.SCHEMAS["foxglove.Log"], fx.log(t_ns, level, text, name), t_ns, _ns(t_s))
