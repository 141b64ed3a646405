"""Autopilot-path data: flight data -> commanded-input trajectories (:mod:`ddpi_mav.quad.commanded_state`).

:func:`commanded_pieces` cuts a :class:`~ddpi_mav.dataset.flight_data.FlightData` into segments with the
measured attitude and body rates and the applied attitude set-points; :func:`commanded_trajectories`
builds the 18-value augmented states and the commanded inputs once the thrust gain is known
(:func:`commanded_inputs`: the commanded acceleration held over each interval).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ddpi_mav.dataset import trajectories
from ddpi_mav.dataset.applied_inputs import Inputs, held
from ddpi_mav.dataset.flight_data import FlightData
from ddpi_mav.errors import DataError
from ddpi_mav.learn.trajectory import Trajectory
from ddpi_mav.quad import commanded_state, loops
from ddpi_mav.quad.realised_input import ThrustGain, hold_means, realised_accel

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class CommandedPiece:
    """One segment of autopilot-path position data (:mod:`ddpi_mav.quad.commanded_state`) before the gain is known.

    ``thrust`` (N,) is the applied thrust at each sample, ``euler`` / ``omega`` the measured attitude
    (rad) and body rates (rad/s), ``a_d`` the reference acceleration (NED, m/s^2); ``setpoints`` the
    applied attitude set-points (:class:`Inputs` with ``q_wxyz``); ``exploration`` (N, 3) the logged
    exploration held at the samples (NED, m/s^2; None when the log has none).
    """

    piece: trajectories.PositionPiece
    a_d: FloatArray
    thrust: FloatArray
    euler: FloatArray
    omega: FloatArray
    setpoints: Inputs
    exploration: FloatArray | None = None
    exploration_omega_rad_s: FloatArray | None = None  # its frequencies (rad/s, (3, count)) from the metadata, if any


def commanded_pieces(data: FlightData, smooth_hz: float = 0.0, kinematic_hz: float = 0.0) -> list[CommandedPiece]:
    """Autopilot-path segments (velocity made consistent with the position at ``kinematic_hz``,
    :func:`~ddpi_mav.dataset.trajectories.kinematic_velocity`); DataError when the log holds no attitude set-points (a torque log)."""
    sp = data.thrust
    if sp.q_wxyz is None or data.torque is not None:
        raise DataError(f"{data.source}: no attitude set-points (flown with --inner {data.inner or 'torque'}); "
                        "the commanded-input position loop needs an --inner autopilot log")
    out = []
    for t, p, v, euler, omega, tb, p_d, v_d in trajectories.position_segments(data, smooth_hz, kinematic_hz):
        j = np.clip(np.searchsorted(sp.t_s, t, side="right") - 1, 0, len(sp) - 1)
        a_d = trajectories.on_grid(data.t_ref_s, np.nan_to_num(data.ref_a_ned_m_s2), t)
        piece = trajectories.PositionPiece(t, loops.position_state(p, v), loops.position_state(p_d, v_d), tb)
        ex = data.exploration
        explore = None if ex is None else held(ex.t_s, ex.values, t)
        out.append(CommandedPiece(piece, a_d, sp.values[j, 0], euler, omega, sp, explore, _omega(data)))
    return out


def _omega(data: FlightData) -> FloatArray | None:
    """The position exploration's frequencies (rad/s, (3, count) NED) from the log's metadata, None when absent."""
    pos = (data.behaviour.get("exploration") or {}).get("position") or {}
    try:
        w = np.asarray(pos.get("omega_rad_s") or [], float)
    except (TypeError, ValueError):
        return None
    return w if w.ndim == 2 and w.shape[0] >= 2 and w.size and np.all(np.isfinite(w)) else None


def commanded_inputs(c: CommandedPiece, k: float, delay_s: float, values: FloatArray | None = None) -> FloatArray:
    """Commanded acceleration held over each interval, the set-points acting ``delay_s`` after they took effect."""
    sp = c.setpoints
    values = commanded_state.commanded_accel(sp.values[:, 0], sp.q_wxyz, k) if values is None else values
    return hold_means(c.piece.t_s, sp.t_s + delay_s, values)


def commanded_trajectories(pieces: list[CommandedPiece], gain: ThrustGain, delay_s: float = 0.0) -> list[Trajectory]:
    """``X`` (18, :func:`ddpi_mav.quad.commanded_state.augmented`), ``u`` = commanded horizontal (acting ``delay_s``
    after the set-point took effect: the inner loop's dead time), realised vertical."""
    out = []
    k = gain.accel_per_thrust_m_s2
    for c in pieces:
        p = c.piece
        inner = commanded_state.inner_state(c.thrust, c.euler, c.omega, k)
        X = commanded_state.augmented(p.x_p, p.x_pd, c.a_d, inner)
        u = commanded_inputs(c, k, delay_s)
        u[:, 2] = realised_accel(p.thrust_axis, k)[:, 2]
        out.append(Trajectory(p.t_s, X, u))
    return out
