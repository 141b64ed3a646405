"""Flight data -> the trajectories a loop learns from: segments, reference, realised inputs (pure).

:func:`position_pieces` and :func:`position_trajectories` give the position loop's data (the thrust gain
is estimated between the two, :func:`ddpi_mav.quad.realised_input.estimate_thrust_gain`),
:func:`attitude_trajectories` the attitude loop's; :func:`position_segments` is the common cut the
autopilot path builds on. Measured states may be low-passed with zero phase (``smooth_hz``) and the
velocity made consistent with the position (:func:`kinematic_velocity`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicHermiteSpline

from ddpi_mav import frames
from ddpi_mav.dataset.applied_inputs import Inputs
from ddpi_mav.dataset.flight_data import FlightData
from ddpi_mav.dataset.segments import GAP_FACTOR
from ddpi_mav.errors import DataError, LogFormatError
from ddpi_mav.learn.trajectory import Trajectory
from ddpi_mav.learn.smoothing import lowpass_zero_phase
from ddpi_mav.quad import loops
from ddpi_mav.quad.realised_input import ThrustGain, hold_means, realised_accel, thrust_axis_means

FloatArray = NDArray[np.float64]
#: smoothing (``smooth_hz``) filters this many cutoff periods of telemetry beyond each segment end
EDGE_PERIODS = 2.0


@dataclass(frozen=True)
class PositionPiece:
    """One segment of position-loop data before the thrust gain is known (see :func:`position_pieces`)."""

    t_s: FloatArray
    x_p: FloatArray  # (N, 6)
    x_pd: FloatArray  # (N, 6)
    thrust_axis: FloatArray  # (N-1, 3) mean of thrust * body z over each interval

    def v_ned_m_s(self) -> FloatArray:
        return self.x_p[:, 1::2]


def _window(t: FloatArray, a: float, b: float) -> NDArray[np.bool_]:
    return (t >= a - 1e-9) & (t <= b + 1e-9)


def _hermite(t_knots: FloatArray, y: FloatArray, dy: FloatArray, t: FloatArray) -> FloatArray:
    return CubicHermiteSpline(t_knots, y, dy, axis=0)(t)


def _reference_at(data: FlightData, t: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Reference position and velocity at times ``t`` (cubic Hermite through the logged p, v, a)."""
    k = _window(data.t_ref_s, t[0] - 0.5, t[-1] + 0.5)
    tk = data.t_ref_s[k]
    p, v, a = data.ref_p_ned_m[k], data.ref_v_ned_m_s[k], data.ref_a_ned_m_s2[k]
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(v))):
        raise LogFormatError(f"{data.source}: /ddpi/reference lacks p_ned_m / v_ned_m_s in the tracking phase")
    if not np.all(np.isfinite(a)):
        return np.stack([np.interp(t, tk, p[:, j]) for j in range(3)], -1), np.stack([np.interp(t, tk, v[:, j]) for j in range(3)], -1)
    return _hermite(tk, p, v, t), _hermite(tk, v, a, t)


def on_grid(t_src: FloatArray, values: FloatArray, t: FloatArray) -> FloatArray:
    if t_src.shape == t.shape and np.array_equal(t_src, t):
        return values
    return np.stack([np.interp(t, t_src, values[:, j]) for j in range(values.shape[1])], -1)


def _segment_masks(data: FlightData, t: FloatArray, inputs: Inputs) -> list[NDArray[np.bool_]]:
    """Sample masks of ``t`` per segment, from the first applied input on (at least 3 samples)."""
    masks = [_window(t, max(a, float(inputs.t_s[0])), b) for a, b in data.segments]
    return [k for k in masks if k.sum() >= 3]


def kinematic_velocity(t: FloatArray, p: FloatArray, v: FloatArray, cutoff_hz: float) -> FloatArray:
    """Velocity made consistent with the position: ``v + d/dt LP(p - p0 - int v)`` (NED, m/s).

    An estimator's position and velocity need not integrate to each other (PX4 EKF2 on SIH: the
    position drifts 0.8-1.3 m (1 sigma) from the integrated velocity over 60 s, 25-40 % of the
    position change over 0.1 s), while the position loop's data must obey ``p' = v``. The slow part
    of the mismatch (zero-phase low-pass at ``cutoff_hz``) is moved into the velocity; its fast part
    (noise) is left out. ``cutoff_hz <= 0``: ``v`` unchanged.
    """
    if cutoff_hz <= 0 or len(t) < 3:
        return v
    h = np.diff(t)[:, None]
    drift = p - p[0] - np.concatenate([np.zeros((1, p.shape[1])), np.cumsum(0.5 * (v[1:] + v[:-1]) * h, axis=0)])
    return v + np.gradient(lowpass_zero_phase(t, drift, cutoff_hz), t, axis=0)


def position_segments(data: FlightData, smooth_hz: float, kinematic_hz: float = 0.0):
    """Per segment on the position grid: t, p, v, euler, body rates, <thrust b3> per interval, p_d, v_d."""
    euler_all = on_grid(data.t_att_s, np.unwrap(data.euler_rad, axis=0), data.t_pos_s)
    omega_all = on_grid(data.t_att_s, data.omega_frd_rad_s, data.t_pos_s)
    for k in _segment_masks(data, data.t_pos_s, data.thrust):
        span, keep = _smoothed_span(data.t_pos_s, k, smooth_hz)
        t = data.t_pos_s[span]
        p, v, euler, omega = (lowpass_zero_phase(t, a[span], smooth_hz) for a in (data.p_ned_m, data.v_ned_m_s, euler_all, omega_all))
        v = kinematic_velocity(t, p, v, kinematic_hz)
        b3 = frames.rotation_from_euler(euler[:, 0], euler[:, 1], euler[:, 2])[:, :, 2]
        tb = thrust_axis_means(t, b3, data.thrust.t_s, data.thrust.values[:, 0])
        i = np.flatnonzero(keep)
        t, tb = t[keep], tb[i[0]:i[-1]]
        p_d, v_d = _reference_at(data, t)
        yield t, p[keep], v[keep], euler[keep], omega[keep], tb, p_d, v_d


