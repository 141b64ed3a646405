"""Behaviour policy (PD on position and attitude), exploration signals, and the policy protocol.

A policy maps loop states to loop inputs; the streamer turns them into set-points:

- position loop: ``x_p = [pn, vn, pe, ve, pd, vd]`` and its reference ``x_pd`` (plus the
  reference acceleration) -> ``u_p``, an NED acceleration in m/s^2, which
  :func:`ddpi_mav.quad.cascade.thrust_attitude_from_accel` turns into thrust and attitude with
  the policy's ``hover_thrust``;
- attitude loop (``--inner torque``): ``x_a = [phi, phidot, theta, thetadot, psi, psidot]`` and
  its reference -> three normalised torques (SET_ACTUATOR_CONTROL_TARGET controls[0..2]).

Exploration is separate from the policy (``collect`` adds it, ``fly`` does not): the seed's
``sum_{m=1}^{M} a sin(w_m t)`` per axis, ``w_m`` drawn uniformly in a band, seeded.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ddpi_mav.errors import ConfigError
from ddpi_mav.frames import wrap_pi
from ddpi_mav.quad import commanded_state
from ddpi_mav.quad.kinematic import KinematicVelocity
from ddpi_mav.quad.cascade import GRAVITY_M_S2

FloatArray = NDArray[np.float64]
Pair = tuple[float, float]
#: corner (Hz) of the flight's consistent velocity for a law trained on consistent data (train's kinematic_hz default)
FLIGHT_KINEMATIC_HZ = 0.5
Vec3 = tuple[float, float, float]


@runtime_checkable
class Policy(Protocol):
    """What the streamer flies. Arrays are float64; no I/O, no clocks.

    ``hover_thrust`` (0..1) is the normalised thrust that balances gravity, used to map ``u_p``
    to thrust; ``describe()`` is JSON-ready and goes into the flight log metadata.
    """

    hover_thrust: float

    def position_input(self, x_p: FloatArray, x_pd: FloatArray, a_d_ned_m_s2: FloatArray) -> FloatArray:
        """``u_p`` (3,), NED m/s^2, from the position state (6,), its reference (6,) and a_d (3,)."""

    def attitude_input(self, x_a: FloatArray, x_ad: FloatArray) -> FloatArray:
        """Normalised torques (3,) from the attitude state (6,) and its reference (6,)."""

    def describe(self) -> dict:
        """Parameters for the log metadata."""


def _axis_errors(x: FloatArray, x_d: FloatArray, wrap: bool) -> tuple[FloatArray, FloatArray]:
    """Per-axis (value, rate) errors ``x_d - x`` from interleaved states (…, 6)."""
    e = np.asarray(x_d, float) - np.asarray(x, float)
    e_val, e_rate = e[..., 0::2], e[..., 1::2]
    return (wrap_pi(e_val) if wrap else e_val), e_rate


@dataclass(frozen=True)
class PositionPD:
    """``u_p = kp (p_d - p) + kd (v_d - v) [+ a_d]`` per NED axis; gains in 1/s^2 and 1/s.

    Like the seed's behaviour policy there is no reference feed-forward unless ``feedforward``
    (then ``a_d`` is added and a noise-free vehicle tracks the spiral almost exactly, which makes a
    poor baseline). Poles -2, -2 by default: slow enough for either inner loop.
    """

    kp_1_s2: float = 4.0
    kd_1_s: float = 4.0
    feedforward: bool = False

    def __call__(self, x_p: FloatArray, x_pd: FloatArray, a_d: FloatArray) -> FloatArray:
        e_p, e_v = _axis_errors(x_p, x_pd, wrap=False)
        u = self.kp_1_s2 * e_p + self.kd_1_s * e_v
        return u + np.asarray(a_d, float) if self.feedforward else u


@dataclass(frozen=True)
class AttitudePD:
    """Normalised torque ``kp (angle_d - angle) + kd (rate_d - rate)`` per axis (roll, pitch, yaw).

    Gains per axis, in normalised torque per rad and per rad/s; angle errors wrapped to [-pi, pi).
    The defaults suit the stub's vehicle (full torque 0.5/0.5/0.1 N m on J = 5.1/5.1/10.2 g m^2,
    i.e. 98/98/9.8 rad/s^2): roll/pitch natural frequency 12 rad/s, damping 0.8; yaw 5 rad/s, 0.8 --
    about 6x faster than the position PD (poles -2, -2), and slow enough for 100 Hz set-points.
    """

    kp: Vec3 = (1.5, 1.5, 2.5)
    kd: Vec3 = (0.2, 0.2, 0.8)

    def __call__(self, x_a: FloatArray, x_ad: FloatArray) -> FloatArray:
        e_a, e_r = _axis_errors(x_a, x_ad, wrap=True)
        return np.asarray(self.kp, float) * e_a + np.asarray(self.kd, float) * e_r


@dataclass(frozen=True)
class BehaviourPolicy:
    """PD position loop and PD attitude loop: the stabilising behaviour policy."""

    position: PositionPD = field(default_factory=PositionPD)
    attitude: AttitudePD = field(default_factory=AttitudePD)
    hover_thrust: float = 0.5

    def __post_init__(self) -> None:
        if not 0.0 < self.hover_thrust < 1.0:
            raise ConfigError(f"hover thrust must be in (0, 1), got {self.hover_thrust}")

    def position_input(self, x_p, x_pd, a_d_ned_m_s2):
        return self.position(x_p, x_pd, a_d_ned_m_s2)

    def attitude_input(self, x_a, x_ad):
        return self.attitude(x_a, x_ad)

    def describe(self) -> dict:
        return {
            "kind": "pd",
            "hover_thrust": self.hover_thrust,
            "position": {"kp_1_s2": self.position.kp_1_s2, "kd_1_s": self.position.kd_1_s,
                         "feedforward": self.position.feedforward},
            "attitude": {"kp": list(self.attitude.kp), "kd": list(self.attitude.kd)},
        }


@dataclass(frozen=True)
class SumOfSines:
    """Per-axis exploration ``sum_{m=1}^{count} amplitude_i * sin(w_m t)``, ``w_m ~ U(band)`` (rad/s).

    ``amplitude``: one value for every axis or one per axis (``dim``). Frequencies are drawn once from
    ``numpy.random.default_rng(seed)`` (independently per axis); the signal is zero at ``t = 0``. Its RMS per
    axis is about ``amplitude_i * sqrt(count / 2)``.
    """

    amplitude: float | tuple[float, ...]
    count: int
    band_rad_s: Pair = (0.5, 20.0)
    seed: int = 0
    dim: int = 3
    omega_rad_s: FloatArray = field(init=False, repr=False, compare=False)
    amplitudes: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        lo, hi = self.band_rad_s
        amps = np.asarray(self.amplitude, float)
        if amps.ndim > 1 or (amps.ndim == 1 and amps.shape[0] != self.dim):
            raise ConfigError(f"exploration amplitude must be one value or {self.dim}, got {self.amplitude}")
        if np.any(amps < 0) or self.count < 0:
            raise ConfigError(f"exploration amplitude and count must be >= 0, got {self.amplitude}, {self.count}")
        if not 0 <= lo <= hi:
            raise ConfigError(f"exploration band must satisfy 0 <= low <= high, got {self.band_rad_s} rad/s")
        omega = np.random.default_rng(self.seed).uniform(lo, hi, size=(self.dim, self.count))
        object.__setattr__(self, "omega_rad_s", omega)
        object.__setattr__(self, "amplitudes", np.broadcast_to(amps, (self.dim,)).copy())

    def __call__(self, t_s: ArrayLike) -> FloatArray:
        """Signal values, shape ``t.shape + (dim,)``."""
        t = np.asarray(t_s, dtype=float)
        phase = t[..., None, None] * self.omega_rad_s  # (..., dim, count)
        return self.amplitudes * np.sin(phase).sum(axis=-1)

    def derivative(self, t_s: ArrayLike) -> FloatArray:
        """Time derivative of the signal, shape ``t.shape + (dim,)``."""
        t = np.asarray(t_s, dtype=float)
        return self.amplitudes * (self.omega_rad_s * np.cos(t[..., None, None] * self.omega_rad_s)).sum(axis=-1)

    def rms(self) -> float | FloatArray:
        """Expected RMS per axis, ``amplitude * sqrt(count / 2)`` (per axis when the amplitudes differ)."""
        out = self.amplitudes * np.sqrt(self.count / 2.0)
        return float(out[0]) if np.ndim(self.amplitude) == 0 else out

    def describe(self) -> dict:
        return {
            "form": "sum a sin(w_m t)",
            "amplitude": self.amplitude if np.ndim(self.amplitude) == 0 else [float(a) for a in self.amplitudes],
            "count": self.count,
            "band_rad_s": list(self.band_rad_s),
            "seed": self.seed,
            "omega_rad_s": self.omega_rad_s.round(9).tolist(),
        }


@dataclass(frozen=True)
class Exploration:
    """Exploration added to the position input (m/s^2) and the attitude input (normalised torque)."""

    position: SumOfSines | None = None
    attitude: SumOfSines | None = None

    def position_at(self, t_s: float) -> FloatArray:
        return np.zeros(3) if self.position is None else self.position(t_s)

    def attitude_at(self, t_s: float) -> FloatArray:
        return np.zeros(3) if self.attitude is None else self.attitude(t_s)

    def describe(self) -> dict:
        return {
            "position": None if self.position is None else self.position.describe(),
            "attitude": None if self.attitude is None else self.attitude.describe(),
        }


def make_exploration(
    pos_amp: float, att_amp: float, count: int, band_rad_s: Pair, seed: int, att_count: int | None = None,
    down_amp: float | None = None,
) -> Exploration:
    """Exploration with independent, seeded frequencies per loop (seeds ``seed`` and ``seed + 1``); ``down_amp``:
    the per-sine amplitude on the down axis when it differs from ``pos_amp`` (north and east)."""
    amp: float | tuple[float, ...] = pos_amp if down_amp is None else (pos_amp, pos_amp, down_amp)
    on = (pos_amp > 0 or (down_amp or 0.0) > 0) and count > 0
    pos = SumOfSines(amp, count, band_rad_s, seed) if on else None
    n_att = count if att_count is None else att_count
    att = SumOfSines(att_amp, n_att, band_rad_s, seed + 1) if att_amp > 0 and n_att > 0 else None
    return Exploration(pos, att)


class LearnedPolicy:
    """Learned laws (``ddpi_mav.learn.laws.ControlLaws``) behind the :class:`Policy` interface.

    Each law acts on its augmented state ``X = [x - x_d, x_d]`` (angle errors wrapped to
    [-pi, pi)). A loop without a law (``None`` in the file) falls back to ``fallback``'s PD; the
    hover thrust is the position law's estimate when there is one.
    """

    def __init__(self, laws, fallback: BehaviourPolicy | None = None) -> None:
        self.laws = laws
        self.fallback = fallback or BehaviourPolicy()
        position = laws.position
        self.hover_thrust = float(position.hover_thrust) if position is not None and position.hover_thrust else \
            self.fallback.hover_thrust
        self.velocity_filter = _velocity_filter(position)
        self._inner_inputs = (np.zeros(3), np.zeros(3), self.hover_thrust)
        self._velocity: FloatArray | None = None

    def observe(self, t_boot_s: float, p_ned_m: FloatArray, v_ned_m_s: FloatArray, euler_rad: FloatArray,
                omega_frd_rad_s: FloatArray, thrust: float) -> None:
        """The measured state (s, m, m/s, rad, rad/s) and the thrust in force (normalised), before a step.

        A commanded-formulation position law (autopilot path) feeds back the realised acceleration and
        its rate built from them (:func:`ddpi_mav.quad.commanded_state.inner_state`) and acts on the velocity
        made consistent with the position as in its training (:mod:`ddpi_mav.quad.kinematic`, the
        law's ``kinematic_hz``); other laws use the velocity as measured.
        """
        self._inner_inputs = (np.asarray(euler_rad, float), np.asarray(omega_frd_rad_s, float), float(thrust))
        if self.velocity_filter is not None:
            self._velocity = self.velocity_filter.step(float(t_boot_s), p_ned_m, v_ned_m_s)

    def position_input(self, x_p, x_pd, a_d_ned_m_s2):
        law = self.laws.position
        if law is None:
            return self.fallback.position_input(x_p, x_pd, a_d_ned_m_s2)
        x_p, x_pd = np.array(x_p, float), np.asarray(x_pd, float)
        if law.formulation == commanded_state.FORMULATION:
            if self._velocity is not None:
                x_p[1::2] = self._velocity
            euler, omega, thrust = self._inner_inputs
            k = law.accel_per_thrust_m_s2 or GRAVITY_M_S2 / self.hover_thrust
            inner = commanded_state.inner_state(thrust, euler, omega, k)
            return np.asarray(law.act(commanded_state.augmented(x_p, x_pd, a_d_ned_m_s2, inner)), float)
        return np.asarray(law.act(np.concatenate([x_p - x_pd, x_pd])), float)

    def attitude_input(self, x_a, x_ad):
        law = self.laws.attitude
        if law is None:
            return self.fallback.attitude_input(x_a, x_ad)
        x_a, x_ad = np.asarray(x_a, float), np.asarray(x_ad, float)
        error = x_a - x_ad
        error[0::2] = wrap_pi(error[0::2])
        return np.asarray(law.act(np.concatenate([error, x_ad])), float)

    def describe(self) -> dict:
        def law_info(law):
            if law is None:
                return None
            return {"iterations": law.iterations, "converged": law.converged, "hover_thrust": law.hover_thrust,
                    "logs": [dict(entry) for entry in law.logs]}
        return {"kind": "learned", "hover_thrust": self.hover_thrust, "position": law_info(self.laws.position),
                "attitude": law_info(self.laws.attitude), "fallback": self.fallback.describe()}


def _velocity_filter(law) -> KinematicVelocity | None:
    """The flight's consistent-velocity filter for a commanded-formulation position law: at its training's
    ``kinematic_hz``; a law trained on consistent data (observer and high-pass, which replace that correction)
    gets the default corner (:data:`FLIGHT_KINEMATIC_HZ`): both make the velocity follow the position's
    derivative at low frequency."""
    if law is None or law.formulation != commanded_state.FORMULATION:
        return None
    cutoff = float(law.settings.get("kinematic_hz", 0.0) or 0.0)
    if cutoff <= 0 and law.settings.get("consistent_data") == "on":
        cutoff = FLIGHT_KINEMATIC_HZ
    return KinematicVelocity(cutoff) if cutoff > 0 else None
