"""PX4 v1.14's multicopter controllers with PX4's structure (pure, plain floats), for ``--profile px4``.

* ``Px4AttitudeController``: ``mc_att_control`` AttitudeControl (quaternion P on the reduced attitude,
  yaw weighted by MC_YAW_WEIGHT, yaw-rate feed-forward, rate limits) and ``mc_rate_control``
  RateControl (P + I + D on the measured angular acceleration + FF, all scaled by MC_*RATE_K; the
  integrator fades with large errors, MC_*_INT_LIM). Torque set-points are unclamped: the control
  allocation saturates.
* ``Px4PositionController``: ``mc_pos_control`` PositionControl (position P -> velocity PID with D on
  the low-passed velocity derivative (MPC_VELD_LP) and feed-forward -> acceleration -> thrust vector
  with MPC_TILTMAX_AIR, vertical priority with MPC_THR_XY_MARG, tracking anti-windup
  horizontally; hover thrust MPC_THR_HOVER; MPC_ACC_DECOUPLE on).

Same call interface as ``control.AttitudeController`` / ``control.PositionController`` (the stub's
autopilot uses either). NED world, FRD body, rad, rad/s, m, m/s, m/s^2; ``dt_s`` is PX4's 4 ms loop.
"""

from __future__ import annotations

import math

from sitl_stub import quat
from sitl_stub.control import Vec3
from sitl_stub.filters import LowPass1p, LowPass2p
from sitl_stub.px4params import ParamTable

G = 9.80665  # CONSTANTS_ONE_G


def _clamp(v: float, lo: float, hi: float) -> float:
    return lo if v < lo else hi if v > hi else v


def quat_between(src: Vec3, dst: Vec3) -> quat.Quat:
    """Shortest rotation taking unit vector ``src`` to ``dst`` (matrix::Quaternion(src, dst))."""
    cx, cy, cz = src[1] * dst[2] - src[2] * dst[1], src[2] * dst[0] - src[0] * dst[2], src[0] * dst[1] - src[1] * dst[0]
    d = src[0] * dst[0] + src[1] * dst[1] + src[2] * dst[2]
    if math.sqrt(cx * cx + cy * cy + cz * cz) < 1e-5 and d < 0:  # opposite: any perpendicular axis
        return (0.0, 1.0, 0.0, 0.0) if abs(src[0]) < 0.9 else (0.0, 0.0, 1.0, 0.0)
    w = d + math.sqrt(d * d + cx * cx + cy * cy + cz * cz)
    n = math.sqrt(w * w + cx * cx + cy * cy + cz * cz)
    return (w / n, cx / n, cy / n, cz / n)


class Px4AttitudeController:
    """Attitude P and rate PID at PX4's loop rate (1 / ``dt_s``)."""

    AXES = ("ROLL", "PITCH", "YAW")
    INT_LIM = ("MC_RR_INT_LIM", "MC_PR_INT_LIM", "MC_YR_INT_LIM")

    def __init__(self, t: ParamTable, dt_s: float) -> None:
        self.dt_s = dt_s
        self.yaw_w = _clamp(t["MC_YAW_WEIGHT"], 0.0, 1.0)
        p = [t["MC_ROLL_P"], t["MC_PITCH_P"], t["MC_YAW_P"]]
        if self.yaw_w > 1e-4:
            p[2] /= self.yaw_w  # PX4 compensates the yaw weight's rescaling
        self.att_p = tuple(p)
        self.rate_max = tuple(math.radians(t[f"MC_{a}RATE_MAX"]) for a in self.AXES)
        k = [t[f"MC_{a}RATE_K"] for a in self.AXES]
        self.kp = tuple(k[i] * t[f"MC_{a}RATE_P"] for i, a in enumerate(self.AXES))
        self.ki = tuple(k[i] * t[f"MC_{a}RATE_I"] for i, a in enumerate(self.AXES))
        self.kd = tuple(k[i] * t[f"MC_{a}RATE_D"] for i, a in enumerate(self.AXES))
        self.kff = tuple(t[f"MC_{a}RATE_FF"] for a in self.AXES)
        self.int_lim = tuple(t[n] for n in self.INT_LIM)
        self._dgyro = LowPass2p(1.0 / dt_s, t["IMU_DGYRO_CUTOFF"])
        self.reset()

    def reset(self) -> None:
        self._i = [0.0, 0.0, 0.0]
        self._prev: Vec3 | None = None
        self._dgyro.reset((0.0, 0.0, 0.0))

    def rates_for(self, q: quat.Quat, q_sp: quat.Quat, yaw_rate_ff: float = 0.0) -> Vec3:
        """Body-rate set-point (rad/s) from AttitudeControl::update; yaw-rate feed-forward about NED down."""
        e_z, e_z_d = quat.body_z(q), quat.body_z(q_sp)
        qd_red = quat_between(e_z, e_z_d)
        qd_red = q_sp if abs(qd_red[1]) > 1 - 1e-5 or abs(qd_red[2]) > 1 - 1e-5 else quat.mul(qd_red, q)
        q_mix = quat.mul(quat.conj(qd_red), q_sp)
        if q_mix[0] < 0:
            q_mix = (-q_mix[0], -q_mix[1], -q_mix[2], -q_mix[3])
        w0, w3 = _clamp(q_mix[0], -1.0, 1.0), _clamp(q_mix[3], -1.0, 1.0)
        qd = quat.mul(qd_red, (math.cos(self.yaw_w * math.acos(w0)), 0.0, 0.0, math.sin(self.yaw_w * math.asin(w3))))
        qe = quat.mul(quat.conj(q), qd)
        s = 2.0 if qe[0] >= 0 else -2.0
        rates = [self.att_p[k] * s * qe[k + 1] for k in range(3)]
        if yaw_rate_ff and math.isfinite(yaw_rate_ff):
            down = quat.rotate_to_body(q, (0.0, 0.0, 1.0))
            rates = [r + yaw_rate_ff * d for r, d in zip(rates, down)]
        m = self.rate_max
        return (_clamp(rates[0], -m[0], m[0]), _clamp(rates[1], -m[1], m[1]), _clamp(rates[2], -m[2], m[2]))

    def torques_for(self, omega: Vec3, omega_sp: Vec3) -> Vec3:
        """Torque set-points (normalised, unclamped) from RateControl::update; D acts on the filtered
        derivative of the measured rate (IMU_DGYRO_CUTOFF)."""
        prev = self._prev if self._prev is not None else omega
        self._prev = omega
        inv = 1.0 / self.dt_s
        accel = self._dgyro.apply(((omega[0] - prev[0]) * inv, (omega[1] - prev[1]) * inv, (omega[2] - prev[2]) * inv))
        out = []
        for k in range(3):
            err = omega_sp[k] - omega[k]
            out.append(self.kp[k] * err + self._i[k] - self.kd[k] * accel[k] + self.kff[k] * omega_sp[k])
            f = err / math.radians(400.0)
            f = max(0.0, 1.0 - f * f)
            self._i[k] = _clamp(self._i[k] + f * self.ki[k] * err * self.dt_s, -self.int_lim[k], self.int_lim[k])
        return (out[0], out[1], out[2])


