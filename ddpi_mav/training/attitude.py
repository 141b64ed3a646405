"""The attitude law from the torque-mode logs (``--inner torque``): realised torques, all axes or per axis."""

from __future__ import annotations

from dataclasses import replace

from ddpi_mav.dataset.flight_data import FlightData, initial_gains, log_refs
from ddpi_mav.dataset.trajectories import attitude_trajectories
from ddpi_mav.errors import DdpiError
from ddpi_mav.learn.laws import ControlLaw
from ddpi_mav.quad.loop_settings import LoopSettings
from ddpi_mav.training.checks import check_enough
from ddpi_mav.training.combine import combine_axes
from ddpi_mav.training.realised_fit import fit_loop


def fit_attitude(data: list[FlightData], settings: LoopSettings, say) -> ControlLaw:
    """The attitude law from the torque-mode logs (all three axes at once, or per axis)."""
    torque_logs = [d for d in data if d.torque is not None]
    if not torque_logs:
        raise DdpiError("no torque data: every log was flown with the autopilot's attitude controller "
                        "(--inner autopilot); collect with --inner torque to learn the attitude loop")
    settings = settings.resolved(commanded=False)
    trajs = [t for d in torque_logs for t in attitude_trajectories(d, settings.smooth_hz)]
    check_enough("attitude", [t.t for t in trajs])
    gains = initial_gains("attitude", torque_logs)
    if not settings.per_axis:
        law = fit_loop("attitude", trajs, settings, gains, tuple(range(12)), (0, 1, 2), say, "attitude")
        return replace(law, logs=tuple(log_refs(torque_logs)))
    parts = [fit_loop("attitude", trajs, settings, gains, (2 * a, 2 * a + 1, 6 + 2 * a, 7 + 2 * a), (a,), say,
                      f"attitude/{('roll', 'pitch', 'yaw')[a]}") for a in range(3)]
    return replace(combine_axes(parts), logs=tuple(log_refs(torque_logs)))
