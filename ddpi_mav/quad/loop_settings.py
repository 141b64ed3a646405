"""Training settings of one loop: cost, approximators and data treatment, the seed's and the defaults (pure).

:class:`LoopSettings` is what ``ddpi-mav train``'s flags set (:func:`diagonal` and :func:`settings_with`
parse and apply them); the training pipeline, the autopilot-loop learning and the model-based
yardstick all read it.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ddpi_mav.errors import ConfigError
from ddpi_mav.quad.loops import LOOPS

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class LoopSettings:
    """Cost and approximators of one loop: ``Q_e`` (6, 6), ``R`` (3, 3), ``discount`` (lambda, 1/s)."""

    Q_e: tuple[float, ...]  # diagonal, 6 values in the loop-state order
    R: tuple[float, ...]  # diagonal, 3 values
    discount: float
    critic_degrees: tuple[int, ...] = (2,)
    actor_degrees: tuple[int, ...] = (1,)
    window_s: float = 0.01
    tol: float = 1e-5
    max_iter: int = 30
    per_axis: bool = False  # attitude: learn roll, pitch, yaw separately (see DEFAULTS)
    keep_unconverged: bool = False  # keep a law whose policy iteration did not converge
    smooth_hz: float = 0.0  # zero-phase low-pass of the measured states before training (Hz; 0 = off)
    q_inner: tuple[float, float] = (0.01, 1e-4)  # autopilot path: weight on the inner states (a, adot) per axis
    offsets: bool = True  # autopilot path: a constant in the bases (learns constant input offsets)
    position_input: str = "auto"  # autopilot logs: "auto" (by the inner-loop mismatch), "commanded" or "realised"
    kinematic_hz: float = 0.5  # autopilot path: velocity made consistent with the position below this (Hz; 0 = off)
    estimator: str = "auto"  # "ols", "iv" (instrumental variables) or "auto" (commanded formulation: iv, else ols)
    stride_s: float | None = None  # spacing of window starts (None: the window length, no overlap)
    iv_lag_s: float | None = None  # "iv": gap before the instrument window (None: one interval)
    instruments: str = "exogenous"  # "iv": proxies from the logged exploration (if any) or "lagged" windows
    commanded_window_s: float = 0.2  # "auto" on the commanded formulation: window length (s)
    commanded_stride_s: float = 0.016  # "auto" on the commanded formulation: spacing of window starts (s)
    shift_dead_time: bool = False  # commanded formulation: shift the input by the dead time (law optimal without it)
    consistent_data: str = "auto"  # commanded formulation: "on", "off", "auto" (on when the exploration < the estimates' inconsistency)
    observer_rad_s: float = 0.2  # consistent data: errors integrated from the realised acceleration, estimates below this (rad/s)
    highpass_rad_s: float = 1.0  # consistent data: zero-phase high-pass of the horizontal states and inputs (rad/s; 0 = off)
    pool_horizontal: str = "auto"  # commanded formulation: one north/east law from both axes' data ("auto": when alike; "off")

    def resolved(self, commanded: bool) -> LoopSettings:
        """Settings with ``estimator="auto"`` resolved: exogenous-instrument IV on ``commanded_window_s``
        windows every ``commanded_stride_s`` on the commanded formulation, least squares elsewhere."""
        if self.estimator != "auto":
            return self
        if not commanded:
            return replace(self, estimator="ols")
        return replace(self, estimator="iv", window_s=self.commanded_window_s, stride_s=self.commanded_stride_s)

    def Q_matrix(self) -> FloatArray:
        return np.diag(np.asarray(self.Q_e, float))

    def R_matrix(self) -> FloatArray:
        return np.diag(np.asarray(self.R, float))

    def describe(self) -> dict[str, Any]:
        return {"Q_e_diag": list(self.Q_e), "R_diag": list(self.R), "lambda": self.discount,
                "critic_degrees": list(self.critic_degrees), "actor_degrees": list(self.actor_degrees),
                "window_s": self.window_s, "tol": self.tol, "max_iter": self.max_iter, "per_axis": self.per_axis,
                "smooth_hz": self.smooth_hz, "q_inner": list(self.q_inner), "offsets": self.offsets,
                "position_input": self.position_input, "kinematic_hz": self.kinematic_hz, "estimator": self.estimator, "stride_s": self.stride_s, "iv_lag_s": self.iv_lag_s,
                "instruments": self.instruments, "shift_dead_time": self.shift_dead_time,
                "consistent_data": self.consistent_data, "observer_rad_s": self.observer_rad_s, "highpass_rad_s": self.highpass_rad_s,
                "pool_horizontal": self.pool_horizontal}


#: the seed's settings (Q_e = 100 I6, R = I3, lambda = 0.01, quadratic critic, linear actor, 10 ms windows)
SEED = {loop: LoopSettings((100.0,) * 6, (1.0,) * 3, 0.01) for loop in LOOPS}

#: defaults (``ddpi-mav train --help`` says why). Position: the seed's (u_p in m/s^2 keeps R = I
#: meaningful: poles -1.0 and -9.9 rad/s). Attitude: separate angle / rate weights (the seed's
#: Q_e = 100 I gives poles near -1 and -980 rad/s on the stub), roll/pitch poles near -40 rad/s,
#: learned per axis.
DEFAULTS = {
    "position": LoopSettings((100.0, 100.0) * 3, (1.0,) * 3, 0.01),
    "attitude": LoopSettings((300.0, 0.3) * 3, (1.0,) * 3, 0.01, per_axis=True),
}


def diagonal(text_or_values: Any, n: int, name: str) -> tuple[float, ...]:
    """A diagonal from one value (times identity), a per-axis (value, rate) pair (n = 6), or n values."""
    if isinstance(text_or_values, str):
        parts = [p for p in text_or_values.replace(" ", "").split(",") if p]
        try:
            values = [float(p) for p in parts]
        except ValueError:
            raise ConfigError(f"{name}: not a number list: {text_or_values!r}") from None
    else:
        values = [float(v) for v in np.atleast_1d(text_or_values)]
    if len(values) == 1:
        values = values * n
    elif len(values) == 2 and n == 6:
        values = values * 3
    if len(values) != n or not all(np.isfinite(v) and v > 0 for v in values):
        raise ConfigError(f"{name} needs 1, {'2 (value, rate) or ' if n == 6 else ''}{n} positive numbers, got {text_or_values!r}")
    return tuple(values)


def settings_with(base: LoopSettings, **changes: Any) -> LoopSettings:
    """``base`` with the given (non-None) fields replaced."""
    return replace(base, **{k: v for k, v in changes.items() if v is not None})
