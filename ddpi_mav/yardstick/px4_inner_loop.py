"""The PX4 profile's inner loop from the stub's TRUE parameters, and its projection onto 2 states (numerics).

On the autopilot path the learner assumes, per horizontal axis, ``a'' = wn^2 (u_c - a) - 2 zeta wn a'``
(docs/autopilot_loop.md section 3). At hover with the thrust held, ``a / u_c`` is the attitude loop's
``angle / angle set-point``. :func:`linear_attitude_loop` linearises the stub's ``--profile px4`` roll
(or pitch) loop from its parameters, exactly as the engine runs it at small angles, as a discrete
system on PX4's 4 ms tick: attitude P (MC_ROLL_P), rate PID (MC_ROLLRATE_P/I/D/FF x K) with D on the
IMU_DGYRO_CUTOFF-filtered derivative of the measured rate, the gyro through the estimator's
IMU_GYRO_CUTOFF filter, one tick for the set-point to reach the motors (SIH reads PX4's outputs at its
next loop), the motors' first-order lag per physics step (SIH_T_TAU), inertia and angular drag.
:func:`fit_second_order` projects a frequency response onto ``wn^2 e^{-s tau} / (s^2 + 2 zeta wn s + wn^2)``.

The learner never uses this module (``ddpi-mav train --compare-stub`` and the tools do). Angles in rad,
rates rad/s, torques N m, times s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import expm
from scipy.optimize import least_squares

FloatArray = NDArray[np.float64]
PX4_TICK_S = 0.004
#: the band the 2-state projection is fitted on (rad/s): lines of an 8 s period, 0.79 to 24.3 rad/s
FIT_PERIOD_S = 8.0
FIT_LINES = (1, 2, 3, 4, 5, 7, 9, 11, 14, 17, 21, 25, 31)
AXES = ("roll", "pitch")
#: (the loop's z-state names) physical and controller states of :func:`linear_attitude_loop`
STATE_NAMES = ("angle", "rate", "torque", "queued_cmd", "gyro_d1", "gyro_d2", "gyro_prev", "dgyro_d1", "dgyro_d2",
               "integrator")


def fit_lines_rad_s() -> FloatArray:
    """The frequencies (rad/s) of the fit."""
    return 2.0 * math.pi / FIT_PERIOD_S * np.asarray(FIT_LINES, float)


@dataclass(frozen=True)
class LoopParameters:
    """What the linear attitude loop of one axis needs (SI; ``torque_per_cmd`` N m per normalised unit)."""

    att_p: float
    kp: float
    ki: float
    kd: float
    kff: float
    inertia: float
    angular_drag: float
    torque_per_cmd: float
    motor_tau_s: float
    gyro_cutoff_hz: float
    dgyro_cutoff_hz: float
    physics_dt_s: float
    tick_s: float = PX4_TICK_S


@dataclass(frozen=True)
class LinearLoop:
    """``z+ = A z + B r``, ``angle = C z``, ``rate = D z`` on the tick ``h_s`` (``r``: angle set-point, rad)."""

    A: FloatArray
    B: FloatArray
    C: FloatArray
    D: FloatArray
    h_s: float

    def response(self, w_rad_s: Any) -> NDArray[np.complex128]:
        """Frequency response angle / set-point at ``w`` (set-point held over each tick)."""
        n = self.A.shape[0]
        return np.array([self.C @ np.linalg.solve(np.exp(1j * w * self.h_s) * np.eye(n) - self.A, self.B)
                         for w in np.atleast_1d(np.asarray(w_rad_s, float))])


def px4_loop_parameters(vehicle: Any, axis: str = "roll", overrides: Mapping[str, float] | None = None,
                        physics_rate_hz: float = 500.0) -> LoopParameters:
    """The roll or pitch loop of the stub's px4 profile for ``vehicle`` (``sitl_stub.params.VehicleParams``)
    with its PX4 parameter overrides; ConfigError for a vehicle of another profile."""
    from ddpi_mav.errors import ConfigError

    if getattr(vehicle, "profile", None) != "px4":
        raise ConfigError(f"no model-based inner loop for profile {getattr(vehicle, 'profile', None)!r}: the yardstick "
                          "of the commanded formulation knows the stub's px4 profile (profile = \"px4\" in the TOML)")
    from sitl_stub.allocation import Allocator
    from sitl_stub.estimate import ErrorModel
    from sitl_stub.profiles import px4_params
    from sitl_stub.px4params import ConfigError as StubConfigError
    from sitl_stub.px4params import ParamTable

    try:
        t = ParamTable(px4_params(vehicle, physics_rate_hz), overrides)
    except StubConfigError as error:
        raise ConfigError(f"stub parameters: {error}") from None
    k = 0 if axis == "roll" else 1
    name = ("ROLL", "PITCH")[k]
    mix = Allocator()
    coef, sign = (mix.roll, (-1, 1, 1, -1)) if k == 0 else (mix.pitch, (1, -1, 1, -1))
    # SIH: torque = L T_MAX sum(sign_i m_i), L T_MAX = max_torque / 2 (two rotors at 1, two at 0)
    per_cmd = 0.5 * vehicle.max_torque_nm[k] * sum(s * c for s, c in zip(sign, coef))
    scale = t[f"MC_{name}RATE_K"]
    return LoopParameters(
        att_p=t[f"MC_{name}_P"], kp=scale * t[f"MC_{name}RATE_P"], ki=scale * t[f"MC_{name}RATE_I"],
        kd=scale * t[f"MC_{name}RATE_D"], kff=t[f"MC_{name}RATE_FF"], inertia=vehicle.inertia_kgm2[k],
        angular_drag=vehicle.drag_angular_nm_s_rad, torque_per_cmd=per_cmd, motor_tau_s=vehicle.motor_tau_s,
        gyro_cutoff_hz=ErrorModel().gyro_cutoff_hz, dgyro_cutoff_hz=t["IMU_DGYRO_CUTOFF"],
        physics_dt_s=1.0 / physics_rate_hz)


def _butter2(sample_hz: float, cutoff_hz: float) -> tuple[float, float, float]:
    """(b0, a1, a2) of PX4's LowPassFilter2p (the stub's ``filters.LowPass2p``)."""
    ohm = math.tan(math.pi * cutoff_hz / sample_hz)
    c = 1.0 + 2.0 * math.cos(math.pi / 4) * ohm + ohm * ohm
    return ohm * ohm / c, 2.0 * (ohm * ohm - 1.0) / c, (1.0 - 2.0 * math.cos(math.pi / 4) * ohm + ohm * ohm) / c


def linear_attitude_loop(lp: LoopParameters) -> LinearLoop:
    """The small-angle loop of one axis as the engine runs it, lifted to the tick (route a of the yardstick)."""
    h, dt = lp.tick_s, lp.physics_dt_s
    steps = int(round(h / dt))
    g0, g1, g2 = _butter2(1.0 / h, lp.gyro_cutoff_hz)
    d0, d1, d2 = _butter2(1.0 / h, lp.dgyro_cutoff_hz)
    alpha = 1.0 if lp.motor_tau_s <= 0 else 1.0 - math.exp(-dt / lp.motor_tau_s)
    body = expm(np.array([[0.0, 1.0, 0.0], [0.0, -lp.angular_drag / lp.inertia, 1.0 / lp.inertia], [0.0, 0.0, 0.0]]) * dt)

    def tick(z: FloatArray, r: float) -> FloatArray:
        angle, rate, torque, queued, gy1, gy2, prev, dg1, dg2, integ = z
        gy0 = rate - g1 * gy1 - g2 * gy2
        measured = g0 * (gy0 + 2.0 * gy1 + gy2)
        rate_sp = lp.att_p * (r - angle)
        dg0 = (measured - prev) / h - d1 * dg1 - d2 * dg2
        accel = d0 * (dg0 + 2.0 * dg1 + dg2)
        err = rate_sp - measured
        cmd = lp.kp * err + integ - lp.kd * accel + lp.kff * rate_sp
        for _ in range(steps):  # SIH: the command of the previous tick, motor lag, then the rigid body
            torque = torque + alpha * (lp.torque_per_cmd * queued - torque)
            angle, rate, _ = body @ np.array([angle, rate, torque])
        return np.array([angle, rate, torque, cmd, gy0, gy1, measured, dg0, dg1, integ + lp.ki * err * h])

    n = len(STATE_NAMES)
    A = np.column_stack([tick(e, 0.0) for e in np.eye(n)])
    B = tick(np.zeros(n), 1.0)
    return LinearLoop(A, B, np.eye(n)[0], np.eye(n)[1], h)


@dataclass(frozen=True)
class SecondOrder:
    """``wn^2 e^{-s tau} / (s^2 + 2 zeta wn s + wn^2)``: rad/s, -, s; ``residual``: RMS relative misfit."""

    wn_rad_s: float
    zeta: float
    dead_time_s: float
    residual: float

    def response(self, w_rad_s: Any) -> NDArray[np.complex128]:
        s = 1j * np.asarray(w_rad_s, float)
        return self.wn_rad_s**2 * np.exp(-s * self.dead_time_s) / (s * s + 2 * self.zeta * self.wn_rad_s * s + self.wn_rad_s**2)

    def describe(self) -> dict[str, float]:
        return {"wn_rad_s": self.wn_rad_s, "zeta": self.zeta, "dead_time_s": self.dead_time_s, "residual": self.residual}


def fit_second_order(w_rad_s: Any, response: Any, with_dead_time: bool = True) -> SecondOrder:
    """Least-squares fit of :class:`SecondOrder` to a frequency response (complex misfit relative to ``|G|``,
    equal weight per line); without ``with_dead_time`` the delay-free 2-state model absorbs the lag."""
    w, G = np.asarray(w_rad_s, float), np.asarray(response, complex)

    def misfit(theta: FloatArray) -> FloatArray:
        m = SecondOrder(theta[0], theta[1], theta[2] if with_dead_time else 0.0, 0.0).response(w)
        r = (m - G) / np.abs(G)
        return np.concatenate([r.real, r.imag])

    x0 = [10.0, 0.6, 0.05][: 3 if with_dead_time else 2]
    sol = least_squares(misfit, x0, bounds=([0.1, 0.01, 0.0][: len(x0)], [500.0, 5.0, 0.5][: len(x0)]))
    rms = float(np.sqrt(np.mean(np.abs((SecondOrder(*sol.x[:2], sol.x[2] if with_dead_time else 0.0, 0.0).response(w)
                                        - G) / np.abs(G)) ** 2)))
    return SecondOrder(float(sol.x[0]), float(sol.x[1]), float(sol.x[2]) if with_dead_time else 0.0, rms)
