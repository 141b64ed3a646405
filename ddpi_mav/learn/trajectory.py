"""A logged run for training: sample times, augmented states and held inputs (pure numpy, no I/O).

Also the window arithmetic on its samples: where windows of whole hold intervals start and how many
intervals a duration in seconds spans.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ddpi_mav.errors import DataError

FloatArray = NDArray[np.float64]


def _finite_check(name: str, a: FloatArray) -> None:
    bad = np.argwhere(~np.isfinite(a))
    if bad.size:
        idx = tuple(int(i) for i in bad[0])
        raise DataError(f"{name}[{', '.join(map(str, idx))}] = {a[idx]!r} is not finite (sample index {idx[0]})")


@dataclass(frozen=True, eq=False)
class Trajectory:
    """Samples of one run: times ``t`` (N,) s, augmented states ``X`` (N, n), inputs ``u``.

    ``u`` is (N, m) or (N-1, m) (a 1-D array means m = 1); ``u[k]`` is the input held on
    ``[t[k], t[k+1])`` (zero-order hold, how set-points act), so a last row is ignored.
    Time must be strictly increasing; spacing may be non-uniform. Raises
    :class:`~ddpi_mav.errors.DataError` naming the offending index.

    ``instrument_X`` / ``instrument_u`` (optional, shapes of ``X`` / ``u``): an instrument trajectory
    for ``estimator="iv"``, e.g. noise-free proxies of the state and input built from exogenous
    signals only (exploration, reference). Each window's instruments are then its moments on the
    proxies over the same samples (no lag), instead of the moments of a lagged window.
    """

    t: FloatArray
    X: FloatArray
    u: FloatArray
    instrument_X: FloatArray | None = field(default=None, repr=False)
    instrument_u: FloatArray | None = field(default=None, repr=False)
    u_hold: FloatArray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        t = np.array(self.t, dtype=float)
        X = np.array(self.X, dtype=float)
        u = np.array(self.u, dtype=float)
        if t.ndim != 1:
            raise DataError(f"t must be 1-D (N,), got shape {t.shape}")
        n = t.shape[0]
        if n < 2:
            raise DataError(f"a trajectory needs at least 2 samples, got {n}")
        X = X.reshape(-1, 1) if X.ndim == 1 else X
        u = u.reshape(-1, 1) if u.ndim == 1 else u
        if X.ndim != 2 or X.shape[0] != n:
            raise DataError(f"X must have shape ({n}, n) to match t, got {X.shape}")
        if u.ndim != 2 or u.shape[0] not in (n, n - 1):
            raise DataError(f"u must have shape ({n}, m) or ({n - 1}, m) to match t, got {u.shape}")
        if X.shape[1] < 1 or u.shape[1] < 1:
            raise DataError(f"X and u need at least one column, got {X.shape} and {u.shape}")
        for name, a in (("t", t), ("X", X), ("u", u[: n - 1])):
            _finite_check(name, a)
        dt = np.diff(t)
        bad = np.flatnonzero(dt <= 0)
        if bad.size:
            k = int(bad[0]) + 1
            raise DataError(f"time not strictly increasing at index {k}: t[{k}] = {t[k]!r} <= t[{k - 1}] = {t[k - 1]!r}")
        for a in (t, X, u):
            a.setflags(write=False)
        self._set_instruments(X.shape, u.shape)
        hold = u[: n - 1]
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "X", X)
        object.__setattr__(self, "u", u)
        object.__setattr__(self, "u_hold", hold)

    def _set_instruments(self, x_shape: tuple[int, ...], u_shape: tuple[int, ...]) -> None:
        if (self.instrument_X is None) != (self.instrument_u is None):
            raise DataError("instrument_X and instrument_u must be given together")
        if self.instrument_X is None:
            return
        zx, zu = np.array(self.instrument_X, dtype=float), np.array(self.instrument_u, dtype=float)
        zx, zu = (zx.reshape(-1, 1) if zx.ndim == 1 else zx), (zu.reshape(-1, 1) if zu.ndim == 1 else zu)
        if zx.shape != x_shape or zu.shape != u_shape:
            raise DataError(f"instrument_X / instrument_u must have the shapes of X / u {x_shape} / {u_shape}, "
                            f"got {zx.shape} / {zu.shape}")
        _finite_check("instrument_X", zx)
        _finite_check("instrument_u", zu[: x_shape[0] - 1])
        object.__setattr__(self, "instrument_X", zx)
        object.__setattr__(self, "instrument_u", zu)

    def instrument_trajectory(self) -> Trajectory | None:
        """The instrument proxies as a trajectory on the same times (None when not given)."""
        if self.instrument_X is None:
            return None
        return Trajectory(self.t, self.instrument_X, self.instrument_u)

    @property
    def n_samples(self) -> int:
        return int(self.t.shape[0])

    @property
    def n_states(self) -> int:
        return int(self.X.shape[1])

    @property
    def n_inputs(self) -> int:
        return int(self.u.shape[1])

    @property
    def duration_s(self) -> float:
        return float(self.t[-1] - self.t[0])


def window_starts(n_samples: int, window: int, stride: int) -> NDArray[np.int64]:
    """Start indices of windows of ``window`` hold intervals every ``stride`` samples (none spans the end)."""
    last = n_samples - 1 - window
    return np.arange(0, last + 1, stride, dtype=np.int64) if last >= 0 else np.zeros(0, dtype=np.int64)


def samples_for(traj: Trajectory, seconds: float | None) -> int:
    """Hold intervals closest to ``seconds`` at the median spacing (ties up; at least 1; None -> 1)."""
    if seconds is None:
        return 1
    return max(1, int(np.floor(seconds / float(np.median(np.diff(traj.t))) + 0.5 + 1e-9)))
