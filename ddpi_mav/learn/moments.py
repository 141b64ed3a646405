"""Window moments of the off-policy Bellman equation, computed and compressed once per dataset (ALGORITHM §2).

The moments of a window (:mod:`ddpi_mav.learn.layout`) are integrals over its hold intervals.
State integrals use the trapezoid rule on the logged time stamps, interval by interval; the
input is the zero-order hold ``u[k]`` on ``[t[k], t[k+1])``. Windows start every ``stride``
samples, so the samples at a given offset in every window of a chunk are one strided view: a
window's trapezoid integral is the weighted sum of its ``w + 1`` samples (weights from the
interval lengths), done for all windows of the chunk at once on (terms, windows) arrays whose
transpose is the Fortran-ordered block LAPACK factors in place.

The stacked moment matrix is compressed once by a streaming (chunked) Householder QR: only its
small triangular factor is kept, so memory and the cost of each iteration do not grow with the
log. With instrumental variables (``estimator="iv"``) the kept factor is the moment matrix
projected on the instruments (:mod:`ddpi_mav.learn.estimators`), of the same small size.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ddpi_mav.learn.basis import PolynomialBasis
from ddpi_mav.learn.estimators import InstrumentedQR, InstrumentSummary, StreamingQR
from ddpi_mav.learn.layout import MomentLayout
from ddpi_mav.learn.trajectory import Trajectory, samples_for, window_starts

FloatArray = NDArray[np.float64]
PolicyFn = Callable[[FloatArray], FloatArray]

#: windows / samples per chunk of the streaming QR (bounds the working memory; ~2k rows is fastest)
CHUNK_WINDOWS = 2048
CHUNK_SAMPLES = 16384


@dataclass
class Moments:
    """Compressed moments of a dataset: the triangular factor of the stacked moment matrix and totals."""

    layout: MomentLayout
    R: FloatArray  # (n_moments, n_moments) upper triangular, M = Q R
    total: FloatArray  # (n_moments,) sum of all window rows (total integrals)
    n_windows: int
    n_samples: int
    window_samples: list[int]
    stride_samples: list[int]
    excitation_ratio: FloatArray  # (m,) per input ||u_j - best w' psi(X)|| / ||u_j|| over the samples
    estimator: str = "ols"
    instruments: InstrumentSummary | None = None  # "iv": instrument count, rank, scaled condition
    lag_samples: list[int] = field(default_factory=list)  # "iv": instrument window start, samples before


@dataclass(frozen=True)
class _Windows:
    """``n`` windows of ``window`` intervals every ``stride`` samples, the first at sample 0 of a chunk."""

    n: int
    window: int
    stride: int

    def at(self, offset: int) -> slice:
        """Sample ``offset`` of every window (a strided view along the samples axis)."""
        return slice(offset, offset + self.stride * (self.n - 1) + 1, self.stride)

    def by_offset(self, values: Callable[[FloatArray], FloatArray], samples: FloatArray, count: int) -> list[FloatArray]:
        """``values`` (d, n) at offsets ``0..count-1`` of every window, each sample evaluated once.

        ``values`` maps rows of ``samples`` (k, ...) to columns (d, k). Samples are grouped by their
        index modulo the stride, so every offset is a contiguous column range of one group.
        """
        s, n = self.stride, self.n
        parts = [samples[r : r + s * (n - 1 + (count - 1 - r) // s) + 1 : s] for r in range(min(s, count))]
        grouped = values(np.concatenate(parts) if len(parts) > 1 else parts[0])  # one evaluation: fewer calls
        first = np.cumsum([0] + [len(p) for p in parts])
        return [grouped[:, first[j % s] + j // s : first[j % s] + j // s + n] for j in range(count)]

    def trapezoid_weights(self, h: FloatArray) -> FloatArray:
        """(window + 1, n) weights of each window's samples in its trapezoid integral, s."""
        c = np.zeros((self.window + 1, self.n))
        for i in range(self.window):
            half = 0.5 * h[self.at(i)]
            c[i] += half
            c[i + 1] += half
        return c


def _integrate(values: list[FloatArray], c: FloatArray, out: FloatArray) -> None:
    """Trapezoid integrals (d, n) over each window from the values at its samples (window + 1 of (d, n))."""
    np.multiply(values[0], c[0], out=out)
    scratch = np.empty_like(out)
    for j in range(1, len(values)):
        out += np.multiply(values[j], c[j], out=scratch)


