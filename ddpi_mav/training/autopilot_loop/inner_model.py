"""The autopilot's attitude loop identified from the data: its lag, its dead time and ARX models (numerics).

On the ``--inner autopilot`` path the position loop's plant includes the attitude loop. What the data say
about it, measured on :class:`~ddpi_mav.training.autopilot_loop.pieces.CommandedPiece` segments once the
thrust gain is known: the lag of the realised acceleration behind the commanded one (:func:`inner_lag`,
which decides the formulation), the dead time (:func:`estimate_delay`) and, per horizontal axis, the
ARX model the stability check closes the learned law on (:func:`inner_models`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ddpi_mav.errors import DataError
from ddpi_mav.quad import commanded_state
from ddpi_mav.quad.realised_input import ThrustGain
from ddpi_mav.training.autopilot_loop.pieces import CommandedPiece, commanded_inputs

FloatArray = NDArray[np.float64]


#: candidate dead times of the attitude loop (s): 0 to 150 ms on PX4's 4 ms grid
DELAY_CANDIDATES_S = np.arange(0.0, 0.1501, 0.004)


def _rows(a: FloatArray, u: FloatArray, order: int, delay_steps: int) -> tuple[FloatArray, FloatArray]:
    """Regressors and targets of ``a[k] = sum_i c_i a[k-i] + sum_j b_j u[k-1-D-j] + c0`` (ARX(order, order))."""
    k = np.arange(max(order, delay_steps + order), len(a))
    cols = [a[k - i] for i in range(1, order + 1)] + [u[k - 1 - delay_steps - j] for j in range(order)]
    return np.stack(cols + [np.ones(len(k))], axis=-1), a[k]


def delay_fit_residual(t: FloatArray, a: FloatArray, u: FloatArray) -> float:
    """Relative residual of ``a[k+1] = c1 a[k] + c2 a[k-1] + c3 u[k] + c4 u[k-1] + c0`` (one axis, ARX(2, 2)).

    ``a`` (N,) the realised acceleration at the samples, ``u`` (N-1,) the commanded one held over each
    interval (shifted by a candidate dead time): the shift that explains ``a`` best is the dead time.
    """
    A, y = _rows(a, u, 2, 0)
    theta = np.linalg.lstsq(A, y, rcond=None)[0]
    return float(np.linalg.norm(A @ theta - y) / max(np.linalg.norm(y - y.mean()), 1e-300))


#: order of the inner-loop model the stability check identifies (ARX(n, n), docs/autopilot_loop.md section 9). On a 60 s
#: profile collect against the profile's linearised 10-state loop: ARX(2, 2) has 0.74 of gain at 15 rad/s where the
#: loop has 0.65, calls the model optimum unstable (radius 1.037 per 8 ms; truth 0.99207) and the stub-trained
#: double-integrator law stable (0.996; truth 1.0037). ARX(6, 6) per axis called the optimum unstable through a
#: 25-30 rad/s mode on 6 of 8 logs (1.001-1.015: estimate noise lifts its gain there, 0.64 at 20 rad/s against 0.33
#: noise-free); ARX(8, 8) pooled over both axes (:func:`fit_axis_models`, section 11) calls it stable on all 8
STABILITY_ORDER = 8


@dataclass(frozen=True)
class InnerModel:
    """``a[k] = sum_i c_i a[k-i] + sum_j b_j u[k-1-D-j] + c0`` (i = 1..n, j = 0..n-1): one horizontal axis's inner
    loop identified from the data (equation error, least squares), ``u[k]`` the commanded acceleration held over
    ``[t_k, t_{k+1})``, ``D`` whole samples of dead time; ``theta = [c_1..c_n, b_0..b_{n-1}, c0]``; ``residual`` the
    fit's relative residual."""

    order: int
    delay_steps: int
    theta: FloatArray
    residual: float

    def response(self, w_rad_s: ArrayLike, h_s: float) -> NDArray[np.complex128]:
        """Frequency response ``a / u`` at ``w_rad_s`` (rad/s) for the sample period ``h_s``."""
        n, th = self.order, self.theta
        z = np.exp(1j * np.asarray(w_rad_s, float) * h_s)
        num = sum(th[n + j] * z ** (-(1 + self.delay_steps + j)) for j in range(n))
        return num / (1.0 - sum(th[i - 1] * z ** (-i) for i in range(1, n + 1)))


def fit_inner_model(pairs: list[tuple[FloatArray, FloatArray]], order: int = STABILITY_ORDER,
                    max_delay_steps: int = 18) -> InnerModel:
    """The :class:`InnerModel` of ``order`` pooled over ``(a (N,), u (N-1,))`` pieces at the dead time (whole samples,
    0..``max_delay_steps``) with the smallest relative residual; DataError when no piece is long enough."""
    best = None
    for D in range(max_delay_steps + 1):
        rows = [_rows(a, u, order, D) for a, u in pairs if len(a) > D + 2 * order + 2]
        if not rows:
            raise DataError("no segment is long enough to identify the inner loop")
        A, y = np.vstack([r[0] for r in rows]), np.concatenate([r[1] for r in rows])
        theta = np.linalg.lstsq(A, y, rcond=None)[0]
        res = float(np.linalg.norm(A @ theta - y) / max(np.linalg.norm(y - y.mean()), 1e-300))
        if best is None or res < best.residual:
            best = InnerModel(order, D, theta, res)
    assert best is not None
    return best


