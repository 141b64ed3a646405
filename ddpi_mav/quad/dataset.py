"""Flight logs -> aligned per-loop :class:`~ddpi_mav.learn.Trajectory` segments on the vehicle clock.

Two layers: :func:`flight_data` turns a read :class:`~ddpi_mav.flightlog.FlightLog` into a
:class:`FlightData` of plain arrays (everything on the vehicle clock, the applied inputs taken
from the autopilot's set-point echoes); :func:`position_trajectories` and
:func:`attitude_trajectories` cut it into the segments a loop may learn from and build the
augmented states and realised inputs (:mod:`ddpi_mav.quad.loops`). Only the tracking phase in
OFFBOARD is used: a window never spans a telemetry gap, a mode change or two logs.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicHermiteSpline

from ddpi_mav import frames
from ddpi_mav.errors import DataError, LogFormatError
from ddpi_mav.flightlog import FlightLog
from ddpi_mav.flightlog.schema import EXCITATION_TOPIC
from ddpi_mav.learn.moments import Trajectory
from ddpi_mav.learn.smoothing import lowpass_zero_phase
from ddpi_mav.link.px4_modes import decode_custom_mode
from ddpi_mav.quad import loops

FloatArray = NDArray[np.float64]
#: MAV_TYPE of the multicopters whose loops these are (quad, hexa, octo, tri, dodeca)
MULTICOPTER_TYPES = {2: "quadrotor", 13: "hexarotor", 14: "octorotor", 15: "tricopter", 29: "dodecarotor"}
MAV_AUTOPILOT_INVALID = 8
#: a telemetry interval longer than this many median intervals splits a segment
GAP_FACTOR = 3.0
#: segments shorter than this are dropped (s)
MIN_SEGMENT_S = 1.0
TRACK_PHASE = "track"
#: echoes count as "one per applied set-point" when at least this fraction of the set-points has one
ECHO_FRACTION = 0.5
#: an echo is matched to a set-point sent at most this long before it (vehicle s)
MAX_ECHO_LATENCY_S = 0.2
#: smoothing (``smooth_hz``) filters this many cutoff periods of telemetry beyond each segment end
EDGE_PERIODS = 2.0


@dataclass(frozen=True)
class Inputs:
    """An applied (piecewise-constant) input: ``values[j]`` acts from ``t_s[j]`` on; ``source`` says how known."""

    t_s: FloatArray
    values: FloatArray
    source: str  # "echo" (the autopilot's echo of the applied set-point) or "setpoint" (send time)
    q_wxyz: FloatArray | None = None  # the attitude set-point held with each value (autopilot inner loop)

    def __len__(self) -> int:
        return int(self.t_s.shape[0])


@dataclass(frozen=True)
class FlightData:
    """What the loops need from one log, as arrays on the vehicle clock (s).

    ``segments``: (t_start, t_end) intervals in OFFBOARD and in the tracking phase. ``thrust`` and
    ``torque`` are the applied inputs (``torque`` None when the log has none: autopilot inner mode).
    """

    source: str
    digest: str
    vehicle_type: str
    t_att_s: FloatArray
    euler_rad: FloatArray
    omega_frd_rad_s: FloatArray
    t_pos_s: FloatArray
    p_ned_m: FloatArray
    v_ned_m_s: FloatArray
    thrust: Inputs
    torque: Inputs | None
    t_ref_s: FloatArray
    ref_p_ned_m: FloatArray
    ref_v_ned_m_s: FloatArray
    ref_a_ned_m_s2: FloatArray
    ref_euler_rad: FloatArray
    ref_euler_rate_rad_s: FloatArray
    segments: tuple[tuple[float, float], ...]
    inner: str | None = None
    behaviour: dict = field(default_factory=dict)
    notes: tuple[str, ...] = ()
    exploration: Inputs | None = None  # the position loop's logged exploration signal (NED, m/s^2), if any

    def describe(self) -> dict[str, Any]:
        """Summary for the laws file (``logs`` entries)."""
        return {"path": self.source, "sha256": self.digest, "vehicle_type": self.vehicle_type, "inner": self.inner,
                "segments_s": [[round(a, 6), round(b, 6)] for a, b in self.segments],
                "tracked_s": round(sum(b - a for a, b in self.segments), 3),
                "thrust_source": self.thrust.source, "torque_source": None if self.torque is None else self.torque.source,
                "notes": list(self.notes)}


# -- log -> FlightData ----------------------------------------------------------------------------------
def flight_data(log: FlightLog, allow_truncated: bool = False) -> FlightData:
    """Extract a :class:`FlightData`; LogFormatError for a truncated log, another vehicle type or missing topics."""
    name = str(log.path)
    if log.truncated and not allow_truncated:
        raise LogFormatError(f"{name}: the log is truncated ({log.dropped_bytes} bytes after the last complete "
                             "record; the recording did not finish); refusing to train on it")
    vtype = _vehicle_type(log)
    att, pos = log.topic("/vehicle/attitude"), log.topic("/vehicle/local_position")
    t_att, t_pos = _times(att, name), _times(pos, name)
    meta = log.metadata.get("ddpi", {})
    thrust, torque, notes = _applied_inputs(log)
    ref = log.topic("/ddpi/reference")
    t_ref = _times(ref, name)
    segments = _segments(log, t_att, t_ref, ref)
    return FlightData(
        source=name, digest=log.digest, vehicle_type=vtype,
        t_att_s=t_att, euler_rad=_stack(att, ("roll", "pitch", "yaw")),
        omega_frd_rad_s=_stack(att, ("rollspeed", "pitchspeed", "yawspeed")),
        t_pos_s=t_pos, p_ned_m=_stack(pos, ("x", "y", "z")), v_ned_m_s=_stack(pos, ("vx", "vy", "vz")),
        thrust=thrust, torque=torque, t_ref_s=t_ref,
        ref_p_ned_m=_vector(ref, "p_ned_m", 3), ref_v_ned_m_s=_vector(ref, "v_ned_m_s", 3),
        ref_a_ned_m_s2=_vector(ref, "a_ned_m_s2", 3), ref_euler_rad=_vector(ref, "euler_d_rad", 3),
        ref_euler_rate_rad_s=_vector(ref, "euler_rate_d_rad_s", 3), segments=segments,
        inner=_json(meta.get("inner")).get("mode"), behaviour=_json(meta.get("behaviour")), notes=tuple(notes),
        exploration=_exploration(log),
    )


def _exploration(log: FlightLog) -> Inputs | None:
    """The position loop's exploration (``/ddpi/excitation``, vehicle clock), None when the log has none."""
    td = log.topics.get(EXCITATION_TOPIC)
    if td is None or len(td.fields.get("t_boot_s", ())) == 0:
        return None
    keep = np.asarray(td.fields["loop"]) == "position"
    t = np.asarray(td.fields["t_boot_s"], float)[keep]
    values = np.asarray(td.fields["value"], float)[keep]
    ok = np.isfinite(t) & np.all(np.isfinite(values), axis=1) if values.ndim == 2 and values.shape[1:] == (3,) else None
    if ok is None or not np.any(ok):
        return None
    t, values = t[ok], values[ok]
    order = np.argsort(t, kind="stable")
    return Inputs(t[order], values[order], "excitation")


