"""What a PX4 autopilot believes: an EKF2-like error model on top of the true state (pure, seeded).

PX4 flies on and publishes its EKF2 estimate, not the truth. This is a calibrated error model, not a
filter: every PX4 loop tick (``dt_s``, 4 ms) it draws

* gyro: white noise (SIH's 1-sigma, rad/s) low-passed by PX4's IMU_GYRO_CUTOFF filter -> the body
  rates the rate controller and ATTITUDE use;
* attitude: roll / pitch / yaw errors, first-order Gauss-Markov (tilt errors of 1-3 deg, the way
  EKF2's accelerometer-bias estimates tilt the estimate) plus white noise;
* velocity: Gauss-Markov errors; position: the integral of the velocity error pulled back by a
  GPS-like correction (time constant ``pos_tau_s``) plus a slow Gauss-Markov wander.

Every error starts at zero at boot (the estimator is aligned on the ground) and builds up over its
time constant; velocity and position errors build up only in the air. The figures are calibrated against
a PX4 v1.14 SITL ULog (EKF2 vs SIH ground truth); see ``ErrorModel``.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass

from sitl_stub import quat
from sitl_stub.dynamics import State
from sitl_stub.filters import LowPass2p
from sitl_stub.telemetry import Observation

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class ErrorModel:
    """1-sigma values (SI, rad) and time constants (s) of the estimate's errors; ``scale`` multiplies all."""

    gyro_noise_rad_s: Vec3 = (0.14, 0.07, 0.03)  # SIH IMU noise
    gyro_cutoff_hz: float = 40.0  # IMU_GYRO_CUTOFF
    att_sigma_rad: Vec3 = (math.radians(1.6), math.radians(1.1), math.radians(1.5))
    att_tau_s: float = 20.0
    att_smooth_s: float = 5.0  # slow enough that flying on it leaves < 1 mrad of attitude offset (as PX4)
    att_white_rad: float = math.radians(0.05)
    vel_sigma_m_s: Vec3 = (0.15, 0.35, 0.18)  # EKF2 - SIH ground truth, 60 s spiral (PX4_MEASURED.md)
    vel_tau_s: float = 3.0
    vel_white_m_s: float = 0.01
    pos_tau_s: float = 1.5
    wander_sigma_m: Vec3 = (0.10, 0.10, 0.10)
    wander_tau_s: float = 20.0
    smooth_s: float = 1.0  # second-order smoothing of the velocity and position errors
    scale: float = 1.0


class _GaussMarkov:
    """Three Gauss-Markov processes (time constant ``tau_s``, 1-sigma ``sigma``), smoothed by a second
    first-order stage (``smooth_s``) so that they vary smoothly like an EKF's errors rather than as a
    random walk at the loop rate; the output keeps the stationary sigma."""

    def __init__(self, sigma: Vec3, tau_s: float, dt_s: float, rng: random.Random, smooth_s: float) -> None:
        self.a = math.exp(-dt_s / tau_s)
        self.c = math.exp(-dt_s / smooth_s)
        # variance of the smoothed output of a unit GM: tau / (tau + smooth); scale the drive to keep sigma
        boost = math.sqrt((tau_s + smooth_s) / tau_s)
        self.b = [s * boost * math.sqrt(1.0 - self.a * self.a) for s in sigma]
        self.rng = rng
        self.raw = [0.0, 0.0, 0.0]  # aligned at boot: the errors build up over the first tau_s
        self.x = [0.0, 0.0, 0.0]

    def step(self, drive: bool = True) -> list[float]:
        """One tick; without ``drive`` the errors only decay (the vehicle rests on the ground)."""
        g, a, c, raw, x, b = self.rng.gauss, self.a, self.c, self.raw, self.x, self.b
        for i in range(3):
            raw[i] = a * raw[i] + (b[i] * g(0.0, 1.0) if drive else 0.0)
            x[i] = c * x[i] + (1.0 - c) * raw[i]
        return x


class Px4Estimator:
    """Estimated state and published observation, updated once per PX4 tick by ``control_state``."""

    def __init__(self, seed: int, dt_s: float, model: ErrorModel = ErrorModel()) -> None:
        self.dt_s = dt_s
        self.model = model
        rng = random.Random(seed)
        self._rng = rng
        k = model.scale
        sc = (lambda v: tuple(k * c for c in v))  # noqa: E731
        self._att = _GaussMarkov(sc(model.att_sigma_rad), model.att_tau_s, dt_s, rng, model.att_smooth_s)  # type: ignore[arg-type]
        self._vel = _GaussMarkov(sc(model.vel_sigma_m_s), model.vel_tau_s, dt_s, rng, model.smooth_s)  # type: ignore[arg-type]
        self._wander = _GaussMarkov(sc(model.wander_sigma_m), model.wander_tau_s, dt_s, rng, model.smooth_s)  # type: ignore[arg-type]
        self._pos = [0.0, 0.0, 0.0]
        self._pull = math.exp(-dt_s / model.pos_tau_s)
        self._gyro_sigma = sc(model.gyro_noise_rad_s)
        self._gyro = LowPass2p(1.0 / dt_s, model.gyro_cutoff_hz)
        self._white = (k * model.att_white_rad, k * model.vel_white_m_s)
        self.state: State | None = None
        self._obs: Observation | None = None

    def control_state(self, x: State, t_s: float, landed: bool = False) -> State:
        """Advance the errors by one tick and return the estimate of the true state ``x`` at ``t_s``.

        While ``landed`` the velocity and position errors are not driven and decay (EKF2 on the ground)."""
        g = self._rng.gauss
        att, vel, wander = self._att.step(), self._vel.step(not landed), self._wander.step(not landed)
        p = self._pos
        for i in range(3):
            p[i] = self._pull * p[i] + self.dt_s * vel[i]
        wa, wv = self._white
        s = self._gyro_sigma
        om = self._gyro.apply((x[10] + g(0.0, s[0]), x[11] + g(0.0, s[1]), x[12] + g(0.0, s[2])))
        roll, pitch, yaw = quat.to_euler(x[6:10])  # type: ignore[arg-type]
        euler = (roll + att[0] + g(0.0, wa), pitch + att[1] + g(0.0, wa), yaw + att[2] + g(0.0, wa))
        q = quat.from_euler(*euler)
        pos = tuple(x[i] + p[i] + wander[i] for i in range(3))
        v = tuple(x[3 + i] + vel[i] + g(0.0, wv) for i in range(3))
        self.state = (*pos, *v, *q, *om)  # type: ignore[assignment]
        self._obs = Observation(t_s, pos, v, q, euler, om)  # type: ignore[arg-type]
        return self.state  # type: ignore[return-value]

    def observe(self, x: State, t_s: float) -> Observation:
        """The latest estimate as published (its time is the tick it was made at, on PX4's 4 ms grid)."""
        if self._obs is None:
            self.control_state(x, t_s)
        return self._obs  # type: ignore[return-value]
