"""Flight metrics from a read flight log (pure: a :class:`~ddpi_mav.flightlog.FlightLog` in, values out).

Tracking errors are taken on the vehicle clock: the measured position (``/vehicle/local_position``)
and attitude (``/vehicle/attitude``) are interpolated at the ``t_boot_s`` of every
``/ddpi/reference`` row, and ``error = measured - reference`` (NED, metres; Euler angles wrapped
to [-pi, pi), radians). Time ``t_s`` counts from the start of the tracking phase (the first
reference row whose ``phase`` is ``"track"``; from the first reference row in logs without
phases). Statistics use the samples with ``t_s >= settle_s`` (default 5 s).
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ddpi_mav.flightlog import FlightLog, TopicData
from ddpi_mav.flightlog import schema as topics
from ddpi_mav.frames import wrap_pi
from ddpi_mav.jsonsafe import finite_json
from ddpi_mav.offboard.timing import LoopStats

FloatArray = NDArray[np.float64]
POSITION_TOPIC = "/vehicle/local_position"
ATTITUDE_TOPIC = "/vehicle/attitude"
DEFAULT_SETTLE_S = 5.0
MAX_GAP_S = 0.2  # no interpolation across telemetry gaps longer than this (vehicle s)
POSITION_AXES = ("north", "east", "down")
ATTITUDE_AXES = ("roll", "pitch", "yaw")


@dataclass(frozen=True)
class TrackingSeries:
    """Measured state and reference at the reference times; shapes (N,) and (N, 3).

    ``t_s`` is vehicle time since the tracking phase began; the attitude arrays are None when
    the log holds no attitude reference (``euler_d_rad``) or no attitude telemetry.
    """

    t_s: FloatArray
    t_boot_s: FloatArray
    p_ned_m: FloatArray
    p_ref_ned_m: FloatArray
    euler_rad: FloatArray | None = None
    euler_ref_rad: FloatArray | None = None
    basis: str = "track phase"

    @property
    def e_pos_ned_m(self) -> FloatArray:
        """Position error, measured - reference (N, 3), NED m."""
        return self.p_ned_m - self.p_ref_ned_m

    @property
    def e_att_rad(self) -> FloatArray | None:
        """Euler-angle error wrapped to [-pi, pi) (N, 3), rad; None without an attitude reference."""
        if self.euler_rad is None or self.euler_ref_rad is None:
            return None
        return wrap_pi(self.euler_rad - self.euler_ref_rad)


@dataclass(frozen=True)
class ErrorStats:
    """RMS and max of a 3-axis error over ``t_s >= settle_s``; ``norm`` is the Euclidean norm per sample."""

    settle_s: float
    window_s: float
    samples: int
    axes: tuple[str, str, str]
    rms: tuple[float, float, float]
    max_abs: tuple[float, float, float]
    rms_norm: float
    max_norm: float


@dataclass(frozen=True)
class FlightMetrics:
    """Everything :func:`flight_metrics` finds in one log; ``notes`` explain what is missing."""

    path: str
    digest: str
    settle_s: float
    tracking_s: float
    position_m: ErrorStats | None
    attitude_rad: ErrorStats | None
    timing: dict | None
    stop_reason: str | None
    inner: str | None
    command: str | None
    notes: tuple[str, ...] = field(default_factory=tuple)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (NaN -> None)."""
        return finite_json(asdict(self))


def interp_at(t_query: FloatArray, t_src: FloatArray, values: FloatArray, max_gap_s: float = MAX_GAP_S) -> FloatArray:
    """Linear interpolation of ``values`` (M, k) sampled at ``t_src`` (M,) at ``t_query`` (N,) -> (N, k).

    NaN where a query lies outside the samples or inside a gap longer than ``max_gap_s``.
    Non-finite samples are dropped; duplicate times keep the first sample.
    """
    values = np.asarray(values, float).reshape(len(t_src), -1)
    ok = np.isfinite(t_src) & np.all(np.isfinite(values), axis=1)
    t, v = np.asarray(t_src, float)[ok], values[ok]
    order = np.argsort(t, kind="stable")
    t, v = t[order], v[order]
    keep = np.concatenate([[True], np.diff(t) > 0]) if t.size else np.zeros(0, bool)
    t, v = t[keep], v[keep]
    out = np.full((len(t_query), v.shape[1]), np.nan)
    if t.size < 2:
        return out
    q = np.asarray(t_query, float)
    hi = np.clip(np.searchsorted(t, q, side="left"), 1, t.size - 1)
    lo = hi - 1
    inside = (q >= t[0]) & (q <= t[-1]) & (t[hi] - t[lo] <= max_gap_s)
    w = np.where(inside, (q - t[lo]) / (t[hi] - t[lo]), 0.0)[:, None]
    out[inside] = ((1.0 - w) * v[lo] + w * v[hi])[inside]
    return out


