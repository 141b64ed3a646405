"""Vehicle-clock estimate from message timestamps and TIMESYNC (pure; time values passed in).

Model: vehicle boot time ``V(t) = offset + rate * t`` with host time ``t``. The rate is not
assumed to be 1: an accelerated simulator runs its clock F times faster than the wall.

* A message stamped ``t_boot`` received at host time ``t_recv`` was sent before it was
  received, so ``V(t_recv) >= t_boot``: message samples are *lower bounds* on the line.
* A TIMESYNC exchange (request sent at ``t_send``, reply carrying the vehicle time ``tc1``,
  received at ``t_recv``) puts ``V`` at ``tc1`` somewhere in ``[t_send, t_recv]``; its
  midpoint is an unbiased sample, good to half the round trip.

The rate is the least-squares slope over a sliding window (both kinds of samples); the offset
puts the line on the upper envelope of the message samples (the least-delayed ones) or on the
lowest-round-trip TIMESYNC sample, whichever is later. Extrapolation beyond the newest sample
is capped (``max_extrapolation_s`` of host time) so that a lock-stepped simulator whose clock
stops is not run ahead for ever.
"""

from __future__ import annotations

from collections import deque

import numpy as np

_NS = 1e-9


class VehicleClock:
    """Estimate the vehicle boot time (s) at any host time (ns since the epoch).

    Parameters
    ----------
    window_s : float
        Host seconds of samples used for the fit.
    min_spacing_s : float
        Message samples closer than this (host time) to the previous one kept are merged,
        keeping the less delayed one, so high-rate telemetry costs little.
    max_extrapolation_s : float
        Host seconds past the newest sample over which the estimate keeps advancing.
    reset_jump_s : float
        A message timestamp this far behind the newest one means the vehicle rebooted.
    """

    def __init__(self, window_s: float = 10.0, min_spacing_s: float = 0.01, max_extrapolation_s: float = 1.0,
                 reset_jump_s: float = 2.0) -> None:
        self.window_s = window_s
        self.min_spacing_s = min_spacing_s
        self.max_extrapolation_s = max_extrapolation_s
        self.reset_jump_s = reset_jump_s
        self.reset()

    def reset(self) -> None:
        """Forget every sample (vehicle reboot)."""
        self._t0_ns: int | None = None
        self._msg: deque[tuple[float, float]] = deque()
        self._sync: deque[tuple[float, float, float]] = deque()  # (x_mid, y, half_rtt)
        self._fit: tuple[float, float] | None = None
        self._rate_hint = 1.0
        self._bucket_x = -float("inf")
        self.latest_t_boot_s: float | None = None
        self.latest_host_ns: int | None = None
        self.resets = getattr(self, "resets", -1) + 1

    # -- samples ---------------------------------------------------------------------------
    def add_message(self, t_recv_ns: int, t_boot_s: float) -> None:
        """A message stamped ``t_boot_s`` (vehicle) arrived at host time ``t_recv_ns``."""
        if self.latest_t_boot_s is not None and t_boot_s < self.latest_t_boot_s - self.reset_jump_s:
            self.reset()
        x = self._x(t_recv_ns)
        if self.latest_t_boot_s is None or t_boot_s >= self.latest_t_boot_s:
            self.latest_t_boot_s = t_boot_s
            self.latest_host_ns = t_recv_ns
        msg = self._msg
        if msg and x - self._bucket_x < self.min_spacing_s:
            # same bucket: keep the less delayed sample (larger y - rate x)
            px, py = msg[-1]
            if t_boot_s - py <= self._rate_hint * (x - px):
                return
            msg[-1] = (x, t_boot_s)
        else:
            msg.append((x, t_boot_s))
            self._bucket_x = x
        self._trim(x)
        self._fit = None

    def add_timesync(self, t_send_ns: int, t_recv_ns: int, t_vehicle_s: float) -> None:
        """A TIMESYNC round trip: sent at ``t_send_ns``, answered with vehicle time ``t_vehicle_s``."""
        if t_recv_ns < t_send_ns:
            return
        x = self._x((t_send_ns + t_recv_ns) // 2)
        self._sync.append((x, t_vehicle_s, (t_recv_ns - t_send_ns) * 0.5 * _NS))
        self._trim(x)
        self._fit = None

    # -- estimate --------------------------------------------------------------------------
    @property
    def ready(self) -> bool:
        """True once at least one sample arrived."""
        return bool(self._msg or self._sync)

    @property
    def rate(self) -> float:
        """Vehicle seconds per host second (1.0 until two samples span enough time)."""
        return self._line()[0]

    def estimate(self, t_host_ns: int) -> float | None:
        """Vehicle boot time (s) at host time ``t_host_ns``; None before any sample."""
        if not self.ready or self._t0_ns is None:
            return None
        rate, offset = self._line()
        x = (t_host_ns - self._t0_ns) * _NS
        newest = self._newest_x()
        if x > newest + self.max_extrapolation_s:
            x = newest + self.max_extrapolation_s
        return offset + rate * x

    def samples(self) -> int:
        """Samples currently in the window."""
        return len(self._msg) + len(self._sync)

    # -- internals -------------------------------------------------------------------------
    def _x(self, t_ns: int) -> float:
        if self._t0_ns is None:
            self._t0_ns = t_ns
        return (t_ns - self._t0_ns) * _NS

    def _newest_x(self) -> float:
        xs = [d[-1][0] for d in (self._msg, self._sync) if d]
        return max(xs)

    def _trim(self, x_now: float) -> None:
        for d in (self._msg, self._sync):
            while len(d) > 2 and d[0][0] < x_now - self.window_s:
                d.popleft()

    def _line(self) -> tuple[float, float]:
        if self._fit is None:
            self._fit = self._compute()
        return self._fit

    def _compute(self) -> tuple[float, float]:
        pts = [(x, y) for x, y in self._msg] + [(x, y) for x, y, _ in self._sync]
        x = np.fromiter((p[0] for p in pts), float, len(pts))
        y = np.fromiter((p[1] for p in pts), float, len(pts))
        rate = 1.0
        span = float(x.max() - x.min()) if len(pts) > 1 else 0.0
        if span > 0.05:
            xm, ym = x.mean(), y.mean()
            rate = float(((x - xm) * (y - ym)).sum() / ((x - xm) ** 2).sum())
            if not 0.0 < rate < 1e4:
                rate = 1.0
        offsets = []
        if self._msg:
            mx = np.fromiter((p[0] for p in self._msg), float, len(self._msg))
            my = np.fromiter((p[1] for p in self._msg), float, len(self._msg))
            offsets.append(float((my - rate * mx).max()))
        if self._sync:
            best = min(self._sync, key=lambda s: s[2])
            offsets.append(best[1] - rate * best[0])
        self._rate_hint = rate
        return rate, max(offsets)
