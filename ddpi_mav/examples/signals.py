"""Sampling grids and exploration signals for the examples."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


def sample_times(duration_s: float, rate_hz: float, jitter: float = 0.0, seed: int = 0) -> FloatArray:
    """Sample times from 0 covering ``duration_s`` at ``rate_hz``; each interval is
    ``(1 + jitter * U(-1, 1)) / rate_hz`` (``jitter`` < 1, e.g. 0.3 for +-30 %)."""
    if not (duration_s > 0 and rate_hz > 0 and 0 <= jitter < 1):
        raise ValueError(f"need duration_s > 0, rate_hz > 0, 0 <= jitter < 1; got {duration_s}, {rate_hz}, {jitter}")
    n = int(np.ceil(duration_s * rate_hz - 1e-9))
    if not jitter:
        return np.arange(n + 1) / rate_hz
    h = (1.0 + jitter * np.random.default_rng(seed).uniform(-1.0, 1.0, n)) / rate_hz
    return np.concatenate([[0.0], np.cumsum(h)])


@dataclass(frozen=True)
class SumOfSines:
    """Exploration ``sum_j a_j sin(w_j t + p_j)`` per input channel; arrays (m, n_sines)."""

    amplitude: FloatArray
    omega_rad_s: FloatArray
    phase_rad: FloatArray

    @classmethod
    def random(cls, n_sines: int, amplitude: float, omega_max_rad_s: float, m: int = 1, seed: int = 0) -> SumOfSines:
        """``n_sines`` sines of equal amplitude, frequencies uniform in [-w_max, w_max] (seed §3.5)."""
        rng = np.random.default_rng(seed)
        shape = (m, n_sines)
        return cls(np.full(shape, float(amplitude)), rng.uniform(-omega_max_rad_s, omega_max_rad_s, shape),
                   rng.uniform(0.0, 2 * np.pi, shape))

    def __call__(self, t: ArrayLike) -> FloatArray:
        """Values at times t (N,) -> (N, m)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.zeros((len(t), self.amplitude.shape[0]))
        for j in range(self.amplitude.shape[1]):  # one sine at a time: memory O(N m)
            out += self.amplitude[:, j] * np.sin(t[:, None] * self.omega_rad_s[:, j] + self.phase_rad[:, j])
        return out


def measurement_noise(x: ArrayLike, relative_sigma: ArrayLike, seed: int = 0) -> FloatArray:
    """White Gaussian noise for logged states x (N, n): column j has sigma ``relative_sigma[j] * RMS(x[:, j])``."""
    x = np.asarray(x, dtype=float)
    sigma = np.asarray(relative_sigma, dtype=float) * np.sqrt(np.mean(x**2, axis=0))
    return np.random.default_rng(seed).normal(size=x.shape) * sigma