class Px4PositionController:
    """PositionControl: ``velocity_for`` -> ``accel_for`` -> ``thrust_attitude_for`` once per loop."""

    def __init__(self, t: ParamTable, dt_s: float) -> None:
        self.dt_s = dt_s
        self.pos_p = (t["MPC_XY_P"], t["MPC_XY_P"], t["MPC_Z_P"])
        self.vel_p = (t["MPC_XY_VEL_P_ACC"], t["MPC_XY_VEL_P_ACC"], t["MPC_Z_VEL_P_ACC"])
        self.vel_i = (t["MPC_XY_VEL_I_ACC"], t["MPC_XY_VEL_I_ACC"], t["MPC_Z_VEL_I_ACC"])
        self.vel_d = (t["MPC_XY_VEL_D_ACC"], t["MPC_XY_VEL_D_ACC"], t["MPC_Z_VEL_D_ACC"])
        self.vel_max_xy, self.vel_up, self.vel_dn = t["MPC_XY_VEL_MAX"], t["MPC_Z_VEL_MAX_UP"], t["MPC_Z_VEL_MAX_DN"]
        self.tilt = math.radians(t["MPC_TILTMAX_AIR"])
        self.thr_min, self.thr_max, self.xy_marg = t["MPC_THR_MIN"], t["MPC_THR_MAX"], t["MPC_THR_XY_MARG"]
        self.hover = t["MPC_THR_HOVER"]
        self._veld_lp = t["MPC_VELD_LP"]
        self.reset()

    def reset(self) -> None:
        self._int = [0.0, 0.0, 0.0]
        self._v_prev: Vec3 | None = None
        self._vel_dot = LowPass1p(1.0 / self.dt_s, self._veld_lp)
        self._vel_err: list[float] | None = None

    def velocity_for(self, p: Vec3, p_sp: Vec3, v_ff: Vec3, climb_max: float | None = None) -> Vec3:
        """_positionControl: P on position plus velocity feed-forward; horizontal limit prioritises the P part."""
        vp = [self.pos_p[k] * (p_sp[k] - p[k]) if math.isfinite(p_sp[k]) else 0.0 for k in range(3)]
        ff = [v_ff[k] if math.isfinite(v_ff[k]) else 0.0 for k in range(3)]
        vxy = _constrain_xy((vp[0], vp[1]), (ff[0], ff[1]), self.vel_max_xy)
        up = self.vel_up if climb_max is None else min(climb_max, self.vel_up)
        return (vxy[0], vxy[1], _clamp(vp[2] + ff[2], -up, self.vel_dn))

    def accel_for(self, v: Vec3, v_sp: Vec3, a_ff: Vec3) -> Vec3:
        """_velocityControl's PID (D on the filtered velocity derivative) plus acceleration feed-forward."""
        prev = self._v_prev if self._v_prev is not None else v
        self._v_prev = v
        inv = 1.0 / self.dt_s
        vd = self._vel_dot.apply(((v[0] - prev[0]) * inv, (v[1] - prev[1]) * inv, (v[2] - prev[2]) * inv))
        self._int[2] = _clamp(self._int[2], -G, G)
        err = [v_sp[k] - v[k] for k in range(3)]
        self._vel_err = err
        return tuple((a_ff[k] if math.isfinite(a_ff[k]) else 0.0) + self.vel_p[k] * err[k] + self._int[k]
                     - self.vel_d[k] * vd[k] for k in range(3))  # type: ignore[return-value]

    def thrust_attitude_for(self, a_sp: Vec3, yaw_sp: float) -> tuple[quat.Quat, float]:
        """_accelerationControl + thrust limits + anti-windup; attitude set-point and collective thrust 0..1."""
        bz = _limit_tilt(_unit((-a_sp[0], -a_sp[1], G)), self.tilt)
        thr_z = a_sp[2] * (self.hover / G) - self.hover
        collective = min(thr_z / bz[2], -self.thr_min)
        thr = [bz[0] * collective, bz[1] * collective, bz[2] * collective]
        err, self._vel_err = self._vel_err, None
        if err is not None and ((thr[2] >= -self.thr_min and err[2] >= 0) or (thr[2] <= -self.thr_max and err[2] <= 0)):
            err[2] = 0.0
        xy = math.hypot(thr[0], thr[1])
        tmax2 = self.thr_max * self.thr_max
        thr[2] = max(thr[2], -math.sqrt(tmax2 - min(xy, self.xy_marg) ** 2))
        xy_max = math.sqrt(max(tmax2 - thr[2] * thr[2], 0.0))
        if xy > xy_max:
            thr[0], thr[1] = thr[0] / xy * xy_max, thr[1] / xy * xy_max
        if err is not None:
            produced = (thr[0] * G / self.hover, thr[1] * G / self.hover)
            lim = produced if a_sp[0] ** 2 + a_sp[1] ** 2 > produced[0] ** 2 + produced[1] ** 2 else (a_sp[0], a_sp[1])
            arw = 2.0 / self.vel_p[0]
            err[0] -= arw * (a_sp[0] - lim[0])
            err[1] -= arw * (a_sp[1] - lim[1])
            for k in range(3):
                if math.isfinite(err[k]):
                    self._int[k] += err[k] * self.vel_i[k] * self.dt_s
        norm = math.sqrt(thr[0] ** 2 + thr[1] ** 2 + thr[2] ** 2)
        b3 = (-thr[0] / norm, -thr[1] / norm, -thr[2] / norm) if norm > 1e-9 else (0.0, 0.0, 1.0)
        return quat.from_body_z(b3, yaw_sp), norm


