"""Autopilot-path datasets: flight data -> commanded-input trajectories (:mod:`ddpi_mav.quad.commanded`).

:func:`commanded_pieces` cuts a :class:`~ddpi_mav.quad.dataset.FlightData` into segments with the
measured attitude and body rates and the applied attitude set-points; :func:`estimate_delay` finds
the inner loop's dead time; :func:`commanded_trajectories` builds the 18-value augmented states and
the commanded inputs once the thrust gain is known.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ddpi_mav.errors import ConfigError, DataError
from ddpi_mav.learn.moments import Trajectory
from ddpi_mav.quad import commanded, consistency, dataset, instruments, loops

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class CommandedPiece:
    """One segment of autopilot-path position data (:mod:`ddpi_mav.quad.commanded`) before the gain is known.

    ``thrust`` (N,) is the applied thrust at each sample, ``euler`` / ``omega`` the measured attitude
    (rad) and body rates (rad/s), ``a_d`` the reference acceleration (NED, m/s^2); ``setpoints`` the
    applied attitude set-points (:class:`Inputs` with ``q_wxyz``); ``exploration`` (N, 3) the logged
    exploration held at the samples (NED, m/s^2; None when the log has none).
    """

    piece: dataset.PositionPiece
    a_d: FloatArray
    thrust: FloatArray
    euler: FloatArray
    omega: FloatArray
    setpoints: dataset.Inputs
    exploration: FloatArray | None = None
    exploration_omega_rad_s: FloatArray | None = None  # its frequencies (rad/s, (3, count)) from the metadata, if any


def commanded_pieces(data: dataset.FlightData, smooth_hz: float = 0.0, kinematic_hz: float = 0.0) -> list[CommandedPiece]:
    """Autopilot-path segments (velocity made consistent with the position at ``kinematic_hz``,
    :func:`kinematic_velocity`); DataError when the log holds no attitude set-points (a torque log)."""
    sp = data.thrust
    if sp.q_wxyz is None or data.torque is not None:
        raise DataError(f"{data.source}: no attitude set-points (flown with --inner {data.inner or 'torque'}); "
                        "the commanded-input position loop needs an --inner autopilot log")
    out = []
    for t, p, v, euler, omega, tb, p_d, v_d in dataset.position_segments(data, smooth_hz, kinematic_hz):
        j = np.clip(np.searchsorted(sp.t_s, t, side="right") - 1, 0, len(sp) - 1)
        a_d = dataset.on_grid(data.t_ref_s, np.nan_to_num(data.ref_a_ned_m_s2), t)
        piece = dataset.PositionPiece(t, loops.position_state(p, v), loops.position_state(p_d, v_d), tb)
        ex = data.exploration
        explore = None if ex is None else instruments.held(ex.t_s, ex.values, t)
        out.append(CommandedPiece(piece, a_d, sp.values[j, 0], euler, omega, sp, explore, _omega(data)))
    return out


def _omega(data: dataset.FlightData) -> FloatArray | None:
    """The position exploration's frequencies (rad/s, (3, count) NED) from the log's metadata, None when absent."""
    pos = (data.behaviour.get("exploration") or {}).get("position") or {}
    try:
        w = np.asarray(pos.get("omega_rad_s") or [], float)
    except (TypeError, ValueError):
        return None
    return w if w.ndim == 2 and w.shape[0] >= 2 and w.size and np.all(np.isfinite(w)) else None


def _commanded_inputs(c: CommandedPiece, k: float, delay_s: float, values: FloatArray | None = None) -> FloatArray:
    """Commanded acceleration held over each interval, the set-points acting ``delay_s`` after they took effect."""
    sp = c.setpoints
    values = commanded.commanded_accel(sp.values[:, 0], sp.q_wxyz, k) if values is None else values
    return loops.hold_means(c.piece.t_s, sp.t_s + delay_s, values)


def estimate_delay(pieces: list[CommandedPiece], gain: loops.ThrustGain) -> tuple[float, dict[str, float]]:
    """The attitude loop's dead time (s): the shift of the commanded input that best explains the realised
    horizontal acceleration (:func:`ddpi_mav.quad.commanded.delay_fit_residual`, summed over axes and pieces)."""
    k = gain.accel_per_thrust_m_s2
    inner = [commanded.inner_state(c.thrust, c.euler, c.omega, k) for c in pieces]
    values = [commanded.commanded_accel(c.setpoints.values[:, 0], c.setpoints.q_wxyz, k) for c in pieces]
    scores = []
    for tau in commanded.DELAY_CANDIDATES_S:
        total = 0.0
        for c, x, val in zip(pieces, inner, values):
            u = _commanded_inputs(c, k, float(tau), val)
            total += sum(commanded.delay_fit_residual(c.piece.t_s, x[:, 2 * ax], u[:, ax]) ** 2 for ax in commanded.HORIZONTAL)
        scores.append(total)
    best = int(np.argmin(scores))
    return float(commanded.DELAY_CANDIDATES_S[best]), {"residual_at_best": float(np.sqrt(scores[best])),
                                                       "residual_at_zero": float(np.sqrt(scores[0]))}


def inner_models(pieces: list[CommandedPiece], gain: loops.ThrustGain) -> list[commanded.InnerModel]:
    """Per horizontal axis the inner loop the stability check uses (:func:`ddpi_mav.quad.commanded.fit_axis_models`:
    ARX of :data:`~ddpi_mav.quad.commanded.STABILITY_ORDER`, shared by the axes when they agree), from the unshifted
    input."""
    k = gain.accel_per_thrust_m_s2
    inner = [commanded.inner_state(c.thrust, c.euler, c.omega, k) for c in pieces]
    inputs = [_commanded_inputs(c, k, 0.0) for c in pieces]
    h = float(np.median(np.concatenate([np.diff(c.piece.t_s) for c in pieces])))
    return commanded.fit_axis_models([[(x[:, 2 * ax], u[:, ax]) for x, u in zip(inner, inputs)] for ax in commanded.HORIZONTAL], h)


def commanded_trajectories(pieces: list[CommandedPiece], gain: loops.ThrustGain, delay_s: float = 0.0) -> list[Trajectory]:
    """``X`` (18, :func:`ddpi_mav.quad.commanded.augmented`), ``u`` = commanded horizontal (acting ``delay_s``
    after the set-point took effect: the inner loop's dead time), realised vertical."""
    out = []
    k = gain.accel_per_thrust_m_s2
    for c in pieces:
        p = c.piece
        inner = commanded.inner_state(c.thrust, c.euler, c.omega, k)
        X = commanded.augmented(p.x_p, p.x_pd, c.a_d, inner)
        u = _commanded_inputs(c, k, delay_s)
        u[:, 2] = loops.realised_accel(p.thrust_axis, k)[:, 2]
        out.append(Trajectory(p.t_s, X, u))
    return out


def wants_consistent(pieces: list[CommandedPiece], gain: loops.ThrustGain, mode: str,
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


def consistent(trajs: list[Trajectory], gain: loops.ThrustGain, observer_rad_s: float,
               highpass_rad_s: float) -> tuple[list[Trajectory], list[int]]:
    """The trajectories with the errors made consistent with the realised acceleration (the vertical's: its input)
    (:func:`ddpi_mav.quad.consistency.consistent_errors` at ``observer_rad_s``), then their states and inputs
    high-passed at ``highpass_rad_s`` (zero phase; edge transients dropped); 0 switches either off. Segments too short
    to keep samples clear of the edges are left out: returns the others and their indices in ``trajs``; DataError when
    none is long enough."""
    out, kept = [], []
    for i, tr in enumerate(trajs):
        keep = np.flatnonzero(consistency.edge_trim(tr.t, highpass_rad_s))
        if len(keep) < 3:
            continue
        X = np.array(tr.X)
        for ax in commanded.HORIZONTAL:
            e, r = 2 * ax, 12 + 2 * ax
            X[:, e], X[:, e + 1] = consistency.consistent_errors(tr.t, X[:, e], X[:, e + 1], X[:, 6 + e], X[:, r], X[:, r + 1],
                                                               gain.drag_1_s[0], gain.offset_m_s2[ax], observer_rad_s)
        u = np.array(tr.u_hold)
        a_z = np.concatenate([u[:, 2], u[-1:, 2]])  # the vertical's realised input, held: its acceleration
        X[:, 4], X[:, 5] = consistency.consistent_errors(tr.t, X[:, 4], X[:, 5], a_z, X[:, 16], X[:, 17], gain.drag_1_s[1], 0.0,
                                                       observer_rad_s)
        if highpass_rad_s > 0:  # the horizontal axes (the vertical one keeps its realised input and constant)
            X[:, HORIZONTAL_COLUMNS] = consistency.highpass_zero_phase(tr.t, X[:, HORIZONTAL_COLUMNS], highpass_rad_s)
            u[:, :2] = consistency.highpass_zero_phase(tr.t[:-1], u[:, :2], highpass_rad_s)
        out.append(Trajectory(tr.t[keep], X[keep], u[keep[0]:keep[-1]]))
        kept.append(i)
    if not out:
        longest = max(tr.duration_s for tr in trajs)
        raise DataError(f"no tracking segment is long enough for the {highpass_rad_s:g} rad/s high-pass (longest "
                        f"{longest:.1f} s; {2 * consistency.EDGE_TIME_CONSTANTS / highpass_rad_s:.0f} s of it are dropped "
                        "at the ends): collect longer, or --consistent-data off")
    return out, kept


def inner_lag(pieces: list[CommandedPiece], gain: loops.ThrustGain) -> tuple[float, float, float]:
    """The inner loop's lag (s): the shift of the commanded horizontal acceleration that the realised one
    matches best, with the relative RMS mismatch at that shift and without it
    (:func:`ddpi_mav.quad.commanded.inner_mismatch`; candidates 0-300 ms, 8 ms apart)."""
    k = gain.accel_per_thrust_m_s2
    inner = [np.concatenate([np.zeros((len(c.thrust), 6)), commanded.inner_state(c.thrust, c.euler, c.omega, k)], axis=1)
             for c in pieces]  # the inner states at their place in X (columns 6-11)
    values = [commanded.commanded_accel(c.setpoints.values[:, 0], c.setpoints.q_wxyz, k) for c in pieces]
    shifts = commanded.LAG_CANDIDATES_S
    scores = [commanded.inner_mismatch([(x, _commanded_inputs(c, k, float(s), v)) for c, x, v in zip(pieces, inner, values)])
              for s in shifts]
    best = int(np.argmin(scores))
    return float(shifts[best]), float(scores[best]), float(scores[0])


def instrumented(trajs: list[Trajectory], pieces: list[CommandedPiece], settings: loops.LoopSettings, delay_s: float,
                 say) -> tuple[list[Trajectory], dict]:
    """The trajectories with exogenous instrument proxies (:mod:`ddpi_mav.quad.instruments`) when the
    estimator is ``"iv"``, ``settings.instruments == "exogenous"`` and every piece has its exploration logged;
    else unchanged (lagged-window instruments). Returns them and a summary of the first stage."""
    if settings.instruments not in ("exogenous", "lagged"):
        raise ConfigError(f"instruments must be 'exogenous' or 'lagged', got {settings.instruments!r}")
    if settings.estimator != "iv" or settings.instruments != "exogenous":
        return trajs, {"kind": "none" if settings.estimator != "iv" else "lagged"}
    if any(c.exploration is None for c in pieces):
        say("position loop: the log holds no exploration signal: lagged-window instruments")
        return trajs, {"kind": "lagged", "reason": "no exploration logged"}
    highpass = settings.highpass_rad_s if settings.consistent_data == "on" else 0.0
    bank = [instruments.highpassed_regressors(c.piece.t_s, c.exploration, delay_s, highpass, t.t) for t, c in zip(trajs, pieces)]
    out, r2 = instruments.with_proxies(trajs, bank, list(range(12)))
    names = [commanded.STATE_NAMES[j] for j in range(12)] + ["u_n", "u_e", "u_d"]
    shown = {n: float(v) for n, v in zip(names, r2) if n[-1] != "d" and not n.startswith(("e_pd", "e_vd", "a_d", "adot_d"))}
    say("position loop: exogenous instruments (proxies from the logged exploration); share of each signal they "
        "explain: " + ", ".join(f"{n} {v:.2f}" for n, v in shown.items()))
    return out, {"kind": "exogenous", "explained": shown, "regressors": int(bank[0].shape[1])}
