"""A velocity consistent with the position, causally, for flying (NED, m/s).

An estimator's position and velocity need not integrate to each other: PX4 EKF2's velocity carries
slow errors of 0.2-0.3 m/s that the position does not (its position drifts 0.8-1.3 m from the
integrated velocity over 60 s). A position law ``u = -K_p e_p - K_v e_v`` then holds
``e_p ~ -(K_v / K_p)`` times the velocity error: 0.3-0.5 m on the PX4-like profile, whatever the law.
Training moves the slow part of the mismatch into the velocity
(:func:`ddpi_mav.dataset.trajectories.kinematic_velocity`, zero-phase); in flight the same correction is
made causally by a complementary filter of time constant ``tau = 1 / (2 pi f_c)``:

    v_c = v + (p - p_hat) / tau,        p_hat' = v_c

so that ``p_hat`` integrates ``v_c`` exactly and follows ``p`` below ``f_c``: the velocity's fast part
is the estimator's, its slow part the position's derivative. In Laplace terms
``v_c = v + s LP(p - int v)`` with ``LP = 1 / (tau s + 1)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


def tau_from_cutoff(cutoff_hz: float) -> float:
    """Time constant (s) of a first-order low-pass with corner ``cutoff_hz`` (Hz)."""
    return 1.0 / (2.0 * math.pi * cutoff_hz)


@dataclass
class KinematicVelocity:
    """The causal filter, one sample at a time; restarts after a gap longer than ``max_gap_s``."""

    cutoff_hz: float
    max_gap_s: float = 0.5
    _t_s: float | None = field(default=None, init=False, repr=False)
    _p_hat: FloatArray | None = field(default=None, init=False, repr=False)
    _v_c: FloatArray | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        if not self.cutoff_hz > 0:
            raise ValueError(f"cutoff must be > 0 Hz, got {self.cutoff_hz}")
        self.tau_s = tau_from_cutoff(self.cutoff_hz)

    def step(self, t_s: float, p_ned_m: ArrayLike, v_ned_m_s: ArrayLike) -> FloatArray:
        """The consistent velocity at ``t_s`` (s) from the estimate ``p`` (m) and ``v`` (m/s)."""
        p, v = np.asarray(p_ned_m, float), np.asarray(v_ned_m_s, float)
        dt = math.inf if self._t_s is None else t_s - self._t_s
        if dt <= 0.0 and self._v_c is not None:  # a repeated sample: same answer
            return self._v_c.copy()
        if dt > min(self.max_gap_s, self.tau_s):  # first sample, or a gap: start from the estimate
            self._p_hat = p.copy()
        else:
            self._p_hat = self._p_hat + self._v_c * dt  # type: ignore[operator]
        self._t_s = t_s
        self._v_c = v + (p - self._p_hat) / self.tau_s
        return self._v_c.copy()


def kinematic_velocity_causal(t_s: ArrayLike, p_ned_m: ArrayLike, v_ned_m_s: ArrayLike, cutoff_hz: float) -> FloatArray:
    """:class:`KinematicVelocity` over a whole segment: ``t`` (N,), ``p``, ``v`` (N, 3); ``cutoff_hz <= 0``: ``v``."""
    v = np.asarray(v_ned_m_s, float)
    if cutoff_hz <= 0:
        return v
    f = KinematicVelocity(cutoff_hz, max_gap_s=math.inf)
    p = np.asarray(p_ned_m, float)
    return np.array([f.step(float(t), p[k], v[k]) for k, t in enumerate(np.asarray(t_s, float))])
