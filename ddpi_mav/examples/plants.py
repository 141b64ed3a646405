"""The seed's example plants (ALGORITHM §4.1, §4.2) as models: used to simulate data, never by the learner."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
SQRT5 = float(np.sqrt(5.0))


def _array(*rows: object) -> FloatArray:
    return field(default_factory=lambda: np.array(rows, dtype=float))  # type: ignore[return-value]


@dataclass(frozen=True)
class LinearExample:
    """Mass-spring-damper m=1, c=0.5, k=5 tracking ``x_d = [0.5 sin(sqrt5 t), 0.5 sqrt5 cos(sqrt5 t)]``."""

    A: FloatArray = _array([0.0, 1.0], [-5.0, -0.5])
    B: FloatArray = _array([0.0], [1.0])
    Ad: FloatArray = _array([0.0, 1.0], [-5.0, 0.0])
    x0: FloatArray = _array(-1.0, 1.5)
    q_e: float = 100.0
    r: float = 1.0

    def reference(self, t: FloatArray) -> FloatArray:
        """x_d(t) (N, 2)."""
        return np.stack([0.5 * np.sin(SQRT5 * t), 0.5 * SQRT5 * np.cos(SQRT5 * t)], axis=1)


@dataclass(frozen=True)
class NonlinearExample:
    """``xdot = [x2; -0.5 (x1 + x2) + 0.5 x1^2 x2] + [0; 1] u`` tracking ``x_d = [0.5 sin t, 0.5 cos t]``."""

    x0: FloatArray = _array(0.2, 0.1)
    q_e: float = 100.0
    r: float = 1.0

    @staticmethod
    def f(x: FloatArray) -> FloatArray:
        """Drift, x (..., 2) -> (..., 2)."""
        x1, x2 = x[..., 0], x[..., 1]
        return np.stack([x2, -0.5 * (x1 + x2) + 0.5 * x1**2 * x2], axis=-1)

    @staticmethod
    def rhs(x: Sequence[float], u: float) -> tuple[float, float]:
        """``f(x) + g(x) u`` on plain floats (fast sampled-data simulation)."""
        x1, x2 = x
        return x2, -0.5 * (x1 + x2) + 0.5 * x1 * x1 * x2 + u

    @staticmethod
    def jacobian(x: FloatArray) -> FloatArray:
        """``df/dx`` at states x (..., 2) -> (..., 2, 2)."""
        x1, x2 = x[..., 0], x[..., 1]
        out = np.zeros(np.shape(x)[:-1] + (2, 2))
        out[..., 0, 1] = 1.0
        out[..., 1, 0] = -0.5 + x1 * x2
        out[..., 1, 1] = -0.5 + 0.5 * x1**2
        return out

    @staticmethod
    def g(x: FloatArray) -> FloatArray:
        """Input matrix column, x (..., 2) -> (..., 2): constant [0, 1]."""
        return np.broadcast_to(np.array([0.0, 1.0]), np.shape(x)).copy()

    @staticmethod
    def reference(t: FloatArray) -> FloatArray:
        """x_d(t) (N, 2); x_d(0) = [0, 0.5]."""
        return np.stack([0.5 * np.sin(t), 0.5 * np.cos(t)], axis=1)
