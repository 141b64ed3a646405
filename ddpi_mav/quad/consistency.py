"""Kinematically consistent position-loop data from an estimator's inconsistent outputs (pure).

An autopilot's estimator (PX4 EKF2) publishes a position, a velocity and an attitude that do not
obey ``p' = v`` and ``v' = a - d v + c`` with each other (``a`` the acceleration realised from the
estimated attitude and the applied thrust): on the shared PX4 SIH logs the velocity equation misses
by 0.22-0.30 m/s^2 RMS over 0.2 s windows, 3-4x the default exploration (docs/autopilot_loop.md
section 6), while the simulator's ground truth obeys it to 0.004 m/s^2. Two treatments make the
training data obey the position loop's model:

- :func:`consistent_errors`: a causal observer that integrates the realised acceleration
  (``e_p_hat' = e_v_hat`` exactly, ``e_v_hat' = a - d v_hat + c - a_d + k1 (e_p - e_p_hat) + k2 (e_v - e_v_hat)``)
  and follows the estimator's position and velocity only below ``crossover_rad_s``. Above it the
  data are those of the realised acceleration (which the autopilot's attitude loop tracks against
  its own estimate, so it obeys the inner-loop model); below it they are the estimator's.
- :func:`highpass_zero_phase`: a zero-phase high-pass applied alike to every state and input. A
  linear filter commutes with linear time-invariant dynamics, so the filtered data obey the same
  model while the slow disturbances (attitude-estimate bias, the observer's corrections, offsets)
  are removed; constants with them (the constant input is then not learned).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.signal import butter, sosfiltfilt

FloatArray = NDArray[np.float64]
#: Butterworth order of the high-pass (forward-backward: 4th-order magnitude, zero phase)
HIGHPASS_ORDER = 2
#: samples this many time constants (1 / cutoff) from each segment end are dropped after the high-pass. The odd
#: padding's transient scales with what the filter removes, so it is worst on the reference: a 1 m/s, 0.5 rad/s
#: circle keeps 5.9 % (0.059 m/s) through a 1 rad/s high-pass, and its filtered velocity is off by up to 92 % of that
#: 2 s from an end, 47 % at 3 s, 13 % at 4 s, 4.5 % at 5 s (tests/unit/quad/test_consistency.py). At 2 (the former
#: value, chosen under the ARX(2, 2) stability check) the profile's 60 s collects took 7-21 iterations with the
#: feed-forward 6-29 % off; at 5, with north and east learned as one law, 6 iterations, gains 1.6-3.1 % and the
#: feed-forward 5-8 % from the model optimum (docs/autopilot_loop.md sections 11-12)
EDGE_TIME_CONSTANTS = 5.0


def consistent_errors(t_s: ArrayLike, e_p: ArrayLike, e_v: ArrayLike, a: ArrayLike, v_d: ArrayLike, a_d: ArrayLike,
                      drag_1_s: float, offset_m_s2: float, crossover_rad_s: float) -> tuple[FloatArray, FloatArray]:
    """Position and velocity errors (m, m/s; one NED axis, (N,) each) consistent with the realised acceleration.

    ``a`` the realised acceleration (m/s^2), ``v_d``, ``a_d`` the reference velocity and acceleration;
    drag ``d`` (1/s) and offset ``c`` (m/s^2) as fitted (:func:`ddpi_mav.quad.loops.estimate_thrust_gain`).
    Observer gains ``k1 = w^2``, ``k2 = max(0, 2 w - d)`` for ``w = crossover_rad_s``: the error poles are the
    roots of ``s^2 + (d + k2) s + k1`` (a double pole at ``-w`` when ``w >= d / 2``; for w 0.2, d 1: -0.04 and
    -0.96 rad/s, the position followed over ~25 s). Causal, starts at the first measured sample, trapezoidal
    in ``a``. ``crossover_rad_s <= 0``: unchanged.
    """
    t, ep, ev = (np.asarray(x, float) for x in (t_s, e_p, e_v))
    if crossover_rad_s <= 0:
        return ep.copy(), ev.copy()
    a, vd, ad = (np.asarray(x, float) for x in (a, v_d, a_d))
    k1, k2 = crossover_rad_s**2, max(0.0, 2.0 * crossover_rad_s - drag_1_s)
    drive = 0.5 * (a[1:] + a[:-1]) - 0.5 * (ad[1:] + ad[:-1]) + offset_m_s2 - drag_1_s * vd[:-1]
    h = np.diff(t)
    P, V = np.empty_like(ep), np.empty_like(ev)
    p, v = float(ep[0]), float(ev[0])
    P[0], V[0] = p, v
    for k in range(len(h)):  # a linear recursion: N is a few thousand per segment
        acc = drive[k] - drag_1_s * v + k1 * (ep[k] - p) + k2 * (ev[k] - v)
        p += h[k] * v + 0.5 * h[k] * h[k] * acc
        v += h[k] * acc
        P[k + 1], V[k + 1] = p, v
    return P, V


def highpass_zero_phase(t_s: ArrayLike, y: ArrayLike, cutoff_rad_s: float) -> FloatArray:
    """``y`` (N,) or (N, d) sampled at ``t_s`` high-passed at ``cutoff_rad_s`` with zero phase (median spacing).

    Odd padding of up to 20 s; :data:`EDGE_TIME_CONSTANTS` / cutoff seconds at each end still carry the
    edge transient (the caller drops them). ``cutoff_rad_s <= 0``: a copy.
    """
    y = np.array(y, dtype=float)
    t = np.asarray(t_s, float)
    if cutoff_rad_s <= 0 or len(t) < 2:
        return y
    fs = 1.0 / float(np.median(np.diff(t)))
    sos = butter(HIGHPASS_ORDER, cutoff_rad_s / (2.0 * np.pi), btype="high", fs=fs, output="sos")
    return sosfiltfilt(sos, y, axis=0, padtype="odd", padlen=min(len(y) - 1, int(20.0 * fs)))


def edge_trim(t_s: ArrayLike, cutoff_rad_s: float) -> NDArray[np.bool_]:
    """Samples of a segment clear of the high-pass's edge transients (all when ``cutoff_rad_s <= 0``)."""
    t = np.asarray(t_s, float)
    if cutoff_rad_s <= 0:
        return np.ones(len(t), bool)
    margin = EDGE_TIME_CONSTANTS / cutoff_rad_s
    return (t >= t[0] + margin) & (t <= t[-1] - margin)