def position_pieces(data: FlightData, smooth_hz: float = 0.0) -> list[PositionPiece]:
    """Position-loop segments: states, reference and the mean thrust along the measured body z axis.

    ``smooth_hz`` > 0 low-passes the measured position, velocity and attitude of each segment
    (zero phase, :func:`_smoothed_span`) before the realised input is built on them.
    """
    return [PositionPiece(t, loops.position_state(p, v), loops.position_state(p_d, v_d), tb)
            for t, p, v, _, _, tb, p_d, v_d in position_segments(data, smooth_hz)]


def _smoothed_span(t_all: FloatArray, k: NDArray[np.bool_], smooth_hz: float) -> tuple[slice, NDArray[np.bool_]]:
    """Samples to filter for the segment ``k`` (a run of ``t_all``) and, among them, the ones to train on.

    The filter runs over the segment extended by ``EDGE_PERIODS`` cutoff periods of the
    surrounding telemetry (never across a gap), so its edge transients fall outside the
    segment; where the log offers no such margin the segment loses its ends instead.
    ``smooth_hz`` <= 0: the segment itself, all kept.
    """
    idx = np.flatnonzero(k)
    i0, i1 = int(idx[0]), int(idx[-1])
    if smooth_hz <= 0:
        return slice(i0, i1 + 1), np.ones(i1 - i0 + 1, bool)
    margin = EDGE_PERIODS / smooth_hz
    dt = np.diff(t_all)
    ok = dt <= GAP_FACTOR * float(np.median(dt))  # ok[j]: no gap between samples j and j+1
    lo = i0
    while lo > 0 and ok[lo - 1] and t_all[i0] - t_all[lo - 1] <= margin:
        lo -= 1
    hi = i1
    while hi < len(t_all) - 1 and ok[hi] and t_all[hi + 1] - t_all[i1] <= margin:
        hi += 1
    t = t_all[lo:hi + 1]
    lo_t, hi_t = max(t[0] + margin, t_all[i0]), min(t[-1] - margin, t_all[i1])
    return slice(lo, hi + 1), (t >= lo_t - 1e-9) & (t <= hi_t + 1e-9)


def position_trajectories(pieces: list[PositionPiece], gain: ThrustGain) -> list[Trajectory]:
    """Position-loop trajectories ``X = [x_p - x_pd, x_pd]``, ``u`` = realised ``u_p`` (m/s^2)."""
    return [Trajectory(p.t_s, loops.augmented(p.x_p, p.x_pd), realised_accel(p.thrust_axis, gain.accel_per_thrust_m_s2))
            for p in pieces]


def attitude_trajectories(data: FlightData, smooth_hz: float = 0.0) -> list[Trajectory]:
    """Attitude-loop trajectories ``X = [x_a - x_ad, x_ad]`` (angle errors wrapped), ``u`` = applied torques.

    ``smooth_hz`` > 0 low-passes the measured angles and body rates of each segment (zero phase,
    :func:`_smoothed_span`); the applied torques are known exactly and are not filtered.

    DataError when the log has no torque inputs (flown with the autopilot's attitude controller).
    """
    if data.torque is None:
        raise DataError(f"{data.source}: no torque inputs (flown with --inner {data.inner or 'autopilot'}: the "
                        "autopilot's attitude controller acted, not ours); the attitude loop needs an --inner torque log")
    out = []
    ref_euler = np.unwrap(data.ref_euler_rad, axis=0)
    euler_all = np.unwrap(data.euler_rad, axis=0)
    for k in _segment_masks(data, data.t_att_s, data.torque):
        t = data.t_att_s[k]
        kr = _window(data.t_ref_s, t[0] - 0.5, t[-1] + 0.5)
        if not np.all(np.isfinite(ref_euler[kr])) or not np.all(np.isfinite(data.ref_euler_rate_rad_s[kr])):
            raise LogFormatError(f"{data.source}: /ddpi/reference lacks euler_d_rad / euler_rate_d_rad_s")
        span, keep = _smoothed_span(data.t_att_s, k, smooth_hz)
        ts = data.t_att_s[span]
        euler, omega = (lowpass_zero_phase(ts, a[span], smooth_hz) for a in (euler_all, data.omega_frd_rad_s))
        x = loops.attitude_state_from_body_rates(euler, omega)[keep]
        t = ts[keep]
        e_d, r_d = on_grid(data.t_ref_s[kr], ref_euler[kr], t), on_grid(data.t_ref_s[kr], data.ref_euler_rate_rad_s[kr], t)
        x_d = loops.attitude_state(frames.wrap_pi(e_d), r_d)
        u = hold_means(ts, data.torque.t_s, data.torque.values)
        i = np.flatnonzero(keep)
        u = u[i[0]:i[-1]]
        out.append(Trajectory(t, loops.augmented(x, x_d, loops.ANGLE_INDICES), u))
    return out
