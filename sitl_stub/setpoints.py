"""Offboard set-points as the autopilot sees them (decoded from MAVLink by ``handlers``)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from sitl_stub import quat
from sitl_stub.control import Vec3


@dataclass(frozen=True)
class AttitudeTarget:
    """SET_ATTITUDE_TARGET: attitude (None = ignored), body rates (NaN = ignored), thrust 0..1 (None = keep)."""

    q_wxyz: quat.Quat | None
    body_rates_rad_s: Vec3
    thrust: float | None
    type_mask: int = 0


@dataclass(frozen=True)
class ActuatorTarget:
    """SET_ACTUATOR_CONTROL_TARGET group 0: roll, pitch, yaw torque -1..1 and thrust 0..1."""

    controls: tuple[float, float, float, float]


@dataclass(frozen=True)
class PositionTarget:
    """SET_POSITION_TARGET_*: NED position/velocity/acceleration (NaN = ignored), yaw and yaw rate (NaN = ignored)."""

    p_ned_m: Vec3
    v_ned_m_s: Vec3
    a_ned_m_s2: Vec3
    yaw_rad: float = math.nan
    yaw_rate_rad_s: float = math.nan


Target = AttitudeTarget | ActuatorTarget | PositionTarget


@dataclass(frozen=True)
class Applied:
    """A set-point that took effect at ``t_s`` (start of the physics step), as applied (normalised, clamped)."""

    t_s: float
    target: Target


def _clamp(v: float, lo: float, hi: float) -> float:
    return lo if v < lo else hi if v > hi else v


def normalise_target(target: Target, previous_thrust: float) -> Target:
    """The set-point as the vehicle applies it: unit quaternion, thrust and torques clamped."""
    if isinstance(target, AttitudeTarget):
        q = None if target.q_wxyz is None else quat.normalize(target.q_wxyz)
        thrust = previous_thrust if target.thrust is None else _clamp(target.thrust, 0.0, 1.0)
        return AttitudeTarget(q, target.body_rates_rad_s, thrust, target.type_mask)
    if isinstance(target, ActuatorTarget):
        c = target.controls
        return ActuatorTarget((_clamp(c[0], -1, 1), _clamp(c[1], -1, 1), _clamp(c[2], -1, 1), _clamp(c[3], 0, 1)))
    return target