def _json(text: str | None) -> dict:
    try:
        value = json.loads(text) if text else {}
    except json.JSONDecodeError:
        return {}
    return value if isinstance(value, dict) else {}


def _vehicle_type(log: FlightLog) -> str:
    hb = log.topic("/vehicle/heartbeat")
    autopilot = np.asarray(hb["autopilot"], float)
    types = np.asarray(hb["type"], float)[autopilot != MAV_AUTOPILOT_INVALID]
    if types.size == 0:
        raise LogFormatError(f"{log.path}: no autopilot heartbeat in the log; cannot tell the vehicle type")
    kinds = {int(t) for t in types}
    bad = sorted(k for k in kinds if k not in MULTICOPTER_TYPES)
    if bad:
        raise LogFormatError(f"{log.path}: the log is from a vehicle of MAV_TYPE {bad[0]}, not a multicopter "
                             f"(the position/attitude loops are those of a quadrotor, MAV_TYPE 2)")
    return MULTICOPTER_TYPES[min(kinds)]


def _times(td: Any, name: str) -> FloatArray:
    t = np.asarray(td["t_boot_s"], float)
    if len(t) < 2 or not np.all(np.isfinite(t)):
        raise LogFormatError(f"{name}: topic {td.name} has {len(t)} samples or samples without vehicle time")
    if np.any(np.diff(t) <= 0):
        k = int(np.flatnonzero(np.diff(t) <= 0)[0]) + 1
        raise LogFormatError(f"{name}: vehicle time of {td.name} does not increase at sample {k} "
                             f"({t[k - 1]:.6f} then {t[k]:.6f} s)")
    return t


