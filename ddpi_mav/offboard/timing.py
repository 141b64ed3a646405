"""Fixed-rate scheduling on the vehicle clock and loop timing statistics (pure).

Tick ``k`` is due at vehicle time ``t0 + k * period``. The streamer computes a set-point as soon
as it holds a state at or after the due time; if that state is already past the next tick, the
ticks in between are skipped (counted as overruns) instead of being sent in a burst.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


@dataclass
class TickSchedule:
    """Due times ``t0_s + k * period_s`` on the vehicle clock (s)."""

    t0_s: float
    period_s: float
    tolerance_s: float = 1e-6
    index: int = 0
    overruns: int = 0

    @property
    def due_s(self) -> float:
        """Vehicle time the next tick is due."""
        return self.t0_s + self.index * self.period_s

    def is_due(self, t_state_s: float) -> bool:
        """True when a state at ``t_state_s`` may be used for the next tick."""
        return t_state_s >= self.due_s - self.tolerance_s

    def consume(self, t_state_s: float) -> int:
        """Mark the tick served by a state at ``t_state_s``; returns the ticks skipped (>= 0)."""
        k = math.floor((t_state_s - self.t0_s + self.tolerance_s) / self.period_s)
        skipped = max(0, k - self.index)
        self.overruns += skipped
        self.index = max(self.index, k) + 1
        return skipped


def _percentiles_ms(periods_s: np.ndarray) -> dict[str, float]:
    if periods_s.size == 0:
        return {"p50_ms": math.nan, "p99_ms": math.nan, "max_ms": math.nan}
    p50, p99 = np.percentile(periods_s, [50, 99]) * 1e3
    return {"p50_ms": float(p50), "p99_ms": float(p99), "max_ms": float(periods_s.max() * 1e3)}


@dataclass
class LoopStats:
    """Send times on both clocks; :meth:`summary` gives rates, period percentiles and jitter."""

    period_s: float
    t_boot_s: list[float] = field(default_factory=list)
    t_send_ns: list[int] = field(default_factory=list)
    overruns: int = 0

    def record(self, t_boot_s: float, t_send_ns: int) -> None:
        self.t_boot_s.append(float(t_boot_s))
        self.t_send_ns.append(int(t_send_ns))

    def __len__(self) -> int:
        return len(self.t_boot_s)

    def summary(self) -> dict:
        """Counts, mean rates (Hz) and period p50/p99/max (ms) on vehicle and host clocks.

        ``jitter_p99_ms`` is the 99th percentile of ``|host period - median host period|`` (the
        median is the nominal period in real time, and period / speed on an accelerated stub).
        """
        tb, ts = np.asarray(self.t_boot_s), np.asarray(self.t_send_ns, dtype=np.int64)
        dv, dw = np.diff(tb), np.diff(ts) / 1e9
        span_v = float(tb[-1] - tb[0]) if tb.size > 1 else 0.0
        span_w = float(dw.sum()) if dw.size else 0.0
        jitter = np.abs(dw - np.median(dw)) if dw.size else dw
        return {
            "setpoints": int(tb.size),
            "nominal_rate_hz": 1.0 / self.period_s,
            "rate_vehicle_hz": (tb.size - 1) / span_v if span_v > 0 else math.nan,
            "rate_host_hz": (ts.size - 1) / span_w if span_w > 0 else math.nan,
            "period_vehicle": _percentiles_ms(dv),
            "period_host": _percentiles_ms(dw),
            "jitter_p99_ms": float(np.percentile(jitter, 99) * 1e3) if jitter.size else math.nan,
            "overruns": int(self.overruns),
        }


def format_summary(summary: dict) -> str:
    """One line for humans, e.g. ``100.0 Hz (vehicle), period p50 10.0 / p99 12.0 ms, 0 overruns``."""
    pv, ph = summary["period_vehicle"], summary["period_host"]
    text = (
        f"{summary['setpoints']} set-points, {summary['rate_vehicle_hz']:.2f} Hz on the vehicle clock "
        f"(nominal {summary['nominal_rate_hz']:.1f}), vehicle period p50 {pv['p50_ms']:.2f} / p99 {pv['p99_ms']:.2f} ms, "
        f"host period p50 {ph['p50_ms']:.2f} / p99 {ph['p99_ms']:.2f} ms, {summary['overruns']} overruns"
    )
    lat = summary.get("latency")
    if lat and lat["echoes_matched"]:
        text += f"; state->applied latency p50 {lat['p50_ms']:.1f} / p99 {lat['p99_ms']:.1f} ms"
    return text


class EchoLatency:
    """Set-point latency on the vehicle clock, from the autopilot's echoes of applied set-points.

    :meth:`sent` remembers each set-point's values with the vehicle time of the state it was
    computed from; :meth:`echoed` matches an echo (ATTITUDE_TARGET ``q`` + ``thrust``, or
    ACTUATOR_CONTROL_TARGET ``controls[0..3]``) by its values rounded to 1e-5 and returns
    ``t_applied - t_state``: the whole loop delay (telemetry queues, computing, sending, applying).
    """

    def __init__(self, keep: int = 512) -> None:
        self.keep = keep
        self._sent: dict[tuple, float] = {}
        self.latencies_s: list[float] = []

    @staticmethod
    def key(values) -> tuple:
        return tuple(round(float(v), 5) for v in values)

    def sent(self, values, t_state_s: float) -> None:
        self._sent[self.key(values)] = t_state_s
        if len(self._sent) > self.keep:
            del self._sent[next(iter(self._sent))]

    def echoed(self, values, t_applied_s: float) -> float | None:
        t_state = self._sent.pop(self.key(values), None)
        if t_state is None:
            return None
        latency = t_applied_s - t_state
        self.latencies_s.append(latency)
        return latency

    @property
    def latest_s(self) -> float:
        return self.latencies_s[-1] if self.latencies_s else 0.0

    def summary(self) -> dict:
        lat = np.asarray(self.latencies_s)
        if lat.size == 0:
            return {"echoes_matched": 0, "p50_ms": math.nan, "p99_ms": math.nan, "max_ms": math.nan}
        p50, p99 = np.percentile(lat, [50, 99]) * 1e3
        return {"echoes_matched": int(lat.size), "p50_ms": float(p50), "p99_ms": float(p99),
                "max_ms": float(lat.max() * 1e3)}