def _unit(v: Vec3) -> Vec3:
    n = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    return (v[0] / n, v[1] / n, v[2] / n)


def _limit_tilt(bz: Vec3, tilt_max: float) -> Vec3:
    """ControlMath::limitTilt against the world down axis."""
    angle = math.acos(_clamp(bz[2], -1.0, 1.0))
    if angle <= tilt_max:
        return bz
    h = math.hypot(bz[0], bz[1])
    if h < 1e-9:
        return (0.0, 0.0, 1.0)
    s = math.sin(tilt_max) / h
    return (bz[0] * s, bz[1] * s, math.cos(tilt_max))


def _constrain_xy(v0: tuple[float, float], v1: tuple[float, float], vmax: float) -> tuple[float, float]:
    """ControlMath::constrainXY: v0 + v1 limited to ``vmax``, keeping as much of v0 as possible."""
    s = (v0[0] + v1[0], v0[1] + v1[1])
    if math.hypot(*s) <= vmax:
        return s
    n0 = math.hypot(*v0)
    if n0 >= vmax:
        return (v0[0] / n0 * vmax, v0[1] / n0 * vmax)
    if math.hypot(*v1) < 1e-3:
        return (v0[0] / n0 * vmax, v0[1] / n0 * vmax) if n0 > 0 else (0.0, 0.0)
    # largest k with |v0 + k v1| = vmax
    a = v1[0] ** 2 + v1[1] ** 2
    b = 2 * (v0[0] * v1[0] + v0[1] * v1[1])
    c = n0 * n0 - vmax * vmax
    k = (-b + math.sqrt(b * b - 4 * a * c)) / (2 * a)
    return (v0[0] + k * v1[0], v0[1] + k * v1[1])


def make_controllers(t: ParamTable, _gravity_m_s2: float, dt_s: float) -> tuple[Px4AttitudeController,
                                                                                Px4PositionController]:
    """The attitude and position controllers of the px4 profile (the autopilot's ``controllers`` factory)."""
    return Px4AttitudeController(t, dt_s), Px4PositionController(t, dt_s)
