"""Vehicle-clock estimate from message timestamps and TIMESYNC (pure; time values passed in).

Model: vehicle boot time ``V(t) = y_a + rate * (t - x_a)`` with host time ``t``, anchored on the
most recent sample ``(x_a, y_a)``. The rate is not assumed to be 1: an accelerated simulator
runs its clock F times faster than the wall (and, when it falls behind, slips back).

* A message stamped ``t_boot`` received at host time ``t_recv`` gives the sample
  ``(t_recv, t_boot)``; the anchor is the newest-stamped one (``t_boot`` never decreasing).
* A TIMESYNC exchange (request sent at ``t_send``, reply carrying the vehicle time ``tc1``,
  received at ``t_recv``) gives ``(midpoint, tc1)``, good to half the round trip.

The rate is the least-squares slope over a sliding window of both kinds of samples (refitted at
most every ``refit_s``). Anchoring on the newest sample rather than on a long-window line keeps
the estimate right when a simulator slips (its clock falls back against the wall); measured
against the real ``sitl_stub`` at x10 that changed the median error from ~200 ms to ~0.3 ms of
vehicle time. Extrapolation beyond the anchor is capped (``max_extrapolation_s`` of host time)
so that a lock-stepped simulator whose clock stops is not run ahead for ever.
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
        Host seconds of samples used for the rate fit.
    min_spacing_s : float
        Message samples closer than this (host time) to the previous one kept are merged
        (the newest is kept), so high-rate telemetry costs little.
    max_extrapolation_s : float
        Host seconds past the anchor over which the estimate keeps advancing.
    reset_jump_s : float
        A message timestamp this far behind the newest one means the vehicle rebooted.
    refit_s : float
        Host seconds between rate refits (the anchor follows every sample).
    max_timesync_rtt_s : float
        TIMESYNC round trips longer than this are ignored (their midpoint is too uncertain).
    """

    def __init__(self, window_s: float = 3.0, min_spacing_s: float = 0.005, max_extrapolation_s: float = 1.0,
                 reset_jump_s: float = 2.0, refit_s: float = 0.05, max_timesync_rtt_s: float = 0.02) -> None:
        self.window_s = window_s
        self.min_spacing_s = min_spacing_s
        self.max_extrapolation_s = max_extrapolation_s
        self.reset_jump_s = reset_jump_s
        self.refit_s = refit_s
        self.max_timesync_rtt_ns = int(max_timesync_rtt_s * 1e9)
        self.resets = -1
        self.reset()

    def reset(self) -> None:
        """Forget every sample (vehicle reboot)."""
        self._t0_ns: int | None = None
        self._points: deque[tuple[float, float]] = deque()
        self._rate = 1.0
        self._fit_x = -float("inf")
        self._dirty = False
        self._bucket_x = -float("inf")
        self._anchor: tuple[float, float] | None = None
        self._sync_anchor: tuple[float, float] | None = None
        self.latest_t_boot_s: float | None = None
        self.latest_host_ns: int | None = None
        self.timesync_samples = 0
        self.timesync_rejected = 0
        self.resets += 1

    # -- samples ---------------------------------------------------------------------------
    def add_message(self, t_recv_ns: int, t_boot_s: float) -> None:
        """A message stamped ``t_boot_s`` (vehicle) arrived at host time ``t_recv_ns``."""
        latest = self.latest_t_boot_s
        if latest is not None and t_boot_s < latest - self.reset_jump_s:
            self.reset()
            latest = None
        x = self._x(t_recv_ns)
        if latest is not None and t_boot_s < latest:
            return  # an older stamp (reordered, or a slower stream): neither anchor nor fit point
        self.latest_t_boot_s = t_boot_s
        self.latest_host_ns = t_recv_ns
        self._anchor = (x, t_boot_s)
        if self._points and x - self._bucket_x < self.min_spacing_s:
            self._points[-1] = (x, t_boot_s)
        else:
            self._points.append((x, t_boot_s))
            self._bucket_x = x
        self._added(x)

    def add_timesync(self, t_send_ns: int, t_recv_ns: int, t_vehicle_s: float) -> None:
        """A TIMESYNC round trip: sent at ``t_send_ns``, answered with vehicle time ``t_vehicle_s``."""
        if not 0 <= t_recv_ns - t_send_ns <= self.max_timesync_rtt_ns:
            self.timesync_rejected += 1
            return
        x = self._x((t_send_ns + t_recv_ns) // 2)
        self._sync_anchor = (x, t_vehicle_s)
        self._points.append((x, t_vehicle_s))
        self.timesync_samples += 1
        self._added(x)

    def _added(self, x: float) -> None:
        points = self._points
        while len(points) > 2 and points[0][0] < x - self.window_s:
            points.popleft()
        self._dirty = True

    # -- estimate --------------------------------------------------------------------------
    @property
    def ready(self) -> bool:
        """True once at least one sample arrived."""
        return self._anchor is not None or self._sync_anchor is not None

    @property
    def rate(self) -> float:
        """Vehicle seconds per host second (1.0 until the samples span enough time)."""
        self._refit(force=True)
        return self._rate

    def estimate(self, t_host_ns: int) -> float | None:
        """Vehicle boot time (s) at host time ``t_host_ns``; None before any sample."""
        anchor = self._newest_anchor()
        if anchor is None or self._t0_ns is None:
            return None
        self._refit()
        x = (t_host_ns - self._t0_ns) * _NS
        x = min(x, anchor[0] + self.max_extrapolation_s)
        return anchor[1] + self._rate * (x - anchor[0])

    def samples(self) -> int:
        """Samples currently in the fit window."""
        return len(self._points)

    # -- internals -------------------------------------------------------------------------
    def _x(self, t_ns: int) -> float:
        if self._t0_ns is None:
            self._t0_ns = t_ns
        return (t_ns - self._t0_ns) * _NS

    def _newest_anchor(self) -> tuple[float, float] | None:
        a, b = self._anchor, self._sync_anchor
        if a is None or b is None:
            return a or b
        return a if a[0] >= b[0] else b

    def _refit(self, force: bool = False) -> None:
        if not self._dirty:
            return
        points = self._points
        newest = points[-1][0] if points else 0.0
        if not force and len(points) > 20 and newest - self._fit_x < self.refit_s:
            return
        self._dirty, self._fit_x = False, newest
        if len(points) < 3 or newest - points[0][0] < 0.05:
            return
        xy = np.array(points)
        x, y = xy[:, 0] - xy[:, 0].mean(), xy[:, 1] - xy[:, 1].mean()
        denom = float((x * x).sum())
        rate = float((x * y).sum()) / denom if denom > 0 else 1.0
        if 0.0 < rate < 1e4:
            self._rate = rate


class CompanionClock:
    """The companion's clock as TIMESYNC answers give it (ns): the vehicle time it stamps with.

    The companion paces and stamps its set-points on its estimate of the vehicle clock, so that
    estimate is its clock; answering TIMESYNC with it (``tc1``) makes the offset PX4 measures ~0
    and steady even when PX4's lockstep clock runs slower than the host or stalls (host time
    answers drift 1-3 % and jump with every stall: PX4 then resets its filter, "Time jump
    detected"). The clock is monotonic and never re-based: a small step back of the estimate
    is held, and after a vehicle reboot it continues from where it was.
    """

    def __init__(self, reboot_jump_s: float = 1.0) -> None:
        self.reboot_jump_ns = int(reboot_jump_s * 1e9)
        self._offset_ns = 0
        self._last_ns = 0
        self._last_host_ns: int | None = None

    def now_ns(self, vehicle_time_s: float, host_ns: int) -> int:
        """The clock at host time ``host_ns`` given the vehicle-time estimate then (NaN: none yet)."""
        if vehicle_time_s != vehicle_time_s:  # NaN: free-run on the host clock
            step = 0 if self._last_host_ns is None else max(0, host_ns - self._last_host_ns)
            candidate = self._last_ns + step
        else:
            candidate = int(vehicle_time_s * 1e9) + self._offset_ns
            if candidate < self._last_ns - self.reboot_jump_ns:  # the vehicle rebooted: continue
                self._offset_ns += self._last_ns - candidate
                candidate = self._last_ns
        self._last_host_ns = host_ns
        self._last_ns = max(candidate, self._last_ns + 1, 1)
        return self._last_ns
