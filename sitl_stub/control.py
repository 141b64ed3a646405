"""Onboard controllers of the stub autopilot, PX4-like (pure, plain floats).

* ``AttitudeController``: attitude error (quaternion) -> P -> body-rate set-point -> PI -> normalised
  torques -1..1 (the PX4 ``mc_att_control`` / ``mc_rate_control`` cascade, without the yaw weight).
* ``PositionController``: position P -> velocity PID -> acceleration -> collective thrust + attitude
  (PX4 ``PositionControl`` and ``ControlMath::thrustToAttitude`` with its tilt limit).

Gains come from the PX4-named parameter table (``px4params``); all angles rad, rates rad/s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sitl_stub import quat
from sitl_stub.px4params import ParamTable

Vec3 = tuple[float, float, float]
NAN3: Vec3 = (math.nan, math.nan, math.nan)
RATE_I_LIMIT = 0.3  # rate integrator limit, normalised torque


def _clamp(v: float, lo: float, hi: float) -> float:
    return lo if v < lo else hi if v > hi else v


@dataclass(frozen=True)
class AttitudeGains:
    """MC_*_P (1/s), MC_*RATE_P (torque/(rad/s)), MC_*RATE_I (torque/rad), rate limits (rad/s)."""

    att_p: Vec3
    rate_p: Vec3
    rate_i: Vec3
    rate_max: Vec3

    @classmethod
    def from_params(cls, t: ParamTable) -> "AttitudeGains":
        axes = ("ROLL", "PITCH", "YAW")
        return cls(
            tuple(t[f"MC_{a}_P"] for a in axes),  # type: ignore[arg-type]
            tuple(t[f"MC_{a}RATE_P"] for a in axes),  # type: ignore[arg-type]
            tuple(t[f"MC_{a}RATE_I"] for a in axes),  # type: ignore[arg-type]
            tuple(math.radians(t[f"MC_{a}RATE_MAX"]) for a in axes),  # type: ignore[arg-type]
        )


class AttitudeController:
    """Attitude P and rate PI at the physics rate ``dt_s``; integrator state inside."""

    def __init__(self, gains: AttitudeGains, dt_s: float) -> None:
        self.gains = gains
        self.dt_s = dt_s
        self._i = [0.0, 0.0, 0.0]

    def reset(self) -> None:
        self._i = [0.0, 0.0, 0.0]

    def rates_for(self, q: quat.Quat, q_sp: quat.Quat, yaw_rate_ff: float = 0.0) -> Vec3:
        """Body-rate set-point (rad/s) driving attitude ``q`` to ``q_sp``; yaw-rate feed-forward about NED down."""
        qe = quat.mul(quat.conj(q), q_sp)
        s = 2.0 if qe[0] >= 0 else -2.0  # shortest way round
        g = self.gains
        rates = [g.att_p[k] * s * qe[k + 1] for k in range(3)]
        if yaw_rate_ff:
            down_body = quat.rotate_to_body(q, (0.0, 0.0, 1.0))
            rates = [r + yaw_rate_ff * d for r, d in zip(rates, down_body)]
        return tuple(_clamp(r, -m, m) for r, m in zip(rates, g.rate_max))  # type: ignore[return-value]

    def torques_for(self, omega: Vec3, omega_sp: Vec3) -> Vec3:
        """Normalised torques (-1..1) from the body-rate error; the integrator does not wind up."""
        g = self.gains
        out = []
        for k in range(3):
            err = omega_sp[k] - omega[k]
            u = g.rate_p[k] * err + self._i[k]
            if -1.0 < u < 1.0 or (u >= 1.0) != (err > 0):
                self._i[k] = _clamp(self._i[k] + g.rate_i[k] * err * self.dt_s, -RATE_I_LIMIT, RATE_I_LIMIT)
            out.append(_clamp(u, -1.0, 1.0))
        return (out[0], out[1], out[2])


@dataclass(frozen=True)
class PositionGains:
    """PX4 MPC_* gains and limits (SI; tilt in rad) plus the hover thrust the controller assumes."""

    xy_p: float
    z_p: float
    xy_vel_p: float
    xy_vel_i: float
    xy_vel_d: float
    z_vel_p: float
    z_vel_i: float
    xy_vel_max: float
    z_vel_max_up: float
    z_vel_max_dn: float
    tilt_max_rad: float
    thr_min: float
    thr_max: float
    hover_thrust: float
    gravity_m_s2: float

    @classmethod
    def from_params(cls, t: ParamTable, gravity_m_s2: float) -> "PositionGains":
        return cls(t["MPC_XY_P"], t["MPC_Z_P"], t["MPC_XY_VEL_P_ACC"], t["MPC_XY_VEL_I_ACC"], t["MPC_XY_VEL_D_ACC"],
                   t["MPC_Z_VEL_P_ACC"], t["MPC_Z_VEL_I_ACC"], t["MPC_XY_VEL_MAX"], t["MPC_Z_VEL_MAX_UP"],
                   t["MPC_Z_VEL_MAX_DN"], math.radians(t["MPC_TILTMAX_AIR"]), t["MPC_THR_MIN"], t["MPC_THR_MAX"],
                   t["MPC_THR_HOVER"], gravity_m_s2)


class PositionController:
    """Cascaded position/velocity control producing (attitude set-point, normalised thrust)."""

    def __init__(self, gains: PositionGains, dt_s: float) -> None:
        self.gains = gains
        self.dt_s = dt_s
        self.reset()

    def reset(self) -> None:
        self._i = [0.0, 0.0, 0.0]
        self._v_prev: Vec3 | None = None

    def velocity_for(self, p: Vec3, p_sp: Vec3, v_ff: Vec3, climb_max: float | None = None) -> Vec3:
        """Velocity set-point (NED) from position error plus feed-forward; NaN components are ignored."""
        g = self.gains
        kp = (g.xy_p, g.xy_p, g.z_p)
        v = []
        for k in range(3):
            vk = v_ff[k] if math.isfinite(v_ff[k]) else 0.0
            if math.isfinite(p_sp[k]):
                vk += kp[k] * (p_sp[k] - p[k])
            v.append(vk)
        horiz = math.hypot(v[0], v[1])
        if horiz > g.xy_vel_max:
            v[0] *= g.xy_vel_max / horiz
            v[1] *= g.xy_vel_max / horiz
        up = g.z_vel_max_up if climb_max is None else min(climb_max, g.z_vel_max_up)
        v[2] = _clamp(v[2], -up, g.z_vel_max_dn)
        return (v[0], v[1], v[2])

    def accel_for(self, v: Vec3, v_sp: Vec3, a_ff: Vec3) -> Vec3:
        """Acceleration set-point (NED, m/s^2) from the velocity PID plus feed-forward."""
        g = self.gains
        kp = (g.xy_vel_p, g.xy_vel_p, g.z_vel_p)
        ki = (g.xy_vel_i, g.xy_vel_i, g.z_vel_i)
        kd = (g.xy_vel_d, g.xy_vel_d, 0.0)
        prev = self._v_prev if self._v_prev is not None else v
        self._v_prev = v
        a = []
        for k in range(3):
            err = v_sp[k] - v[k]
            self._i[k] = _clamp(self._i[k] + ki[k] * err * self.dt_s, -g.gravity_m_s2 / 2, g.gravity_m_s2 / 2)
            dv = (v[k] - prev[k]) / self.dt_s
            ff = a_ff[k] if math.isfinite(a_ff[k]) else 0.0
            a.append(kp[k] * err + self._i[k] - kd[k] * dv + ff)
        return (a[0], a[1], a[2])

    def thrust_attitude_for(self, a_sp: Vec3, yaw_sp: float) -> tuple[quat.Quat, float]:
        """Attitude set-point and thrust 0..1 realising ``a_sp`` (PX4 form, tilt-limited)."""
        g = self.gains
        bz = (-a_sp[0], -a_sp[1], g.gravity_m_s2)  # body z (down) axis in NED before the tilt limit
        n = math.sqrt(bz[0] ** 2 + bz[1] ** 2 + bz[2] ** 2)
        if math.acos(bz[2] / n) > g.tilt_max_rad:
            s = math.sin(g.tilt_max_rad) / math.hypot(bz[0], bz[1])
            b3 = (bz[0] * s, bz[1] * s, math.cos(g.tilt_max_rad))
        else:
            b3 = (bz[0] / n, bz[1] / n, bz[2] / n)
        thrust = g.hover_thrust * (g.gravity_m_s2 - a_sp[2]) / g.gravity_m_s2 / b3[2]
        q_sp = quat.from_body_z(b3, yaw_sp)
        return q_sp, _clamp(thrust, g.thr_min, g.thr_max)
