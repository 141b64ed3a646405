"""Exogenous instruments for the position loop: noise-free proxies of the state and input (pure).

The estimates a real autopilot logs (EKF2) carry errors that are slowly varying (attitude errors of
1-2 deg, velocity errors correlated over seconds) and fed back by the behaviour policy, so a lagged
window of the same estimates is no instrument (it correlates with the errors). Two signals in the
log are exact and independent of the estimate errors: the exploration added to the input
(``/ddpi/excitation``) and the reference. Only the exploration is used: the estimate errors follow
the manoeuvre (EKF2's tilt error is driven by the acceleration along the reference), so the reference
correlates with them (measured on the PX4 logs: reference-driven instruments give different
inner-loop gains on north and east). The first stage regresses the measured error and inner states
and the input on a bank of causal linear filters of the exploration (first- and second-order
low-passes, time constants :data:`TAUS_S`, also of the exploration delayed by the inner loop's dead
time; high-passed like the data when the data are); the fitted values are the proxies (:class:`~ddpi_mav.learn.moments.Trajectory`
``instrument_X`` / ``instrument_u``; the exact reference is kept), whose window moments are the
instruments of two-stage least squares: consistent whatever the colour of the estimate errors, as
long as they are independent of the exploration.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ddpi_mav.dataset.applied_inputs import held
from ddpi_mav.errors import ConfigError
from ddpi_mav.learn.trajectory import Trajectory
from ddpi_mav.quad import commanded_state
from ddpi_mav.quad.loop_settings import LoopSettings
from ddpi_mav.training.autopilot_loop.consistency import highpass_zero_phase
from ddpi_mav.training.autopilot_loop.pieces import CommandedPiece

FloatArray = NDArray[np.float64]

#: time constants of the low-pass filter bank (s)
TAUS_S = (0.03, 0.08, 0.2, 0.5, 1.2, 3.0)


def lowpass_bank(t: FloatArray, signals: FloatArray, taus_s: tuple[float, ...] = TAUS_S) -> FloatArray:
    """Causal first- and second-order (two cascaded first-order) low-passes of held signals (N, s).

    Columns: the signals, then per time constant the first-order and second-order outputs
    (N, s (1 + 2 len(taus))); each filter starts at the signal's first value (exact discretisation).
    """
    h = np.diff(t)
    cols = [signals]
    for tau in taus_s:
        alpha = 1.0 - np.exp(-h / tau)
        y1 = np.empty_like(signals)
        y2 = np.empty_like(signals)
        y1[0] = y2[0] = signals[0]
        for k in range(len(h)):
            y1[k + 1] = y1[k] + alpha[k] * (signals[k] - y1[k])
            y2[k + 1] = y2[k] + alpha[k] * (y1[k] - y2[k])
        cols += [y1, y2]
    return np.hstack(cols)


def regressors(t: FloatArray, exploration: FloatArray, delay_s: float, taus_s: tuple[float, ...] = TAUS_S) -> FloatArray:
    """First-stage regressors on one segment: a constant and the filter bank (time constants ``taus_s``) of the
    exploration (N, e) and of the exploration delayed by ``delay_s`` (held)."""
    delayed = held(t + delay_s, exploration, t) if delay_s > 0 else exploration
    signals = np.hstack([exploration, delayed])
    return np.hstack([np.ones((len(t), 1)), lowpass_bank(t, signals, taus_s)])


def highpassed_regressors(t: FloatArray, exploration: FloatArray, delay_s: float, highpass_rad_s: float,
                          kept: FloatArray) -> FloatArray:
    """:func:`regressors` of a whole segment (samples ``t``) high-passed like the data
    (:func:`~ddpi_mav.training.autopilot_loop.consistency.highpass_zero_phase`, the constant kept), at the samples ``kept`` (a subset of
    ``t``: those the edge trim left). Filtered alike, the first stage relates the data's band to the exploration's,
    and the slow filters of the bank (to 3 s) no longer fit the band the high-pass removed: on the profile's 60 s
    collects the share of ``e_pe`` they explain goes from 0.38-0.44 to 0.83-0.88 (docs/autopilot_loop.md section 11)."""
    bank = regressors(t, exploration, delay_s)
    if highpass_rad_s > 0:
        bank[:, 1:] = highpass_zero_phase(t, bank[:, 1:], highpass_rad_s)
    return bank[np.searchsorted(t, kept)]


def with_proxies(trajs: list[Trajectory], bank: list[FloatArray], columns: list[int]) -> tuple[list[Trajectory], FloatArray]:
    """Trajectories carrying instrument proxies: ``X[:, columns]`` and ``u`` replaced by their least-squares
    fit on the regressors ``bank`` (one (N, k) array per trajectory, one fit pooled over all); other columns
    (the exact reference) kept. Also returns, per column then per input, the fraction of the measured
    signal's spread the proxies explain (R^2)."""
    F = np.vstack([b[:-1] for b in bank])
    Y = np.vstack([np.hstack([t.X[:-1, columns], t.u_hold]) for t in trajs])
    beta = np.linalg.lstsq(F, Y, rcond=None)[0]
    fit = F @ beta
    r2 = 1.0 - np.sum((Y - fit) ** 2, axis=0) / np.maximum(np.sum((Y - Y.mean(0)) ** 2, axis=0), 1e-300)
    out = []
    nx = len(columns)
    for tr, b in zip(trajs, bank):
        Z = b @ beta
        zx = np.array(tr.X, dtype=float)
        zx[:, columns] = Z[:, :nx]
        out.append(Trajectory(tr.t, tr.X, tr.u, instrument_X=zx, instrument_u=Z[: tr.u.shape[0], nx:]))
    return out, r2


def instrumented(trajs: list[Trajectory], pieces: list[CommandedPiece], settings: LoopSettings, delay_s: float,
                 say) -> tuple[list[Trajectory], dict]:
    """The trajectories with exogenous instrument proxies (:func:`with_proxies` on :func:`highpassed_regressors`) when the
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
    bank = [highpassed_regressors(c.piece.t_s, c.exploration, delay_s, highpass, t.t) for t, c in zip(trajs, pieces)]
    out, r2 = with_proxies(trajs, bank, list(range(12)))
    names = [commanded_state.STATE_NAMES[j] for j in range(12)] + ["u_n", "u_e", "u_d"]
    shown = {n: float(v) for n, v in zip(names, r2) if n[-1] != "d" and not n.startswith(("e_pd", "e_vd", "a_d", "adot_d"))}
    say("position loop: exogenous instruments (proxies from the logged exploration); share of each signal they "
        "explain: " + ", ".join(f"{n} {v:.2f}" for n, v in shown.items()))
    return out, {"kind": "exogenous", "explained": shown, "regressors": int(bank[0].shape[1])}