def _stack(td: Any, names: tuple[str, ...]) -> FloatArray:
    return np.stack([np.asarray(td[n], float) for n in names], axis=-1)


def _vector(td: Any, name: str, n: int) -> FloatArray:
    if name not in td:
        return np.full((len(td), n), np.nan)
    a = np.asarray(td[name], float)
    return a.reshape(len(td), -1)[:, :n]


def _applied_inputs(log: FlightLog) -> tuple[Inputs, Inputs | None, list[str]]:
    """Thrust (and torques) as applied: the autopilot's echoes when it sends one per applied set-point.

    Sparse echoes (e.g. PX4's default 10 Hz ATTITUDE_TARGET) only give the latency: the set-points
    are then placed at their vehicle time plus the median echo latency; with no echo at all, at
    their vehicle time.
    """
    sp = log.topics.get("/ddpi/setpoint")
    if sp is None or len(sp) < 2:
        raise LogFormatError(f"{log.path}: no set-points in the log (/ddpi/setpoint is missing or empty)")
    actuator = bool(np.any(np.asarray(sp["kind"], object) == "actuator"))
    k = np.asarray(sp["kind"], object) == ("actuator" if actuator else "attitude")
    if np.count_nonzero(k) < 2:
        raise LogFormatError(f"{log.path}: no attitude or actuator set-points (position targets only: the autopilot "
                             f"closed the loops, e.g. `fly --policy autopilot`), nothing to train from")
    t_sp, thr = np.asarray(sp["t_boot_s"], float)[k], np.asarray(sp["thrust"], float)[k]
    tq = np.asarray(sp["torque"], float)[k] if actuator else None
    q_sp = None if actuator or "q_wxyz" not in sp else np.asarray(sp["q_wxyz"], float)[k]
    name = "ACTUATOR_CONTROL_TARGET" if actuator else "ATTITUDE_TARGET"
    echo = log.topics.get("/vehicle/actuator_control_target" if actuator else "/vehicle/attitude_target")
    if echo is None or len(echo) < 2:
        return _inputs(t_sp, thr, tq, "setpoint", q_sp) + ([f"no {name} echo: inputs placed at their set-point times"],)
    t_e = np.asarray(echo["t_boot_s"], float)
    c = np.asarray(echo["controls"], float) if actuator else None
    thr_e = c[:, 3] if actuator else np.asarray(echo["thrust"], float)
    during = int(np.sum((t_e >= t_sp[0]) & (t_e <= t_sp[-1] + 0.1)))
    if during >= ECHO_FRACTION * len(t_sp):
        q_e = None if actuator or "q" not in echo else np.asarray(echo["q"], float)
        return _inputs(t_e, thr_e, c[:, 0:3] if actuator else None, "echo", q_e) + ([],)
    latency, matched = _echo_latency(t_sp, thr, t_e, thr_e)
    note = (f"{name} echoes are sparse ({during} for {len(t_sp)} set-points): inputs placed at their set-point "
            f"times + {latency * 1000:.1f} ms (median echo latency of {matched} matches)")
    return _inputs(t_sp + latency, thr, tq, "setpoint+latency", q_sp) + ([note],)


def _inputs(t: FloatArray, thrust: FloatArray, torque: FloatArray | None, source: str,
            q: FloatArray | None = None) -> tuple[Inputs, Inputs | None]:
    return Inputs(t, thrust[:, None], source, q), None if torque is None else Inputs(t, torque, source)


def _echo_latency(t_sp: FloatArray, thr: FloatArray, t_e: FloatArray, thr_e: FloatArray) -> tuple[float, int]:
    """Median delay from a set-point to its echo, matching echoes to the latest earlier set-point of equal thrust."""
    delays = []
    for te, th in zip(t_e, thr_e):
        i = int(np.searchsorted(t_sp, te, side="right"))
        lo = int(np.searchsorted(t_sp, te - MAX_ECHO_LATENCY_S, side="left"))
        same = np.flatnonzero(np.abs(thr[lo:i] - th) <= 1e-6 * max(abs(th), 1.0))
        if same.size:
            delays.append(te - t_sp[lo + same[-1]])
    return (float(np.median(delays)), len(delays)) if delays else (0.0, 0)


