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

:func:`wants_consistent` decides whether the data need them ("auto": the exploration against the estimates'
inconsistency); :func:`consistent` applies both to commanded-formulation trajectories.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.signal import butter, sosfiltfilt

from ddpi_mav.errors import ConfigError, DataError
from ddpi_mav.learn.trajectory import Trajectory
from ddpi_mav.quad import commanded_state
from ddpi_mav.quad.realised_input import ThrustGain
from ddpi_mav.training.autopilot_loop.pieces import CommandedPiece

FloatArray = NDArray[np.float64]
#: Butterworth order of the high-pass (forward-backward: 4th-order magnitude, zero phase)
HIGHPASS_ORDER = 2
#: samples this many time constants (1 / cutoff) from each segment end are dropped after the high-pass. The odd
#: padding's transient scales with what the filter removes, so it is worst on the reference: a 1 m/s, 0.5 rad/s
#: circle keeps 5.9 % (0.059 m/s) through a 1 rad/s high-pass, and its filtered velocity is off by up to 92 % of that
#: 2 s from an end, 47 % at 3 s, 13 % at 4 s, 4.5 % at 5 s (tests/unit/training/autopilot_loop/test_consistency.py). At 2 (the former
#: value, chosen under the ARX(2, 2) stability check) the profile's 60 s collects took 7-21 iterations with the
#: feed-forward 6-29 % off; at 5, with north and east learned as one law, 6 iterations, gains 1.6-3.1 % and the
#: feed-forward 5-8 % from the model optimum (docs/autopilot_loop.md sections 11-12)
EDGE_TIME_CONSTANTS = 5.0


def consistent_errors(t_s: ArrayLike, e_p: ArrayLike, e_v: ArrayLike, a: ArrayLike, v_d: ArrayLike, a_d: ArrayLike,
                      drag_1_s: float, offset_m_s2: float, crossover_rad_s: float) -> tuple[FloatArray, FloatArray]:
    """Position and velocity errors (m, m/s; one NED axis, (N,) each) consistent with the realised acceleration.

    ``a`` the realised acceleration (m/s^2), ``v_d``, ``a_d`` the reference velocity and acceleration;
    drag ``d`` (1/s) and offset ``c`` (m/s^2) as fitted (:func:`ddpi_mav.quad.realised_input.estimate_thrust_gain`).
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


def wants_consistent(pieces: list[CommandedPiece], gain: ThrustGain, mode: str,
                     highpass_rad_s: float = 1.0) -> tuple[bool, str]:
    """Whether to make the data consistent (:func:`consistent`) and why. ``mode`` "on", "off" or "auto": on when the
    logged exploration (RMS per horizontal axis) is smaller than the estimates' inconsistency (the thrust-gain fit's
    residual; PX4 logs: 0.068 m/s^2 against 0.32-0.34 for the 60 s ones, 1.14 against 0.34 for collect_long), or when
    every exploration frequency (the log's metadata) lies above ``highpass_rad_s``, so that the high-pass removes the
    estimates' slow errors and none of the exploration (``collect --inner autopilot``'s default, 1-7 rad/s)."""
    if mode not in ("auto", "on", "off"):
        raise ConfigError(f"consistent_data must be 'auto', 'on' or 'off', got {mode!r}")
    if mode != "auto":
        return mode == "on", f"consistent data {mode}"
    if any(c.exploration is None for c in pieces):
        return False, "consistent data off: no exploration logged"
    ex = np.concatenate([c.exploration[:, :2] for c in pieces])
    rms = float(np.sqrt(np.mean(ex**2)))
    omegas = [c.exploration_omega_rad_s for c in pieces]
    lowest = None if any(w is None for w in omegas) else min(float(np.min(w[:2])) for w in omegas)  # type: ignore[index]
    if rms < gain.residual_rms_m_s2:
        return True, (f"exploration {rms:.3f} m/s^2 RMS per horizontal axis < the estimates' inconsistency "
                      f"{gain.residual_rms_m_s2:.3f} m/s^2 (thrust-gain fit residual): consistent data on")
    if highpass_rad_s > 0 and lowest is not None and lowest >= highpass_rad_s:
        return True, (f"exploration {rms:.3f} m/s^2 RMS per horizontal axis, all of it above the {highpass_rad_s:g} rad/s "
                      f"high-pass (lowest frequency {lowest:.2f} rad/s): consistent data on")
    return False, (f"exploration {rms:.3f} m/s^2 RMS per horizontal axis >= the estimates' inconsistency "
                   f"{gain.residual_rms_m_s2:.3f} m/s^2 (thrust-gain fit residual)"
                   + ("" if lowest is None else f", lowest frequency {lowest:.2f} rad/s below the {highpass_rad_s:g} rad/s high-pass")
                   + ": consistent data off")


#: columns of ``X`` of the horizontal axes (errors, inner states, reference)
HORIZONTAL_COLUMNS = [0, 1, 2, 3, 6, 7, 8, 9, 12, 13, 14, 15]


def consistent(trajs: list[Trajectory], gain: ThrustGain, observer_rad_s: float,
               highpass_rad_s: float) -> tuple[list[Trajectory], list[int]]:
    """The trajectories with the errors made consistent with the realised acceleration (the vertical's: its input)
    (:func:`consistent_errors` at ``observer_rad_s``), then their states and inputs
    high-passed at ``highpass_rad_s`` (zero phase; edge transients dropped); 0 switches either off. Segments too short
    to keep samples clear of the edges are left out: returns the others and their indices in ``trajs``; DataError when
    none is long enough."""
    out, kept = [], []
    for i, tr in enumerate(trajs):
        keep = np.flatnonzero(edge_trim(tr.t, highpass_rad_s))
        if len(keep) < 3:
            continue
        X = np.array(tr.X)
        for ax in commanded_state.HORIZONTAL:
            e, r = 2 * ax, 12 + 2 * ax
            X[:, e], X[:, e + 1] = consistent_errors(tr.t, X[:, e], X[:, e + 1], X[:, 6 + e], X[:, r], X[:, r + 1],
                                                               gain.drag_1_s[0], gain.offset_m_s2[ax], observer_rad_s)
        u = np.array(tr.u_hold)
        a_z = np.concatenate([u[:, 2], u[-1:, 2]])  # the vertical's realised input, held: its acceleration
        X[:, 4], X[:, 5] = consistent_errors(tr.t, X[:, 4], X[:, 5], a_z, X[:, 16], X[:, 17], gain.drag_1_s[1], 0.0,
                                                       observer_rad_s)
        if highpass_rad_s > 0:  # the horizontal axes (the vertical one keeps its realised input and constant)
            X[:, HORIZONTAL_COLUMNS] = highpass_zero_phase(tr.t, X[:, HORIZONTAL_COLUMNS], highpass_rad_s)
            u[:, :2] = highpass_zero_phase(tr.t[:-1], u[:, :2], highpass_rad_s)
        out.append(Trajectory(tr.t[keep], X[keep], u[keep[0]:keep[-1]]))
        kept.append(i)
    if not out:
        longest = max(tr.duration_s for tr in trajs)
        raise DataError(f"no tracking segment is long enough for the {highpass_rad_s:g} rad/s high-pass (longest "
                        f"{longest:.1f} s; {2 * EDGE_TIME_CONSTANTS / highpass_rad_s:.0f} s of it are dropped "
                        "at the ends): collect longer, or --consistent-data off")
    return out, kept
