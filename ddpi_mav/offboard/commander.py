"""The ``Commander`` protocol (arm, start offboard, send set-point, stop) and its MAVLink implementation.

A commander only *commands*; telemetry, the vehicle clock and logging stay with the
:class:`ddpi_mav.link.vehicle.Vehicle` it was built on, so every commander flies the same
streamer. Set-points arrive as :class:`ddpi_mav.samples.SetpointSample` values, already
saturated and stamped (``t_boot_s`` of the state they come from, ``t_send_ns`` just before
sending):

- ``kind="attitude"`` -> SET_ATTITUDE_TARGET (82), ``type_mask = 7`` (body rates ignored),
  ``q`` = body FRD -> NED quaternion (MAVLink's "NED to FRD" attitude), ``thrust`` 0..1;
- ``kind="actuator"`` -> SET_ACTUATOR_CONTROL_TARGET (139), group 0, ``controls[0..2]`` the
  normalised roll/pitch/yaw torques -1..1, ``controls[3]`` the thrust 0..1;
- ``kind="position"`` -> SET_POSITION_TARGET_LOCAL_NED (84), frame LOCAL_NED (1): position (m),
  velocity (m/s), acceleration (m/s^2) NED and yaw (rad); each part that is None is flagged ignored
  in ``type_mask`` (and sent as NaN), the yaw rate is always ignored (see :func:`position_type_mask`).
"""

from __future__ import annotations

import math
from typing import Any, Protocol, runtime_checkable

from ddpi_mav.samples import SetpointSample

#: SET_ATTITUDE_TARGET type_mask: ignore roll, pitch and yaw body rates (bits 0..2)
ATTITUDE_TYPE_MASK_IGNORE_RATES = 7
AUTOPILOT_COMPONENT = 1
MAV_FRAME_LOCAL_NED = 1
#: POSITION_TARGET_TYPEMASK bits: x/y/z (0..2), vx/vy/vz (3..5), afx/afy/afz (6..8), yaw (10), yaw rate (11)
IGNORE_POSITION, IGNORE_VELOCITY, IGNORE_ACCELERATION = 0b111, 0b111 << 3, 0b111 << 6
IGNORE_YAW, IGNORE_YAW_RATE = 1 << 10, 1 << 11
_NAN3 = (math.nan, math.nan, math.nan)


@runtime_checkable
class Commander(Protocol):
    """What the streamer needs from a command channel. All methods raise ``CommandError`` on refusal."""

    name: str

    async def open(self) -> None:
        """Get ready to command (connect, discover the autopilot)."""

    async def arm(self) -> None:
        """Arm the vehicle."""

    async def start_offboard(self) -> None:
        """Request OFFBOARD (after set-points have been streaming)."""

    async def send_setpoint(self, setpoint: SetpointSample) -> None:
        """Send one set-point now (never blocks on the network)."""

    async def stop(self, mode: str = "HOLD") -> None:
        """Stop streaming and request ``mode`` (``"HOLD"`` or ``"LAND"``)."""

    async def disarm(self) -> None:
        """Disarm (on the ground only: never forced)."""

    async def close(self) -> None:
        """Release resources; idempotent."""


def setpoint_controls(setpoint: SetpointSample) -> list[float]:
    """The 8 group-0 controls of an actuator set-point: torques, thrust, then zeros."""
    torque = setpoint.torque if setpoint.torque is not None else (0.0, 0.0, 0.0)
    return [float(torque[0]), float(torque[1]), float(torque[2]), float(setpoint.thrust), 0.0, 0.0, 0.0, 0.0]


def position_type_mask(setpoint: SetpointSample) -> int:
    """SET_POSITION_TARGET_LOCAL_NED ``type_mask`` of a position set-point: its None parts ignored, and the yaw rate."""
    mask = IGNORE_YAW_RATE
    for value, bits in ((setpoint.p_ned_m, IGNORE_POSITION), (setpoint.v_ned_m_s, IGNORE_VELOCITY),
                        (setpoint.a_ned_m_s2, IGNORE_ACCELERATION), (setpoint.yaw_rad, IGNORE_YAW)):
        if value is None:
            mask |= bits
    return mask


def position_fields(setpoint: SetpointSample) -> tuple[float, ...]:
    """x, y, z, vx, vy, vz, afx, afy, afz, yaw, yaw_rate of a position set-point (NaN where ignored)."""
    parts = [tuple(float(x) for x in v) if v is not None else _NAN3
             for v in (setpoint.p_ned_m, setpoint.v_ned_m_s, setpoint.a_ned_m_s2)]
    yaw = float(setpoint.yaw_rad) if setpoint.yaw_rad is not None else math.nan
    return (*parts[0], *parts[1], *parts[2], yaw, math.nan)


def encode_setpoint(mav: Any, setpoint: SetpointSample, target_system: int, target_component: int = AUTOPILOT_COMPONENT) -> Any:
    """The MAVLink message (a pymavlink object built with ``mav.*_encode``) for one set-point."""
    if setpoint.kind == "position":
        time_boot_ms = int(max(setpoint.t_boot_s, 0.0) * 1000.0) & 0xFFFFFFFF
        return mav.set_position_target_local_ned_encode(
            time_boot_ms, target_system, target_component, MAV_FRAME_LOCAL_NED, position_type_mask(setpoint),
            *position_fields(setpoint))
    if setpoint.kind == "attitude":
        q = [float(x) for x in setpoint.q_wxyz]
        time_boot_ms = int(max(setpoint.t_boot_s, 0.0) * 1000.0) & 0xFFFFFFFF
        return mav.set_attitude_target_encode(
            time_boot_ms, target_system, target_component, ATTITUDE_TYPE_MASK_IGNORE_RATES, q, 0.0, 0.0, 0.0,
            float(setpoint.thrust),
        )
    time_usec = int(max(setpoint.t_boot_s, 0.0) * 1e6)
    return mav.set_actuator_control_target_encode(time_usec, 0, target_system, target_component, setpoint_controls(setpoint))


class MavlinkCommander:
    """Commands through the package's own MAVLink link (:class:`ddpi_mav.link.vehicle.Vehicle`)."""

    name = "mavlink"

    def __init__(self, vehicle: Any) -> None:
        self.vehicle = vehicle

    async def open(self) -> None:
        return None

    async def arm(self) -> None:
        await self.vehicle.arm()

    async def start_offboard(self) -> None:
        await self.vehicle.set_mode("OFFBOARD")

    async def send_setpoint(self, setpoint: SetpointSample) -> None:
        self.vehicle.send(encode_setpoint(self.vehicle.codec.mav, setpoint, self.vehicle.sysid))

    async def stop(self, mode: str = "HOLD") -> None:
        await self.vehicle.set_mode(mode)

    async def disarm(self) -> None:
        await self.vehicle.disarm()

    async def close(self) -> None:
        return None