#: the horizontal axes share one inner-loop model when their own ones differ by less than this (relative frequency
#: response at :data:`AGREEMENT_RAD_S`; measured on the profile's collects and the PX4 logs: at most 0.08)
POOL_TOLERANCE = 0.15
AGREEMENT_RAD_S = np.array([2.0, 4.0, 6.0, 8.0, 10.0])


def fit_axis_models(pairs_by_axis: list[list[tuple[FloatArray, FloatArray]]], h_s: float) -> list[InnerModel]:
    """One :class:`InnerModel` per axis (:func:`fit_inner_model` on its ``(a, u)`` pieces): a single model fitted to
    all axes' data when the axes' own models agree within :data:`POOL_TOLERANCE` at 2-10 rad/s (a quadrotor's roll
    and pitch loops; twice the data halves the estimate noise's share of the fit), else each axis's own."""
    own = [fit_inner_model(pairs) for pairs in pairs_by_axis]
    g = np.array([m.response(AGREEMENT_RAD_S, h_s) for m in own])
    spread = np.abs(g[:, None, :] - g[None, :, :])  # every pair of axes, every frequency
    if float(np.max(spread / np.maximum(np.abs(g).mean(axis=0), 1e-9))) >= POOL_TOLERANCE:
        return own
    shared = fit_inner_model([p for pairs in pairs_by_axis for p in pairs])
    return [shared] * len(own)

#: the commanded formulation is used when the inner loop lags more than this (s): the shift of the commanded
#: acceleration that the realised one matches best (measured: PX4 SIH 168 ms; the stub's default vehicle
#: 32 ms, where the commanded input is nearly a function of the state and the realised formulation is exact)
INNER_LAG_LIMIT_S = 0.08
LAG_CANDIDATES_S = np.arange(0.0, 0.3001, 0.008)


def inner_mismatch(segments: list[tuple[FloatArray, FloatArray]]) -> float:
    """RMS of (realised - commanded) horizontal acceleration relative to the commanded one's spread.

    ``segments``: per segment ``(X (N, 18), u (N-1, 3))``, augmented states and commanded inputs held over
    the intervals.
    """
    a = np.concatenate([0.5 * (X[1:, [6, 8]] + X[:-1, [6, 8]]) for X, _ in segments])
    c = np.concatenate([u[:, :2] for _, u in segments])
    return float(np.sqrt(np.mean((a - c) ** 2)) / max(float(np.sqrt(np.mean((c - c.mean(0)) ** 2))), 1e-300))


def inner_lag(pieces: list[CommandedPiece], gain: ThrustGain) -> tuple[float, float, float]:
    """The inner loop's lag (s): the shift of the commanded horizontal acceleration that the realised one
    matches best, with the relative RMS mismatch at that shift and without it
    (:func:`inner_mismatch`; candidates 0-300 ms, 8 ms apart)."""
    k = gain.accel_per_thrust_m_s2
    inner = [np.concatenate([np.zeros((len(c.thrust), 6)), commanded_state.inner_state(c.thrust, c.euler, c.omega, k)], axis=1)
             for c in pieces]  # the inner states at their place in X (columns 6-11)
    values = [commanded_state.commanded_accel(c.setpoints.values[:, 0], c.setpoints.q_wxyz, k) for c in pieces]
    shifts = LAG_CANDIDATES_S
    scores = [inner_mismatch([(x, commanded_inputs(c, k, float(s), v)) for c, x, v in zip(pieces, inner, values)])
              for s in shifts]
    best = int(np.argmin(scores))
    return float(shifts[best]), float(scores[best]), float(scores[0])


def estimate_delay(pieces: list[CommandedPiece], gain: ThrustGain) -> tuple[float, dict[str, float]]:
    """The attitude loop's dead time (s): the shift of the commanded input that best explains the realised
    horizontal acceleration (:func:`delay_fit_residual`, summed over axes and pieces)."""
    k = gain.accel_per_thrust_m_s2
    inner = [commanded_state.inner_state(c.thrust, c.euler, c.omega, k) for c in pieces]
    values = [commanded_state.commanded_accel(c.setpoints.values[:, 0], c.setpoints.q_wxyz, k) for c in pieces]
    scores = []
    for tau in DELAY_CANDIDATES_S:
        total = 0.0
        for c, x, val in zip(pieces, inner, values):
            u = commanded_inputs(c, k, float(tau), val)
            total += sum(delay_fit_residual(c.piece.t_s, x[:, 2 * ax], u[:, ax]) ** 2 for ax in commanded_state.HORIZONTAL)
        scores.append(total)
    best = int(np.argmin(scores))
    return float(DELAY_CANDIDATES_S[best]), {"residual_at_best": float(np.sqrt(scores[best])),
                                                       "residual_at_zero": float(np.sqrt(scores[0]))}


def inner_models(pieces: list[CommandedPiece], gain: ThrustGain) -> list[InnerModel]:
    """Per horizontal axis the inner loop the stability check uses (:func:`fit_axis_models`:
    ARX of :data:`STABILITY_ORDER`, shared by the axes when they agree), from the unshifted
    input."""
    k = gain.accel_per_thrust_m_s2
    inner = [commanded_state.inner_state(c.thrust, c.euler, c.omega, k) for c in pieces]
    inputs = [commanded_inputs(c, k, 0.0) for c in pieces]
    h = float(np.median(np.concatenate([np.diff(c.piece.t_s) for c in pieces])))
    return fit_axis_models([[(x[:, 2 * ax], u[:, ax]) for x, u in zip(inner, inputs)] for ax in commanded_state.HORIZONTAL], h)
