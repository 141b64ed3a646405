"""The position law from the tracking segments of every log (thrust gain, drag and offsets estimated first).

Autopilot-path logs (attitude set-points) go to the autopilot-loop learning
(:func:`ddpi_mav.training.autopilot_loop.position_law.fit_position_commanded`): the commanded-input
formulation with the inner loop's state, unless that loop is fast; torque logs, and a fast inner loop,
learn from the realised input (the double integrator, :func:`ddpi_mav.training.realised_fit.fit_loop`).
"""

from __future__ import annotations

from dataclasses import replace

from ddpi_mav.dataset.flight_data import FlightData, initial_gains, log_refs
from ddpi_mav.dataset.trajectories import position_pieces, position_trajectories
from ddpi_mav.learn.laws import ControlLaw
from ddpi_mav.quad.loop_settings import LoopSettings
from ddpi_mav.quad.realised_input import estimate_thrust_gain
from ddpi_mav.training.autopilot_loop.position_law import fit_position_commanded
from ddpi_mav.training.checks import check_enough
from ddpi_mav.training.realised_fit import fit_loop
from ddpi_mav.training.reports import say_thrust_gain


def is_autopilot_path(data: list[FlightData], settings: LoopSettings) -> bool:
    """Every log flown with the autopilot's attitude loop (attitude set-points, no torques), not forced realised."""
    return all(d.torque is None and d.thrust.q_wxyz is not None for d in data) and settings.position_input != "realised"


def fit_position(data: list[FlightData], settings: LoopSettings, say) -> ControlLaw:
    """The position law: commanded formulation on the autopilot path with a lagging inner loop, else realised."""
    law, lag = None, None
    if is_autopilot_path(data, settings):
        autopilot = fit_position_commanded(data, settings, say)
        law, gain, lag = autopilot.law, autopilot.gain, autopilot.lag_s
    if law is None:  # the realised formulation with the measured velocity (on the autopilot path: its thrust gain)
        pieces = [p for d in data for p in position_pieces(d, settings.smooth_hz)]
        if lag is None:
            check_enough("position", [p.t_s for p in pieces])
            gain = estimate_thrust_gain([(p.t_s, p.v_ned_m_s(), p.thrust_axis) for p in pieces])
        say_thrust_gain(gain, say)
        gains = initial_gains("position", data)
        law = fit_loop("position", position_trajectories(pieces, gain), settings.resolved(commanded=False), gains,
                       tuple(range(12)), (0, 1, 2), say, "position")
    diag = {**law.diagnostics, "thrust_gain": gain.describe(), "inner_lag_s": lag}
    return replace(law, hover_thrust=gain.hover_thrust, accel_per_thrust_m_s2=gain.accel_per_thrust_m_s2,
                   diagnostics=diag, logs=tuple(log_refs(data)))
