"""Pure conversions from pymavlink messages to typed samples (``ddpi_mav.samples``)."""

from __future__ import annotations

from typing import Any

from ddpi_mav.link.codec import dialect
from ddpi_mav.link.px4_modes import decode_custom_mode
from ddpi_mav.samples import AttitudeSample, HeartbeatSample, PositionSample

ARMED_FLAG = dialect.MAV_MODE_FLAG_SAFETY_ARMED
NOT_AUTOPILOT = dialect.MAV_AUTOPILOT_INVALID
#: vehicle types that are never the autopilot we fly (ground stations, companions, gimbals...)
NOT_VEHICLE_TYPES = frozenset({dialect.MAV_TYPE_GCS, dialect.MAV_TYPE_ONBOARD_CONTROLLER, dialect.MAV_TYPE_GIMBAL,
                               dialect.MAV_TYPE_ADSB, dialect.MAV_TYPE_CAMERA})


def attitude_sample(msg: Any, t_recv_ns: int) -> AttitudeSample:
    """AttitudeSample from ATTITUDE (30): ZYX Euler rad, body FRD rates rad/s."""
    return AttitudeSample(msg.time_boot_ms * 1e-3, t_recv_ns, msg.roll, msg.pitch, msg.yaw,
                          (msg.rollspeed, msg.pitchspeed, msg.yawspeed))


def position_sample(msg: Any, t_recv_ns: int) -> PositionSample:
    """PositionSample from LOCAL_POSITION_NED (32): metres and m/s, NED."""
    return PositionSample(msg.time_boot_ms * 1e-3, t_recv_ns, (msg.x, msg.y, msg.z), (msg.vx, msg.vy, msg.vz))


def heartbeat_sample(msg: Any, src: tuple[int, int], t_recv_ns: int) -> HeartbeatSample:
    """HeartbeatSample from HEARTBEAT (0): armed from base_mode bit 128, PX4 mode from custom_mode."""
    return HeartbeatSample(t_recv_ns, src[0], src[1], bool(msg.base_mode & ARMED_FLAG), int(msg.custom_mode),
                           decode_custom_mode(int(msg.custom_mode)), int(msg.system_status))


def is_autopilot_heartbeat(msg: Any) -> bool:
    """True for a HEARTBEAT sent by a flight controller (not a GCS, companion, camera...)."""
    return msg.autopilot != NOT_AUTOPILOT and msg.type not in NOT_VEHICLE_TYPES