def error_stats(t_s: FloatArray, error: FloatArray, settle_s: float, axes: tuple[str, str, str]) -> ErrorStats:
    """RMS / max per axis and of the norm over the finite samples with ``t_s >= settle_s``."""
    e = np.asarray(error, float)
    keep = (np.asarray(t_s) >= settle_s) & np.all(np.isfinite(e), axis=1)
    e, t = e[keep], np.asarray(t_s)[keep]
    if e.shape[0] == 0:
        nan3 = (math.nan, math.nan, math.nan)
        return ErrorStats(settle_s, 0.0, 0, axes, nan3, nan3, math.nan, math.nan)
    norm = np.linalg.norm(e, axis=1)
    return ErrorStats(
        settle_s=float(settle_s), window_s=float(t[-1] - t[0]), samples=int(e.shape[0]), axes=axes,
        rms=tuple(float(x) for x in np.sqrt(np.mean(e**2, axis=0))),
        max_abs=tuple(float(x) for x in np.max(np.abs(e), axis=0)),
        rms_norm=float(np.sqrt(np.mean(norm**2))), max_norm=float(norm.max()),
    )


def tracking_series(log: FlightLog, max_gap_s: float = MAX_GAP_S) -> TrackingSeries | None:
    """The tracking series of a log; None when it has no reference or no position telemetry."""
    ref, pos = log.topics.get(topics.REFERENCE_TOPIC), log.topics.get(POSITION_TOPIC)
    if ref is None or pos is None or len(ref) == 0 or "p_ned_m" not in ref:
        return None
    t_ref, rows, basis = _tracking_rows(ref)
    if rows.size == 0:
        return None
    t_boot = ref["t_boot_s"][rows].astype(float)
    p = interp_at(t_boot, pos["t_boot_s"].astype(float), _columns(pos, ("x", "y", "z")), max_gap_s)
    euler = euler_ref = None
    att = log.topics.get(ATTITUDE_TOPIC)
    if att is not None and "euler_d_rad" in ref and np.isfinite(ref["euler_d_rad"][rows]).any():
        angles = _columns(att, ATTITUDE_AXES)
        angles[:, 2] = np.unwrap(angles[:, 2]) if angles.shape[0] else angles[:, 2]
        euler = interp_at(t_boot, att["t_boot_s"].astype(float), angles, max_gap_s)
        euler_ref = ref["euler_d_rad"][rows].astype(float)
    return TrackingSeries(t_ref, t_boot, p, ref["p_ned_m"][rows].astype(float), euler, euler_ref, basis)


def _tracking_rows(ref: TopicData) -> tuple[FloatArray, NDArray[np.int64], str]:
    """Rows of the tracking phase and their time since it began (s)."""
    t_boot = ref["t_boot_s"].astype(float)
    phase = ref.fields.get("phase")
    if phase is not None and phase.dtype == object and np.any(phase == "track"):
        rows = np.flatnonzero(phase == "track")
        return t_boot[rows] - t_boot[rows[0]], rows, "track phase"
    rows = np.flatnonzero(np.isfinite(t_boot))
    t0 = t_boot[rows[0]] if rows.size else 0.0
    return t_boot[rows] - t0, rows, "whole reference (no track phase logged)"


def _columns(data: TopicData, names: tuple[str, ...]) -> FloatArray:
    return np.stack([data[n].astype(float) for n in names], axis=1)


