"""Typed telemetry and set-point samples exchanged between the link, the streamer and the log.

Frames and units are in the field names: NED world, FRD body, quaternions ``[w, x, y, z]``,
radians, metres, seconds. ``t_boot_s`` is the vehicle's boot time (from the message's own
``time_boot_ms`` / ``time_usec``); ``t_recv_ns`` / ``t_send_ns`` are host wall-clock times in
nanoseconds since the Unix epoch (``time.time_ns()``).
"""

from __future__ import annotations

from dataclasses import dataclass

from ddpi_mav.errors import DataError

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]


@dataclass(frozen=True, slots=True)
class AttitudeSample:
    """Attitude (ZYX Euler, rad) and body rates (FRD, rad/s) at vehicle time ``t_boot_s``."""

    t_boot_s: float
    t_recv_ns: int
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    omega_frd_rad_s: Vec3


@dataclass(frozen=True, slots=True)
class PositionSample:
    """Local position (m) and velocity (m/s), both NED, at vehicle time ``t_boot_s``."""

    t_boot_s: float
    t_recv_ns: int
    p_ned_m: Vec3
    v_ned_m_s: Vec3


@dataclass(frozen=True, slots=True)
class HeartbeatSample:
    """One autopilot HEARTBEAT: arming, PX4 mode (name and raw ``custom_mode``), MAV_STATE."""

    t_recv_ns: int
    sysid: int
    compid: int
    armed: bool
    custom_mode: int
    mode: str
    system_status: int


@dataclass(frozen=True, slots=True)
class SetpointSample:
    """A set-point exactly as sent (after saturation).

    ``kind`` is ``"attitude"`` (SET_ATTITUDE_TARGET: ``q_wxyz`` and collective ``thrust`` 0..1),
    ``"actuator"`` (SET_ACTUATOR_CONTROL_TARGET: normalised ``torque`` -1..1 and ``thrust``) or
    ``"position"`` (SET_POSITION_TARGET_LOCAL_NED, frame LOCAL_NED: ``p_ned_m``, ``v_ned_m_s``,
    ``a_ned_m_s2`` and ``yaw_rad``, each None when ignored; ``thrust`` NaN, the autopilot decides it).
    ``t_boot_s`` is the vehicle time the sender meant it for (its clock estimate at send time).
    """

    t_boot_s: float
    t_send_ns: int
    kind: str
    q_wxyz: Quat | None
    thrust: float
    torque: Vec3 | None = None
    p_ned_m: Vec3 | None = None
    v_ned_m_s: Vec3 | None = None
    a_ned_m_s2: Vec3 | None = None
    yaw_rad: float | None = None

    def __post_init__(self) -> None:
        if self.kind not in SETPOINT_KINDS:
            raise DataError(f"SetpointSample.kind must be one of {', '.join(SETPOINT_KINDS)}, got {self.kind!r}")


#: the ``kind`` values of :class:`SetpointSample` (and of ``/ddpi/setpoint``)
SETPOINT_KINDS = ("attitude", "actuator", "position")
