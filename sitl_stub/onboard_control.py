"""The stub's onboard control laws as values: a set-point and the state in, the ``Actuation`` of one step out.

States are the 13-vector (NED position m, NED velocity m/s, attitude quaternion wxyz, FRD body rates rad/s);
thrust and torques are normalised. The mode machine (``autopilot``) chooses which law runs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from sitl_stub import quat
from sitl_stub.control import AttitudeController, AttitudeGains, PositionController, PositionGains, Vec3
from sitl_stub.dynamics import State
from sitl_stub.px4params import ParamTable
from sitl_stub.setpoints import ActuatorTarget, Applied, AttitudeTarget


@dataclass
class Actuation:
    """Normalised commands for one step plus what the onboard controllers aimed at."""

    thrust: float = 0.0
    torque: Vec3 = (0.0, 0.0, 0.0)
    q_sp: quat.Quat | None = None
    rates_sp: Vec3 | None = None
    p_sp: Vec3 | None = None
    applied: Applied | None = None


def stub_controllers(params: ParamTable, gravity_m_s2: float, dt_s: float) -> tuple[Any, Any]:
    """The stub's own (attitude, position) controllers at period ``dt_s``."""
    return (AttitudeController(AttitudeGains.from_params(params), dt_s),
            PositionController(PositionGains.from_params(params, gravity_m_s2), dt_s))


def actuator_actuation(target: ActuatorTarget) -> Actuation:
    """Offboard actuator controls (roll, pitch, yaw torque, thrust) passed straight through."""
    c = target.controls
    return Actuation(c[3], (c[0], c[1], c[2]))


def attitude_actuation(att: Any, x: State, target: AttitudeTarget) -> Actuation:
    """Offboard attitude and/or body-rate set-point through the attitude controller ``att``."""
    q = x[6:10]
    rates = target.body_rates_rad_s
    if target.q_wxyz is not None:
        yaw_ff = rates[2] if math.isfinite(rates[2]) else 0.0
        rates_sp = att.rates_for(q, target.q_wxyz, yaw_ff)
    else:
        rates_sp = tuple(r if math.isfinite(r) else 0.0 for r in rates)
    torque = att.torques_for(x[10:13], rates_sp)
    return Actuation(target.thrust or 0.0, torque, target.q_wxyz, rates_sp)


def position_actuation(att: Any, pos: Any, x: State, p_sp: Vec3, v_ff: Vec3, a_ff: Vec3, yaw_sp: float,
                       yaw_rate: float = math.nan, climb_max: float | None = None) -> Actuation:
    """Position/velocity/acceleration set-point (NaN components unused) through the position controller
    ``pos`` and the attitude controller ``att``; ``yaw_sp`` (rad) finite, ``yaw_rate`` (rad/s) feed-forward."""
    p, v, q = x[0:3], x[3:6], x[6:10]
    if all(not math.isfinite(c) for c in (*p_sp, *v_ff)):
        a_sp = tuple(c if math.isfinite(c) else 0.0 for c in a_ff)
    else:
        v_sp = pos.velocity_for(p, p_sp, v_ff, climb_max)
        a_sp = pos.accel_for(v, v_sp, a_ff)
    q_sp, thrust = pos.thrust_attitude_for(a_sp, yaw_sp)
    rates_sp = att.rates_for(q, q_sp, yaw_rate if math.isfinite(yaw_rate) else 0.0)
    torque = att.torques_for(x[10:13], rates_sp)
    return Actuation(thrust, torque, q_sp, rates_sp, p_sp)
