"""The realised position input and the thrust gain that gives it physical units (pure).

The realised position input is what acted on the vehicle, not what was asked: the applied
thrust (piecewise constant from the time each set-point took effect) along the MEASURED
body z axis, ``u_p = g e3 - k thrust R e3``, averaged exactly over every telemetry interval
with the attitude interpolated between samples (ALGORITHM §6: an input one interval late, or
assumed constant while the attitude lags, breaks the data). ``k = g / hover_thrust`` is
estimated from the logged velocities (least squares on ``dv = (g e3 - k T R e3) dt``), so
``u_p`` has physical units without a model of the vehicle.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ddpi_mav.errors import DataError
from ddpi_mav.quad.cascade import GRAVITY_M_S2

FloatArray = NDArray[np.float64]
E3 = np.array([0.0, 0.0, 1.0])


def hold_means(t_s: ArrayLike, t_from_s: ArrayLike, values: ArrayLike) -> FloatArray:
    """Exact mean over each interval ``[t[i], t[i+1]]`` of a piecewise-constant signal; (N-1, d).

    ``values[j]`` holds from ``t_from_s[j]`` (increasing) until the next one; before the first
    change the first value is assumed (the caller trims such samples).
    """
    t, tf = np.asarray(t_s, float), np.asarray(t_from_s, float)
    v = np.asarray(values, float).reshape(len(tf), -1)
    cum = np.concatenate([np.zeros((1, v.shape[1])), np.cumsum(v[:-1] * np.diff(tf)[:, None], axis=0)])
    j = np.clip(np.searchsorted(tf, t, side="right") - 1, 0, len(tf) - 1)
    integral = cum[j] + v[j] * (t - tf[j])[:, None]
    return np.diff(integral, axis=0) / np.diff(t)[:, None]


def thrust_axis_means(t_s: ArrayLike, body_z_ned: ArrayLike, t_from_s: ArrayLike, thrust: ArrayLike) -> FloatArray:
    """Mean of ``thrust(t) * b3(t)`` over each telemetry interval; (N-1, 3).

    ``thrust`` is piecewise constant (applied from ``t_from_s``), the body z axis ``b3`` (N, 3)
    is linear between the telemetry samples; the integral is exact for that model.
    """
    t, b3 = np.asarray(t_s, float), np.asarray(body_z_ned, float)
    tf, thr = np.asarray(t_from_s, float), np.asarray(thrust, float)
    n = len(t) - 1
    # sub-interval break points: telemetry times plus every thrust change inside an interval
    inside = tf[(tf > t[0]) & (tf < t[-1])]
    pts = np.union1d(t, inside)
    k = np.clip(np.searchsorted(t, pts, side="right") - 1, 0, n - 1)  # interval of each point
    frac = (pts - t[k]) / (t[k + 1] - t[k])
    b3_pts = b3[k] + frac[:, None] * (b3[k + 1] - b3[k])
    b3_pts[-1] = b3[-1]
    j = np.clip(np.searchsorted(tf, pts[:-1], side="right") - 1, 0, len(tf) - 1)
    pieces = (0.5 * (b3_pts[:-1] + b3_pts[1:])) * (thr[j] * np.diff(pts))[:, None]
    owner = np.clip(np.searchsorted(t, pts[:-1], side="right") - 1, 0, n - 1)
    out = np.zeros((n, 3))
    np.add.at(out, owner, pieces)
    return out / np.diff(t)[:, None]


def realised_accel(thrust_axis_mean: ArrayLike, accel_per_thrust_m_s2: float, gravity_m_s2: float = GRAVITY_M_S2) -> FloatArray:
    """Realised ``u_p = g e3 - k <thrust b3>`` (NED, m/s^2) from :func:`thrust_axis_means`."""
    return gravity_m_s2 * E3 - accel_per_thrust_m_s2 * np.asarray(thrust_axis_mean, float)


@dataclass(frozen=True)
class ThrustGain:
    """Thrust-to-acceleration gain estimated from data, with drag and constant offsets.

    Fitted model (NED, per window): ``dv/dt = g e3 - k thrust R e3 - D v + c`` with
    ``D = d I`` (linear drag, 1/s; one coefficient: a climb at a constant rate makes a separate
    vertical drag collinear with ``k``) and ``c = [c_n, c_e, 0]`` a constant horizontal
    acceleration (m/s^2: estimate biases, wind). A constant vertical offset cannot be told apart from
    ``k`` at a near-constant thrust: it is the hover-thrust estimate itself (``g - k thrust_hover = 0``). ``accel_per_thrust_m_s2`` is ``k`` (m/s^2 per unit
    normalised thrust), ``hover_thrust`` = g / k, ``residual_rms_m_s2`` the RMS of the unexplained
    acceleration over ``intervals`` windows.
    """

    accel_per_thrust_m_s2: float
    hover_thrust: float
    residual_rms_m_s2: float
    intervals: int
    drag_1_s: tuple[float, float] = (0.0, 0.0)  # (horizontal, vertical)
    offset_m_s2: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def describe(self) -> dict[str, Any]:
        return {"accel_per_thrust_m_s2": self.accel_per_thrust_m_s2, "hover_thrust": self.hover_thrust,
                "residual_rms_m_s2": self.residual_rms_m_s2, "intervals": self.intervals,
                "drag_horizontal_1_s": self.drag_1_s[0], "drag_vertical_1_s": self.drag_1_s[1],
                "offset_ned_m_s2": list(self.offset_m_s2)}


#: the thrust-gain fit integrates over windows of about this length (s): the velocity noise at the
#: window ends then enters the regressors (window means) only through a few samples out of many
GAIN_WINDOW_S = 0.5


def _gain_rows(t: FloatArray, v: FloatArray, tb: FloatArray, window_s: float, g: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Design rows (3 per window) for ``[k, d, c_n, c_e]``, right-hand sides and window lengths."""
    h = np.diff(t)
    s_tb = np.concatenate([np.zeros((1, 3)), np.cumsum(tb * h[:, None], axis=0)])
    s_v = np.concatenate([np.zeros((1, 3)), np.cumsum(0.5 * (v[1:] + v[:-1]) * h[:, None], axis=0)])
    edges = np.unique(np.searchsorted(t, np.arange(t[0], t[-1] + 1e-12, window_s)))
    edges = edges[edges < len(t)]
    if edges[-1] != len(t) - 1:
        edges = np.append(edges, len(t) - 1)
    i0, i1 = edges[:-1], edges[1:]
    dt = t[i1] - t[i0]
    itb, iv = s_tb[i1] - s_tb[i0], s_v[i1] - s_v[i0]
    rhs = (v[i1] - v[i0]) - g * E3 * dt[:, None]
    A = np.zeros((len(dt), 3, 4))
    A[:, :, 0] = -itb
    A[:, :, 1] = -iv
    A[:, 0, 2], A[:, 1, 3] = dt, dt
    return A.reshape(-1, 4), rhs.reshape(-1), np.repeat(dt, 3)


