"""Flight logs from either source: the companion's MCAP logs and PX4's ULogs, alone or paired.

:func:`load_flight_log` chooses the reader by the file's magic bytes (not its suffix).
:func:`load_training_logs` pairs every ULog with the MCAP log of the same flight among the files
given (found by comparing their attitude on the vehicle clock, :func:`align_clocks`) and merges
each pair into one :class:`FlightLog` (:func:`merge_pair`): the companion's ``/ddpi/*`` topics and
metadata with the vehicle's own record where it is at least as dense. Ground truth never enters it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ddpi_mav.errors import DataError, LogFormatError
from ddpi_mav.flightlog.mcap_scan import MAGIC as MCAP_MAGIC
from ddpi_mav.flightlog.reader import FlightLog, TopicData, read_flight_log
from ddpi_mav.flightlog.ulog import PX4_PREFIX, is_ulog, read_ulog
from ddpi_mav.frames import wrap_pi
from ddpi_mav.link.px4_modes import decode_custom_mode

ATTITUDE = "/vehicle/attitude"
#: the largest clock offset searched between a ULog and an MCAP log of the same flight (s)
MAX_OFFSET_S = 1.0
#: offsets smaller than MAVLink's time_boot_ms resolution are not applied (s)
RESOLUTION_S = 1e-3
#: attitude RMS difference (rad) above which two logs are not of the same flight
MATCH_RAD = 0.01
MIN_OVERLAP_S = 1.0
#: step of the first, coarse offset search (s); the second searches +-2 steps on the ULog's sample period
COARSE_S = 0.02


def log_format(path: str | Path) -> str:
    """``"mcap"`` or ``"ulog"`` from the first bytes of the file; LogFormatError for anything else."""
    p = Path(path)
    try:
        with p.open("rb") as f:
            head = f.read(16)
    except OSError as error:
        raise LogFormatError(f"cannot read flight log {str(p)!r}: {error.strerror or error}") from None
    if head.startswith(MCAP_MAGIC):
        return "mcap"
    if is_ulog(head):
        return "ulog"
    raise LogFormatError(f"{str(p)!r} is not an MCAP file or a ULog (bad magic)")


def load_flight_log(path: str | Path, all_topics: bool = False) -> FlightLog:
    """Read an MCAP log or a ULog (``all_topics``: every topic a ULog logged, for ``inspect``)."""
    return read_ulog(path, all_topics) if log_format(path) == "ulog" else read_flight_log(path)


@dataclass(frozen=True)
class ClockAlignment:
    """How a ULog's clock meets an MCAP log's vehicle clock (``t_mcap = t_ulog + offset_s``)."""

    offset_s: float      #: applied (0 when the estimate is below MAVLink's 1 ms resolution)
    estimate_s: float    #: the offset minimising the attitude difference (sub-sample, parabolic)
    rms_rad: float       #: RMS roll/pitch/yaw difference at the estimate over the overlap
    samples: int         #: MCAP attitude samples compared
    same_ms: int         #: MCAP attitude samples with a ULog sample at the same millisecond
    same_ms_max_rad: float  #: largest angle difference over those
    overlap_s: float

    @property
    def matches(self) -> bool:
        return self.overlap_s >= MIN_OVERLAP_S and self.rms_rad <= MATCH_RAD

    def describe(self) -> str:
        return (f"clock offset {self.offset_s * 1e3:+.3f} ms applied (estimate {self.estimate_s * 1e3:+.3f} ms, "
                f"attitude RMS difference {self.rms_rad:.2e} rad over {self.overlap_s:.1f} s, {self.samples} samples; "
                f"{self.same_ms} at the same ms agree to {self.same_ms_max_rad:.1e} rad)")


def align_clocks(ulog: FlightLog, mcap: FlightLog) -> ClockAlignment:
    """Offset between the two logs' boot clocks from their ``/vehicle/attitude`` (pure numerics).

    Searches offsets within +-:data:`MAX_OFFSET_S` for the smallest RMS angle difference (ULog angles
    interpolated at the MCAP's shifted times): every :data:`COARSE_S`, then around the best on the
    ULog's median sample period, refined by a parabola through the three best.
    """
    tu, eu = _angles(ulog)
    tm, em = _angles(mcap)
    lo, hi = max(tu[0], tm[0]) + MAX_OFFSET_S, min(tu[-1], tm[-1]) - MAX_OFFSET_S
    keep = np.flatnonzero((tm >= lo) & (tm <= hi))
    if keep.size < 10:
        return ClockAlignment(0.0, 0.0, np.inf, int(keep.size), 0, np.nan, max(hi - lo, 0.0))
    step = float(np.median(np.diff(tu)))
    coarse = _best(tu, eu, tm, em, keep[:: max(1, keep.size // 500)], np.arange(-MAX_OFFSET_S, MAX_OFFSET_S, COARSE_S))
    estimate = _best(tu, eu, tm, em, keep[:: max(1, keep.size // 2000)],
                     np.arange(coarse - 2 * COARSE_S, coarse + 2 * COARSE_S + step / 2, step))
    offset = estimate if abs(estimate) >= RESOLUTION_S else 0.0
    same, worst = _same_ms(tu + offset, eu, tm[keep], em[keep])
    return ClockAlignment(offset, estimate, _rms(tu, eu, tm[keep] - estimate, em[keep]), int(keep.size), same,
                          worst, float(hi - lo + 2 * MAX_OFFSET_S))


def _best(tu: np.ndarray, eu: np.ndarray, tm: np.ndarray, em: np.ndarray, rows: np.ndarray, grid: np.ndarray) -> float:
    """The offset of ``grid`` with the smallest RMS angle difference, refined by a parabola through its neighbours."""
    cost = np.array([_rms(tu, eu, tm[rows] - d, em[rows]) for d in grid]) ** 2
    k = int(np.clip(np.argmin(cost), 1, len(grid) - 2))
    c0, c1, c2 = cost[k - 1:k + 2]
    curv = c0 - 2 * c1 + c2
    return float(grid[k] + (0.5 * (grid[1] - grid[0]) * (c0 - c2) / curv if curv > 0 else 0.0))


def _angles(log: FlightLog) -> tuple[np.ndarray, np.ndarray]:
    att = log.topic(ATTITUDE)
    t = np.asarray(att["t_boot_s"], float)
    e = np.stack([np.asarray(att[n], float) for n in ("roll", "pitch", "yaw")], axis=1)
    ok = np.isfinite(t) & np.all(np.isfinite(e), axis=1)
    t, e = t[ok], e[ok]
    first = np.concatenate([[True], np.diff(t) > 0])
    t, e = t[first], e[first]
    if t.size < 2:
        raise LogFormatError(f"{log.path}: {ATTITUDE} has {t.size} samples with vehicle time")
    e[:, 2] = np.unwrap(e[:, 2])
    return t, e


def _rms(tu: np.ndarray, eu: np.ndarray, t: np.ndarray, e: np.ndarray) -> float:
    ei = np.stack([np.interp(t, tu, eu[:, j]) for j in range(3)], axis=1)
    return float(np.sqrt(np.mean(wrap_pi(ei - e) ** 2)))


def _same_ms(tu: np.ndarray, eu: np.ndarray, tm: np.ndarray, em: np.ndarray) -> tuple[int, float]:
    """MCAP samples whose millisecond stamp a ULog sample shares, and their largest angle difference."""
    mu, mm = np.round(tu * 1e3).astype(np.int64), np.round(tm * 1e3).astype(np.int64)
    i = np.clip(np.searchsorted(mu, mm), 0, len(mu) - 1)
    hit = mu[i] == mm
    worst = float(np.abs(wrap_pi(eu[i[hit]] - em[hit])).max()) if hit.any() else np.nan
    return int(hit.sum()), worst


def merge_pair(mcap: FlightLog, ulog: FlightLog, align: ClockAlignment) -> tuple[FlightLog, list[str]]:
    """One log of one flight: the MCAP's topics and metadata, the ULog's ``/px4/*`` topics, and for each
    ``/vehicle/*`` topic the ULog's version where it holds at least as many samples over the MCAP's
    vehicle-time span. ULog topics move onto the MCAP's clocks (offset; host time through a linear fit
    of the MCAP's attitude receive times). ``*_groundtruth`` topics are left out. Returns the notes."""
    host = _host_clock(mcap)
    t_att = np.asarray(mcap.topic(ATTITUDE)["t_boot_s"], float)
    span = (np.nanmin(t_att), np.nanmax(t_att))
    topics, taken = dict(mcap.topics), []
    for name, data in ulog.topics.items():
        if "groundtruth" in name:
            continue
        moved = _shift(data, align.offset_s, host)
        if name.startswith(PX4_PREFIX) or name not in mcap.topics:
            topics[name] = moved
            continue
        n_u, n_m = int(np.sum((moved["t_boot_s"] >= span[0]) & (moved["t_boot_s"] <= span[1]))), len(mcap.topics[name])
        if n_u >= n_m:
            topics[name] = moved
        taken.append(f"{name} from the {'ULog' if n_u >= n_m else 'MCAP'} ({n_u} vs {n_m})")
    meta = {**mcap.metadata, **ulog.metadata,
            "pair": {"mcap": str(mcap.path), "ulog": str(ulog.path), "clock_offset_s": repr(align.offset_s),
                     "clock_offset_estimate_s": repr(align.estimate_s), "attitude_rms_rad": repr(align.rms_rad)}}
    merged = replace(mcap, path=Path(f"{mcap.path}+{ulog.path}"), digest=f"{mcap.digest}+{ulog.digest}",
                     metadata=meta, topics=topics, truncated=mcap.truncated or ulog.truncated,
                     dropped_bytes=mcap.dropped_bytes + ulog.dropped_bytes,
                     message_count=mcap.message_count + ulog.message_count, size_bytes=mcap.size_bytes + ulog.size_bytes)
    return merged, [f"paired {ulog.path} with {mcap.path}: {align.describe()}",
                    "the denser source of each topic (ULog vs MCAP samples over the MCAP's time): " + "; ".join(taken)]


def _host_clock(mcap: FlightLog) -> Callable[[np.ndarray], np.ndarray]:
    """Vehicle boot time (s) -> the MCAP's host log time (ns), through its attitude's (vehicle, receive) time
    pairs (made non-decreasing), extrapolated at their mean rate (a lockstep SITL clock is not linear)."""
    att = mcap.topic(ATTITUDE)
    t = np.asarray(att["t_boot_s"], float)
    ok = np.isfinite(t)
    order = np.argsort(t[ok], kind="stable")
    t, ns = t[ok][order], att.log_time_ns[ok][order]
    first = np.concatenate([[True], np.diff(t) > 0])
    t, ns = t[first], ns[first]
    ref = int(ns[0])
    y = np.maximum.accumulate((ns - ref).astype(float))
    rate = (y[-1] - y[0]) / (t[-1] - t[0]) if t[-1] > t[0] else 1e9

    def host(tb: np.ndarray) -> np.ndarray:
        out = np.interp(tb, t, y)
        out = np.where(tb < t[0], y[0] + (tb - t[0]) * rate, np.where(tb > t[-1], y[-1] + (tb - t[-1]) * rate, out))
        return ref + np.round(out).astype(np.int64)
    return host


def _shift(data: TopicData, offset_s: float, host: Callable[[np.ndarray], np.ndarray]) -> TopicData:
    fields = dict(data.fields)
    tb = np.asarray(fields["t_boot_s"], float) + offset_s
    fields["t_boot_s"] = tb
    if "time_boot_ms" in fields:
        fields["time_boot_ms"] = np.floor(tb * 1e3)
    return replace(data, log_time_ns=host(tb), publish_time_ns=np.round(tb * 1e9).astype(np.int64), fields=fields)


def load_training_logs(paths: Sequence[str | Path], say: Callable[[str], None] | None = None) -> list[FlightLog]:
    """The logs to train on: MCAP logs as read, each ULog merged with the MCAP log of its flight.

    DataError for a ULog without one: what trains is the companion's tracking problem, and a ULog holds
    neither the reference, nor the set-points as sent, nor the behaviour policy.
    """
    kinds = [log_format(p) for p in paths]
    logs = [read_ulog(p) if k == "ulog" else read_flight_log(p) for p, k in zip(paths, kinds)]
    out: list[FlightLog | None] = [None if k == "ulog" else log for log, k in zip(logs, kinds)]
    free = [i for i, k in enumerate(kinds) if k == "mcap"]
    for ulog in (log for log, k in zip(logs, kinds) if k == "ulog"):
        tried = [(i, align_clocks(ulog, logs[i])) for i in free if ATTITUDE in logs[i].topics]
        good = [(i, a) for i, a in tried if a.matches]
        if not good:
            raise DataError(_alone(ulog, [(logs[i].path, a) for i, a in tried]))
        i, align = max(good, key=lambda ia: ia[1].samples)
        free.remove(i)
        out[i], notes = merge_pair(logs[i], ulog, align)
        for note in notes:
            (say or (lambda _text: None))(note)
    return [log for log in out if log is not None]


def _alone(ulog: FlightLog, tried: list[tuple[Path, ClockAlignment]]) -> str:
    """Why a ULog alone does not train, with what it holds."""
    held = []
    for name in ("vehicle_attitude", "vehicle_local_position"):
        d = ulog.topics.get(PX4_PREFIX + name)
        if d is not None and len(d) >= 2:
            t = d["t_boot_s"]
            held.append(f"{len(d)} {name} samples ({(len(d) - 1) / (t[-1] - t[0]):.0f} Hz)")
    hb = ulog.topics.get("/vehicle/heartbeat")
    if hb is not None and len(hb) >= 2:
        off = np.array([decode_custom_mode(int(m)) == "OFFBOARD" for m in hb["custom_mode"]]) & (hb["base_mode"] >= 128)
        held.append(f"{float(np.sum(np.diff(hb['t_boot_s'])[off[:-1]])):.1f} s armed in OFFBOARD")
    why = "; ".join(f"{p}: " + ("no common time" if a.overlap_s < MIN_OVERLAP_S else f"attitude differs by {a.rms_rad:.3g} rad RMS")
                    for p, a in tried)
    return (f"{ulog.path}: a ULog alone does not train: both loops learn to track the companion's reference "
            f"(/ddpi/reference) from its set-points as sent (/ddpi/setpoint) and its behaviour policy (MCAP metadata), "
            f"none of which a ULog holds (it holds {', '.join(held) or 'no states'}); give the companion's MCAP log of "
            f"the same flight with it (ddpi-mav train FLIGHT.ulg FLIGHT.mcap)"
            + (f"; no MCAP log given is of this flight ({why})" if tried else ""))