def loop_timing(setpoints: TopicData, nominal_rate_hz: float | None = None) -> dict:
    """Set-point loop timing (rates, period p50/p99/max on both clocks, jitter, skipped ticks).

    The nominal period is ``1 / nominal_rate_hz`` (from the log's stream metadata) or the median
    vehicle-clock period; a gap of k nominal periods counts k - 1 skipped ticks (overruns).
    """
    tb = setpoints["t_boot_s"].astype(float)
    ts = setpoints["t_send_ns"] if "t_send_ns" in setpoints else setpoints.log_time_ns
    dv = np.diff(tb)
    if nominal_rate_hz is None or not nominal_rate_hz > 0:
        positive = dv[dv > 0]
        nominal_rate_hz = 1.0 / float(np.median(positive)) if positive.size else math.nan
    stats = LoopStats(1.0 / nominal_rate_hz if nominal_rate_hz > 0 else math.nan,
                      tb.tolist(), [int(x) for x in np.asarray(ts).astype(np.int64)])
    if dv.size and math.isfinite(stats.period_s):
        stats.overruns = int(np.clip(np.round(dv / stats.period_s) - 1, 0, None).sum())
    return stats.summary()


def flight_metrics(log: FlightLog, settle_s: float = DEFAULT_SETTLE_S) -> FlightMetrics:
    """Tracking error statistics after ``settle_s``, loop timing and stop reason of one flight log."""
    notes: list[str] = []
    series = tracking_series(log)
    position = attitude = None
    tracking_s = 0.0
    if series is None:
        notes.append(_no_tracking_note(log))
    else:
        tracking_s = float(series.t_s[-1]) if series.t_s.size else 0.0
        if series.basis != "track phase":
            notes.append(f"tracking time measured over the {series.basis}")
        position = error_stats(series.t_s, series.e_pos_ned_m, settle_s, POSITION_AXES)
        if position.samples == 0:
            notes.append(f"no tracking samples after the {settle_s:g} s settle time (tracked {tracking_s:.1f} s)")
        if series.e_att_rad is not None:
            attitude = error_stats(series.t_s, series.e_att_rad, settle_s, ATTITUDE_AXES)
        else:
            notes.append("no attitude reference (euler_d_rad) or attitude telemetry: no attitude error")
    meta = _ddpi_meta(log)
    timing = None
    sp = log.topics.get(topics.SETPOINT_TOPIC)
    if sp is not None and len(sp) >= 2:
        timing = loop_timing(sp, (meta.get("stream") or {}).get("rate_hz"))
    else:
        notes.append("no /ddpi/setpoint: no loop timing")
    if log.truncated:
        notes.append(f"the log is truncated ({log.dropped_bytes} bytes lost at the end)")
    inner = (meta.get("inner") or {}).get("mode") if isinstance(meta.get("inner"), dict) else None
    command = meta.get("command") if isinstance(meta.get("command"), str) else None
    return FlightMetrics(str(log.path), log.digest, float(settle_s), tracking_s, position, attitude, timing,
                         stop_reason(log), inner, command, tuple(notes))


def _no_tracking_note(log: FlightLog) -> str:
    if topics.REFERENCE_TOPIC not in log.topics:
        return ("no /ddpi/reference in this log (e.g. from `ddpi-mav record`): no tracking errors; "
                "fly with `ddpi-mav collect` or `ddpi-mav fly` to get them")
    return f"no {POSITION_TOPIC} telemetry to compare with the reference: no tracking errors"


def stop_reason(log: FlightLog) -> str | None:
    """The ``stop_reason`` of the last ``/ddpi/event`` carrying one, or None."""
    ev = log.topics.get(topics.EVENT_TOPIC)
    if ev is None or "stop_reason" not in ev:
        return None
    reasons = [r for r in ev["stop_reason"] if isinstance(r, str) and r]
    return reasons[-1] if reasons else None


def _ddpi_meta(log: FlightLog) -> dict[str, Any]:
    """The ``ddpi`` metadata record with JSON values decoded where they are JSON."""
    out: dict[str, Any] = {}
    for key, text in log.metadata.get(topics.METADATA_NAME, {}).items():
        try:
            out[key] = json.loads(text)
        except ValueError:
            out[key] = text
    return out


def comparison(flight: FlightMetrics, baseline: FlightMetrics) -> dict[str, float]:
    """Baseline / flight ratios of the position RMS and max errors (> 1: the flight tracks better)."""
    a, b = flight.position_m, baseline.position_m
    if a is None or b is None:
        return {}
    return {"rms_ratio": _ratio(b.rms_norm, a.rms_norm), "max_ratio": _ratio(b.max_norm, a.max_norm)}


def _ratio(num: float, den: float) -> float:
    return num / den if den > 0 and math.isfinite(num) and math.isfinite(den) else math.nan
