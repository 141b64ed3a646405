"""The tracking segments of a flight log: tracking phase, in OFFBOARD, split at telemetry gaps (vehicle clock, s)."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from ddpi_mav.flightlog import FlightLog
from ddpi_mav.link.px4_modes import decode_custom_mode

FloatArray = NDArray[np.float64]
MAV_AUTOPILOT_INVALID = 8
#: a telemetry interval longer than this many median intervals splits a segment
GAP_FACTOR = 3.0
#: segments shorter than this are dropped (s)
MIN_SEGMENT_S = 1.0
TRACK_PHASE = "track"


def tracking_segments(log: FlightLog, t_att: FloatArray, t_ref: FloatArray, ref: Any) -> tuple[tuple[float, float], ...]:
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
            if b < t_stop <= next_other and reason not in ("OFFBOARD_LEFT", "PILOT_TAKEOVER"):
                b = t_stop
        out.append((a, b))
    return out


def _gap_splits(t: FloatArray) -> list[tuple[float, float]]:
    """(last sample before, first sample after) of every telemetry gap."""
    dt = np.diff(t)
    big = np.flatnonzero(dt > GAP_FACTOR * float(np.median(dt)))
    return [(float(t[k]), float(t[k + 1])) for k in big]