def _window_rows(
    traj: Trajectory, a: int, win: _Windows, lay: MomentLayout, actor: PolynomialBasis, R: FloatArray,
    u0: PolicyFn | None, out: FloatArray,
) -> None:
    """Moment rows, transposed (n_moments, n) in layout order, of the windows starting at a, a + stride, ...

    ``out`` is a C-contiguous block of rows (its row blocks are reshaped in place).
    """
    b = a + win.stride * (win.n - 1) + win.window
    X = traj.X[a : b + 1]
    h = np.diff(traj.t[a : b + 1])
    w, l, m = win.window, lay.l_psi, lay.m
    F = win.by_offset(lambda Y: lay.monomials(Y).T, X, w + 1)  # the first l_phi monomials are the critic's terms
    psi = win.by_offset(lambda Y: actor(Y).T, X, w + 1)
    u = win.by_offset(lambda Y: Y.T, traj.u_hold[a:b], w)
    c = win.trapezoid_weights(h)
    sl = lay.slices
    np.subtract(F[w][: lay.l_phi], F[0][: lay.l_phi], out=out[sl["dphi"]])
    _integrate(F, c, out[sl["mono"]])
    held = out[sl["N"]].reshape(l, m, win.n)  # u held on each interval: exact
    dur = out[sl["dur"]][0]
    for i in range(w):
        hi = h[win.at(i)]
        trap = (psi[i] + psi[i + 1]) * (0.5 * hi)
        step = trap[:, None, :] * u[i][None, :, :]
        if i:
            held += step
            dur += hi
        else:
            held[...], dur[...] = step, hi
    if u0 is not None:
        def extra(Y: FloatArray) -> FloatArray:
            u0x = np.asarray(u0(Y), dtype=float).reshape(len(Y), m).T
            return np.vstack([(actor(Y).T[:, None, :] * u0x[None, :, :]).reshape(l * m, -1), np.sum((R @ u0x) * u0x, axis=0)[None]])
        _integrate(win.by_offset(extra, X, w + 1), c, out[sl["N0"].start :])


def _excitation_rows(traj: Trajectory, a: int, n_held: int, actor: PolynomialBasis) -> FloatArray:
    """Rows ``[psi(X[k]), u[k]]`` (n_held, l_psi + m) of the held samples a..a + n_held - 1, Fortran-ordered."""
    rows = np.empty((actor.n_features + traj.n_inputs, n_held))
    rows[: actor.n_features] = actor(traj.X[a : a + n_held]).T
    rows[actor.n_features :] = traj.u_hold[a : a + n_held].T
    return rows.T


def compute_moments(
    trajectories: Sequence[Trajectory], critic: PolynomialBasis, actor: PolynomialBasis,
    Q: FloatArray, R: FloatArray, window_s: float | None = None, stride_s: float | None = None,
    initial_policy: PolicyFn | None = None, estimator: str = "ols", iv_lag_s: float | None = None,
) -> Moments:
    """Window moments of every trajectory, compressed by a streaming QR (windows never span two runs).

    ``estimator="iv"``: the instruments of a window are the moment row of the window of the same
    length that ends ``iv_lag_s`` (rounded to hold intervals, None = 1) before it starts, so they
    share no sample with it; windows without such a predecessor in their run are left out. A
    trajectory with instrument proxies (``Trajectory.instrument_X``) uses the same window on them instead.
    """
    m = trajectories[0].n_inputs
    lay = MomentLayout.build(critic, actor, Q, m, initial_policy is not None)
    iv = estimator == "iv"
    n_mom = lay.n_moments
    moment_qr = InstrumentedQR(n_mom, n_mom) if iv else StreamingQR(n_mom)
    excite_qr = StreamingQR(actor.n_features + m)
    total = np.zeros(n_mom)
    u_energy = np.zeros(m)
    n_windows = n_samples = 0
    wins, strides, lags = [], [], []
    for traj in trajectories:
        window = samples_for(traj, window_s)
        stride = samples_for(traj, stride_s) if stride_s is not None else window
        ztraj = traj.instrument_trajectory() if iv else None
        lag = window + samples_for(traj, iv_lag_s) if iv and ztraj is None else 0
        wins.append(window)
        strides.append(stride)
        lags.append(lag)
        starts = window_starts(traj.n_samples, window, stride)
        starts = starts[starts >= lag]
        n_samples += traj.n_samples
        per_chunk = max(1, min(CHUNK_WINDOWS, CHUNK_SAMPLES // stride))
        for c0 in range(0, len(starts), per_chunk):
            win = _Windows(min(per_chunk, len(starts) - c0), window, stride)
            a = int(starts[c0])
            block = np.empty(((1 + iv) * n_mom, win.n))  # transposed rows: [instruments;] moments
            rows = block[-n_mom:]
            _window_rows(traj, a, win, lay, actor, R, initial_policy, rows)
            if iv:
                zsrc = traj if ztraj is None else ztraj
                _window_rows(zsrc, a - lag, win, lay, actor, R, initial_policy, block[:n_mom])
            total += rows.sum(axis=1)
            n_windows += win.n
            moment_qr.add(block.T, overwrite=True)
            held = _excitation_rows(traj, a, min(stride * (win.n - 1) + window, stride * win.n), actor)
            u_energy += np.sum(held[:, actor.n_features :] ** 2, axis=0)
            excite_qr.add(held, overwrite=True)
    l = actor.n_features
    resid = np.linalg.norm(excite_qr.factor()[l:, l:], axis=0)  # per input: part not a function W' psi(X)
    ratio = np.where(u_energy > 0, resid / np.sqrt(np.maximum(u_energy, 1e-300)), 0.0)
    factor, summary = moment_qr.factor() if iv else (moment_qr.factor(), None)
    return Moments(lay, factor, total, n_windows, n_samples, wins, strides, ratio, estimator, summary, lags)