def estimate_thrust_gain(
    pieces: list[tuple[FloatArray, FloatArray, FloatArray]], gravity_m_s2: float = GRAVITY_M_S2,
    window_s: float = GAIN_WINDOW_S,
) -> ThrustGain:
    """Least-squares ``k``, drag and offsets from ``(t (N,), v_ned (N, 3), thrust_axis_mean (N-1, 3))`` pieces.

    Over windows of ``window_s``: ``v(t1) - v(t0) - g e3 (t1 - t0) = -k int thrust b3 - D int v + c (t1 - t0)``,
    integrals exact for the held thrust and trapezoidal for v. Nothing assumes drag-free flight: on a
    vehicle with linear drag a fit without ``D`` underestimates ``k`` (PX4 SIH: 18.3 instead of 19.98).
    DataError when the thrust never acted or the gain is implausible.
    """
    rows, rhs, dts = [], [], []
    for t, v, tb in pieces:
        t, v, tb = np.asarray(t, float), np.asarray(v, float), np.asarray(tb, float)
        if len(t) < 3:
            continue
        A, b, dt = _gain_rows(t, v, tb, window_s, gravity_m_s2)
        rows.append(A), rhs.append(b), dts.append(dt)
    if not rows or not np.any(np.concatenate(rows)[:, 0]):
        raise DataError("no thrust acted in the data: cannot estimate the hover thrust")
    A, b, dt = np.concatenate(rows), np.concatenate(rhs), np.concatenate(dts)
    if A.shape[0] < 3 * 4:
        raise DataError(f"too little data to estimate the thrust gain ({A.shape[0] // 3} windows of {window_s:g} s)")
    theta = np.linalg.lstsq(A / dt[:, None], b / dt, rcond=None)[0]
    k = float(theta[0])
    if not k > gravity_m_s2:
        raise DataError(f"implausible thrust gain {k:.3g} m/s^2 per unit thrust (hover thrust would be >= 1)")
    resid = (A @ theta - b) / dt
    return ThrustGain(k, gravity_m_s2 / k, float(np.sqrt(3 * np.mean(resid**2))), int(len(resid) // 3),
                      (float(theta[1]), float(theta[1])), (float(theta[2]), float(theta[3]), 0.0))