def _segments(log: FlightLog, t_att: FloatArray, t_ref: FloatArray, ref: Any) -> tuple[tuple[float, float], ...]:
    """Tracking-phase intervals in OFFBOARD, split at telemetry gaps and mode changes."""
    phase = np.asarray(ref["phase"], object) if "phase" in ref else np.full(len(t_ref), TRACK_PHASE, object)
    runs = _runs(t_ref, phase == TRACK_PHASE)
    offboard = _offboard_intervals(log, t_att)
    gaps = _gap_splits(t_att)
    out = []
    for a, b in runs:
        for c, d in offboard:
            lo, hi = max(a, c), min(b, d)
            if hi <= lo:
                continue
            inside = [(g0, g1) for g0, g1 in gaps if g1 > lo and g0 < hi]
            starts = [lo] + [g1 for _, g1 in inside]
            ends = [g0 for g0, _ in inside] + [hi]
            out += [(x, y) for x, y in zip(starts, ends) if y - x >= MIN_SEGMENT_S]
    return tuple(out)


def _runs(t: FloatArray, mask: NDArray[np.bool_]) -> list[tuple[float, float]]:
    """(first, last) times of each run of True in ``mask``."""
    out, start = [], None
    for k, m in enumerate(mask):
        if m and start is None:
            start = k
        if not m and start is not None:
            out.append((float(t[start]), float(t[k - 1])))
            start = None
    if start is not None:
        out.append((float(t[start]), float(t[-1])))
    return out


def _offboard_intervals(log: FlightLog, t_att: FloatArray) -> list[tuple[float, float]]:
    """OFFBOARD intervals on the vehicle clock from the autopilot heartbeats (host times mapped).

    Heartbeats carry no vehicle time: their receive times are mapped through the ATTITUDE
    (host receive time, vehicle time) pairs. An interval runs from the first to the last
    heartbeat showing OFFBOARD (conservative at the end: the change happened after it),
    extended at the start back to the streamer's ``offboard`` event when there is one.
    """
    hb = log.topic("/vehicle/heartbeat")
    keep = np.asarray(hb["autopilot"], float) != MAV_AUTOPILOT_INVALID
    att = log.topic("/vehicle/attitude")
    t_hb = np.interp(hb.log_time_ns[keep].astype(float), att.log_time_ns.astype(float), t_att)
    modes = np.array([decode_custom_mode(int(m)) == "OFFBOARD" for m in np.asarray(hb["custom_mode"], float)[keep]])
    runs = _runs(t_hb, modes)
    events = log.topics.get("/ddpi/event")
    if events is None or not runs:
        return runs
    t_ev = np.asarray(events["t_boot_s"], float)
    kind = np.asarray(events["event"], object)
    on = t_ev[(kind == "offboard") & np.isfinite(t_ev)]
    stops = [(float(t), r) for t, k, r in zip(t_ev, kind, events["stop_reason"]) if k == "stop" and np.isfinite(t)]
    out = []
    for a, b in runs:
        before = on[(on <= a) & (on > a - 10.0)]
        a = float(before.max()) if before.size else a
        later = t_hb[(t_hb > b) & ~modes]
        next_other = float(later.min()) if later.size else np.inf
        for t_stop, reason in stops:  # the streamer stopped it: OFFBOARD lasted until its stop request
            if b < t_stop <= next_other and reason != "OFFBOARD_LEFT":
                b = t_stop
        out.append((a, b))
    return out


def _gap_splits(t: FloatArray) -> list[tuple[float, float]]:
    """(last sample before, first sample after) of every telemetry gap."""
    dt = np.diff(t)
    big = np.flatnonzero(dt > GAP_FACTOR * float(np.median(dt)))
    return [(float(t[k]), float(t[k + 1])) for k in big]


# -- FlightData -> trajectories ---------------------------------------------------------------------------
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
        tb = loops.thrust_axis_means(t, b3, data.thrust.t_s, data.thrust.values[:, 0])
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


def position_trajectories(pieces: list[PositionPiece], gain: loops.ThrustGain) -> list[Trajectory]:
    """Position-loop trajectories ``X = [x_p - x_pd, x_pd]``, ``u`` = realised ``u_p`` (m/s^2)."""
    return [Trajectory(p.t_s, loops.augmented(p.x_p, p.x_pd), loops.realised_accel(p.thrust_axis, gain.accel_per_thrust_m_s2))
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
        u = loops.hold_means(ts, data.torque.t_s, data.torque.values)
        i = np.flatnonzero(keep)
        u = u[i[0]:i[-1]]
        out.append(Trajectory(t, loops.augmented(x, x_d, loops.ANGLE_INDICES), u))
    return out
