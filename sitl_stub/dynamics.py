"""Rigid-body quadrotor dynamics in NED/FRD (pure; plain-float math for speed).

    m pdd = m g e3 - T R(q) e3 - k_v (v - wind)
    J wdot = tau - w x J w - k_w w
    qdot = q (x) (0, w) / 2

with T = thrust * max_thrust_n (thrust 0..1) and tau_i = u_i * max_torque_nm[i] (u_i -1..1),
m = mass + payload. Classical RK4 with a zero-order hold on the inputs over each step; the
quaternion is renormalised after every step. The state is a 13-tuple
(pn, pe, pd, vn, ve, vd, qw, qx, qy, qz, wx, wy, wz).

Ground contact at pd = 0 (the ground plane; up is negative): the vehicle cannot go below it.
While the net vertical force does not lift it, it rests there (velocity and body rates zero,
roll and pitch levelled, yaw kept) and ``landed`` is True. Actuator lag (``motor_tau_s``) is a
first-order filter on the commanded collective thrust and torques, discretised exactly per step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sitl_stub.params import VehicleParams

State = tuple[float, ...]

REST_STATE: State = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class BodyState:
    """Named view of a 13-tuple state."""

    p_ned_m: tuple[float, float, float]
    v_ned_m_s: tuple[float, float, float]
    q_wxyz: tuple[float, float, float, float]
    omega_frd_rad_s: tuple[float, float, float]

    @classmethod
    def from_tuple(cls, x: State) -> "BodyState":
        return cls(tuple(x[0:3]), tuple(x[3:6]), tuple(x[6:10]), tuple(x[10:13]))  # type: ignore[arg-type]

    def as_tuple(self) -> State:
        return (*self.p_ned_m, *self.v_ned_m_s, *self.q_wxyz, *self.omega_frd_rad_s)


def derivative(x: State, thrust_n: float, tau_nm: tuple[float, float, float], p: VehicleParams) -> State:
    """State derivative for total thrust ``thrust_n`` (N) and body torques ``tau_nm`` (N m)."""
    _pn, _pe, _pd, vn, ve, vd, qw, qx, qy, qz, wx, wy, wz = x
    m = p.total_mass_kg
    jx, jy, jz = p.inertia_kgm2
    kv, kw = p.drag_linear_n_s_m, p.drag_angular_nm_s_rad
    wind_n, wind_e, wind_d = p.wind_ned_m_s
    a = thrust_n / m
    return (
        vn, ve, vd,
        -a * 2 * (qx * qz + qw * qy) - kv * (vn - wind_n) / m,
        -a * 2 * (qy * qz - qw * qx) - kv * (ve - wind_e) / m,
        p.gravity_m_s2 - a * (1 - 2 * (qx * qx + qy * qy)) - kv * (vd - wind_d) / m,
        -0.5 * (qx * wx + qy * wy + qz * wz),
        0.5 * (qw * wx + qy * wz - qz * wy),
        0.5 * (qw * wy - qx * wz + qz * wx),
        0.5 * (qw * wz + qx * wy - qy * wx),
        (tau_nm[0] - (jz - jy) * wy * wz - kw * wx) / jx,
        (tau_nm[1] - (jx - jz) * wz * wx - kw * wy) / jy,
        (tau_nm[2] - (jy - jx) * wx * wy - kw * wz) / jz,
    )


def rk4_step(x: State, thrust_n: float, tau_nm: tuple[float, float, float], p: VehicleParams, dt: float) -> State:
    """One RK4 step of ``dt`` seconds with inputs held; quaternion renormalised (reference version)."""
    k1 = derivative(x, thrust_n, tau_nm, p)
    h = 0.5 * dt
    k2 = derivative(tuple([a + h * b for a, b in zip(x, k1)]), thrust_n, tau_nm, p)
    k3 = derivative(tuple([a + h * b for a, b in zip(x, k2)]), thrust_n, tau_nm, p)
    k4 = derivative(tuple([a + dt * b for a, b in zip(x, k3)]), thrust_n, tau_nm, p)
    s = dt / 6.0
    y = [a + s * (b1 + 2 * b2 + 2 * b3 + b4) for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4)]
    return _renormalised(y)


def _renormalised(y: list[float]) -> State:
    n = 1.0 / math.sqrt(y[6] * y[6] + y[7] * y[7] + y[8] * y[8] + y[9] * y[9])
    y[6] *= n
    y[7] *= n
    y[8] *= n
    y[9] *= n
    return tuple(y)


class FastRK4:
    """The same RK4 step as ``rk4_step``, unrolled on scalars with the constants precomputed (hot path).

    The translational part needs only v and the body z axis; the rotational part is independent of
    position and velocity, so each stage evaluates 3 + 4 + 3 scalar derivatives.
    """

    def __init__(self, p: VehicleParams, dt: float) -> None:
        m = p.total_mass_kg
        self.dt = dt
        self.g = p.gravity_m_s2
        self.inv_m = 1.0 / m
        self.kv_m = p.drag_linear_n_s_m / m
        self.wind = p.wind_ned_m_s
        jx, jy, jz = p.inertia_kgm2
        self.cx, self.cy, self.cz = jz - jy, jx - jz, jy - jx
        self.ix, self.iy, self.iz = 1.0 / jx, 1.0 / jy, 1.0 / jz
        self.kw = p.drag_angular_nm_s_rad

    def _f(self, vn, ve, vd, qw, qx, qy, qz, wx, wy, wz, a, tx, ty, tz):  # noqa: ANN001, ANN202
        kv, (wn, we, wdn), kw = self.kv_m, self.wind, self.kw
        return (
            -a * 2 * (qx * qz + qw * qy) - kv * (vn - wn),
            -a * 2 * (qy * qz - qw * qx) - kv * (ve - we),
            self.g - a * (1 - 2 * (qx * qx + qy * qy)) - kv * (vd - wdn),
            -0.5 * (qx * wx + qy * wy + qz * wz),
            0.5 * (qw * wx + qy * wz - qz * wy),
            0.5 * (qw * wy - qx * wz + qz * wx),
            0.5 * (qw * wz + qx * wy - qy * wx),
            (tx - self.cx * wy * wz - kw * wx) * self.ix,
            (ty - self.cy * wz * wx - kw * wy) * self.iy,
            (tz - self.cz * wx * wy - kw * wz) * self.iz,
        )

    def step(self, x: State, thrust_n: float, tau_nm: tuple[float, float, float]) -> State:
        pn, pe, pd, vn, ve, vd, qw, qx, qy, qz, wx, wy, wz = x
        a = thrust_n * self.inv_m
        tx, ty, tz = tau_nm
        dt, h, f = self.dt, 0.5 * self.dt, self._f
        s = (vn, ve, vd, qw, qx, qy, qz, wx, wy, wz)
        k1 = f(*s, a, tx, ty, tz)
        k2 = f(*[si + h * ki for si, ki in zip(s, k1)], a, tx, ty, tz)
        k3 = f(*[si + h * ki for si, ki in zip(s, k2)], a, tx, ty, tz)
        k4 = f(*[si + dt * ki for si, ki in zip(s, k3)], a, tx, ty, tz)
        c = dt / 6.0
        v = [si + c * (a1 + 2 * a2 + 2 * a3 + a4) for si, a1, a2, a3, a4 in zip(s, k1, k2, k3, k4)]
        # position: exact integral of the RK4 velocity stages (pdot = v)
        pv = [p0 + c * (v0 + 2 * (v0 + h * b1) + 2 * (v0 + h * b2) + (v0 + dt * b3))
              for p0, v0, b1, b2, b3 in zip((pn, pe, pd), s[:3], k1[:3], k2[:3], k3[:3])]
        return _renormalised(pv + v)


def _rest_on_ground(x: State) -> State:
    """Vehicle resting at pd = 0: zero velocity and rates, levelled keeping the yaw."""
    qw, qx, qy, qz = x[6:10]
    yaw = math.atan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))
    return (x[0], x[1], 0.0, 0.0, 0.0, 0.0, math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2), 0.0, 0.0, 0.0)


def _clamp(v: float, lo: float, hi: float) -> float:
    return lo if v < lo else hi if v > hi else v


class Quadrotor:
    """The plant: state, actuator lag and ground contact over a fixed step ``dt_s``.

    ``step(thrust, u)`` takes normalised commands (thrust 0..1, torques -1..1; clamped here) and
    advances the state by one step. ``x`` (13-tuple) and ``landed`` are the truth.
    """

    def __init__(self, params: VehicleParams, dt_s: float, x0: State = REST_STATE) -> None:
        self.params = params
        self.dt_s = dt_s
        self.x: State = tuple(x0)
        self.landed = x0[2] >= 0.0
        self._lag = 1.0 if params.motor_tau_s <= 0 else 1.0 - math.exp(-dt_s / params.motor_tau_s)
        self._rk4 = FastRK4(params, dt_s)
        self.thrust_n = 0.0  # effective (after lag) actuator outputs
        self.torque_nm = (0.0, 0.0, 0.0)

    def step(self, thrust: float, u: tuple[float, float, float]) -> None:
        """Advance one step with normalised thrust and torque commands."""
        p = self.params
        t_cmd = _clamp(thrust, 0.0, 1.0) * p.max_thrust_n
        tau_cmd = tuple(_clamp(ui, -1.0, 1.0) * mi for ui, mi in zip(u, p.max_torque_nm))
        a = self._lag
        self.thrust_n += a * (t_cmd - self.thrust_n)
        tq = self.torque_nm
        self.torque_nm = (tq[0] + a * (tau_cmd[0] - tq[0]), tq[1] + a * (tau_cmd[1] - tq[1]),
                          tq[2] + a * (tau_cmd[2] - tq[2]))
        self._advance()

    def _advance(self) -> None:
        """Integrate one step with the effective ``thrust_n`` / ``torque_nm``, with ground contact."""
        if self.landed and not self._lifts_off():
            self.x = _rest_on_ground(self.x)
            return
        y = self._rk4.step(self.x, self.thrust_n, self.torque_nm)
        self.landed = False
        if y[2] >= 0.0:  # touched or crossed the ground plane
            self.x = _rest_on_ground(y)
            self.landed = True
        else:
            self.x = y

    def _lifts_off(self) -> bool:
        """Does the thrust's vertical component exceed the weight (net force upward)?"""
        x = self.x
        up = self.thrust_n * (1 - 2 * (x[7] * x[7] + x[8] * x[8]))
        return up > self.params.total_mass_kg * self.params.gravity_m_s2

    def reset(self, x0: State = REST_STATE) -> None:
        """Put the vehicle at ``x0`` with actuators at rest."""
        self.x = tuple(x0)
        self.landed = x0[2] >= 0.0
        self.thrust_n = 0.0
        self.torque_nm = (0.0, 0.0, 0.0)
