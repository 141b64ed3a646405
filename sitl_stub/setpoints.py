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

MAV_FRAME_LOCAL_NED, MAV_FRAME_BODY_NED = 1, 8
FORCE_SET = 512  # POSITION_TARGET_TYPEMASK_FORCE_SET
YAW_IGNORE, YAW_RATE_IGNORE = 1024, 2048


def _masked(values: Vec3, mask: int, first_bit: int) -> Vec3:
    """NaN where the type_mask ignores a component (bits first_bit .. first_bit + 2)."""
    return tuple(math.nan if mask & (1 << (first_bit + k)) else float(v)  # type: ignore[return-value]
                 for k, v in enumerate(values))


def _body_vector(values: Vec3, mask: int, first_bit: int) -> Vec3 | None:
    """A body-frame vector with ignored components as 0, or None when any component is ignored (PX4 rule)."""
    if mask & (7 << first_bit):
        return None
    return (float(values[0]), float(values[1]), float(values[2]))


def _yaw_rotated(v: Vec3, psi: float) -> Vec3:
    c, s = math.cos(psi), math.sin(psi)
    return (c * v[0] - s * v[1], s * v[0] + c * v[1], v[2])


def local_ned_target(frame: int, mask: int, p: Vec3, v: Vec3, a: Vec3, yaw: float, yaw_rate: float,
                     q_wxyz: quat.Quat) -> PositionTarget | str:
    """SET_POSITION_TARGET_LOCAL_NED as PX4 v1.14 ``mavlink_receiver`` decodes it, or the refusal text.

    LOCAL_NED: position/velocity/acceleration in NED as given. BODY_NED: positions ignored, velocity
    rotated by the current yaw only, acceleration by the full attitude ``q_wxyz`` (body -> NED); a vector
    with any component ignored is ignored whole. Every other frame (LOCAL_OFFSET_NED, BODY_OFFSET_NED
    included) is unsupported. Yaw / yaw rate are NaN where ignored."""
    if frame == MAV_FRAME_LOCAL_NED:
        pos, vel, acc = _masked(p, mask, 0), _masked(v, mask, 3), _masked(a, mask, 6)
    elif frame == MAV_FRAME_BODY_NED:
        nan3 = (math.nan, math.nan, math.nan)
        vb, ab = _body_vector(v, mask, 3), _body_vector(a, mask, 6)
        pos = nan3
        vel = nan3 if vb is None else _yaw_rotated(vb, quat.yaw_of(q_wxyz))
        acc = nan3 if ab is None else quat.rotate_to_body(quat.conj(q_wxyz), ab)
    else:
        return f"SET_POSITION_TARGET_LOCAL_NED coordinate frame {frame} unsupported"
    if any(math.isfinite(c) for c in acc) and mask & FORCE_SET:
        return "SET_POSITION_TARGET_LOCAL_NED force not supported"
    if not any(math.isfinite(c) for c in (*pos, *vel, *acc)):
        return "SET_POSITION_TARGET_LOCAL_NED invalid"
    return PositionTarget(pos, vel, acc, math.nan if mask & YAW_IGNORE else float(yaw),
                          math.nan if mask & YAW_RATE_IGNORE else float(yaw_rate))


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
