"""The position law learned through the autopilot's attitude loop: the one entry point of this subpackage.

:func:`fit_position_commanded` takes autopilot-path logs (attitude set-points, ``--inner autopilot``) and
does, in order: the commanded pieces (:mod:`~ddpi_mav.training.autopilot_loop.pieces`) and the thrust gain;
the inner loop's lag (:mod:`~ddpi_mav.training.autopilot_loop.inner_model`), which decides the formulation:
a fast inner loop leaves the law to the caller's realised-input fit; else the consistent-data choice
(:mod:`~ddpi_mav.training.autopilot_loop.consistency`), the dead time, the commanded trajectories with
exogenous instruments (:mod:`~ddpi_mav.training.autopilot_loop.instruments`), policy iteration per axis
(:mod:`~ddpi_mav.training.autopilot_loop.fit`), the stability check on the inner loop identified from
the data (:mod:`~ddpi_mav.training.autopilot_loop.stability`) and its margins, the bandwidth lowered while
they are short (:mod:`~ddpi_mav.training.autopilot_loop.bandwidth`). Progress goes to ``say``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ddpi_mav.dataset.flight_data import FlightData, initial_gains
from ddpi_mav.learn.laws import ControlLaw
from ddpi_mav.quad.loop_settings import LoopSettings
from ddpi_mav.quad.realised_input import ThrustGain, estimate_thrust_gain
from ddpi_mav.training.autopilot_loop import bandwidth, consistency, inner_model, instruments, pieces
from ddpi_mav.training.autopilot_loop.fit import fit_commanded, pool_reason
from ddpi_mav.training.autopilot_loop.stability import check_stability
from ddpi_mav.training.checks import check_enough
from ddpi_mav.training.reports import say_thrust_gain


@dataclass(frozen=True)
class AutopilotFit:
    """What the autopilot path gives the position loop: the law (None when the inner loop lags at most
    :data:`~ddpi_mav.training.autopilot_loop.inner_model.INNER_LAG_LIMIT_S`: the caller then learns from the
    realised input with this ``gain``), the thrust gain and the inner loop's lag (s)."""

    law: ControlLaw | None
    gain: ThrustGain
    lag_s: float


def fit_position_commanded(data: list[FlightData], settings: LoopSettings, say) -> AutopilotFit:
    """The commanded-formulation position law from autopilot-path logs, or None in it when the inner loop is fast.

    Raises DdpiError (DataError, InsufficientExcitationError, ...) with a one-line reason the data give.
    """
    cpieces = [c for d in data for c in pieces.commanded_pieces(d, settings.smooth_hz, settings.kinematic_hz)]
    check_enough("position", [c.piece.t_s for c in cpieces])
    gain = estimate_thrust_gain([(c.piece.t_s, c.piece.v_ned_m_s(), c.piece.thrust_axis) for c in cpieces])
    lag, at_lag, at_zero = inner_model.inner_lag(cpieces, gain)
    commanded = lag > inner_model.INNER_LAG_LIMIT_S or settings.position_input == "commanded"
    say(f"position loop: the realised acceleration follows the commanded one {lag * 1000:.0f} ms late (relative RMS "
        f"mismatch {at_lag:.3f} at that lag, {at_zero:.3f} without): "
        + ("the attitude loop is part of the plant, learning from the commanded input" if commanded else
           f"at most {inner_model.INNER_LAG_LIMIT_S * 1000:.0f} ms, learning from the realised input (double integrator)"))
    if not commanded:
        return AutopilotFit(None, gain, lag)
    settings, cpieces, gain = _consistency(data, settings, cpieces, gain, say)
    say_thrust_gain(gain, say)
    law = _commanded_law(cpieces, gain, settings, initial_gains("position", data), say)
    return AutopilotFit(law, gain, lag)


def _consistency(data, settings: LoopSettings, cpieces, gain, say):
    """Settings, pieces and gain with the consistent-data choice made (:func:`consistency.wants_consistent`); when
    on, the pieces are rebuilt without the velocity correction (the observer takes its place) and the gain refitted."""
    use, why = consistency.wants_consistent(cpieces, gain, settings.consistent_data, settings.highpass_rad_s)
    say(f"position loop: {why}")
    if not use:
        return dataclasses.replace(settings, consistent_data="off"), cpieces, gain
    settings = dataclasses.replace(settings, consistent_data="on", kinematic_hz=0.0)
    cpieces = [c for d in data for c in pieces.commanded_pieces(d, settings.smooth_hz, 0.0)]
    gain = estimate_thrust_gain([(c.piece.t_s, c.piece.v_ned_m_s(), c.piece.thrust_axis) for c in cpieces])
    return settings, cpieces, gain


def _commanded_law(cpieces: list[pieces.CommandedPiece], gain: ThrustGain, settings: LoopSettings, gains, say) -> ControlLaw:
    """Dead time, trajectories (consistent, instrumented), inner models, the per-axis fit and the stability check."""
    delay, fit = inner_model.estimate_delay(cpieces, gain)
    say(f"position loop: inner-loop dead time {delay * 1000:.0f} ms (ARX residual "
        f"{fit['residual_at_best']:.4f}, {fit['residual_at_zero']:.4f} without the shift); commanded input "
        + ("shifted by it" if settings.shift_dead_time else "not shifted (the law then accounts for it)"))
    settings = settings.resolved(commanded=True)
    shift = delay if settings.shift_dead_time else 0.0  # unshifted: the inner-state model absorbs the dead time
    trajs = pieces.commanded_trajectories(cpieces, gain, shift)
    used = cpieces  # the stability check's inner model takes every segment, the law those the filter keeps
    if settings.consistent_data == "on":
        trajs, kept = consistency.consistent(trajs, gain, settings.observer_rad_s, settings.highpass_rad_s)
        if len(kept) < len(cpieces):
            say(f"position loop: {len(cpieces) - len(kept)} of {len(cpieces)} tracking segments too short for the "
                f"high-pass's edges, left out")
        used = [cpieces[i] for i in kept]
        say(f"position loop: horizontal errors consistent with the realised acceleration above {settings.observer_rad_s:g} "
            f"rad/s, states and inputs high-passed at {settings.highpass_rad_s:g} rad/s"
            + (" (no constant input on north and east: the high-pass removes constants)" if settings.highpass_rad_s > 0 else ""))
    trajs, first_stage = instruments.instrumented(trajs, used, settings, delay, say)
    models = inner_model.inner_models(cpieces, gain)
    apart = pool_reason(settings, models[0] is models[1])
    say("position loop: north and east " + (f"learned apart: {apart}" if apart else
        "learned as one law from both axes' data (their inner loops alike, costs equal, data high-passed)"))
    h = float(np.median(np.concatenate([np.diff(t.t) for t in trajs])))
    law, radii, margin = bandwidth.fit_with_margins(
        lambda s: fit_commanded(trajs, s, gains, say, pooled=apart is None),
        lambda law: check_stability(law, models, h, gain.drag_1_s[0], say), settings, models, h, gain.drag_1_s[0], say)
    law = dataclasses.replace(law, diagnostics={**law.diagnostics, "instruments": first_stage, "closed_loop_radius": radii,
                                                 "margins": margin, "horizontal_pooled": apart is None})
    law = dataclasses.replace(law, diagnostics={**law.diagnostics, "dead_time_s": delay, "dead_time_fit": fit})
    return law
