"""TelemetryLogger: every message of the autopilot, as received, into a FlightLogWriter.

Attach it to a :class:`~ddpi_mav.link.vehicle.Vehicle` before the heartbeat wait: messages
that arrive before the autopilot is identified are held (bounded) and written once its
ids are known, so nothing sent from the start is lost. Messages of other senders are not
logged (counted in :attr:`ignored`). Messages without a boot timestamp of their own get the
vehicle-clock estimate at reception as ``t_boot_s``. Link statistics go to ``/ddpi/link``: one
record as soon as the autopilot is known (the counters where the log begins), one per period of wall
time after it (the link's own clock: a lockstep simulation may run faster or slower), and a last one
at :meth:`TelemetryLogger.stop`, so a log with a known autopilot has at least two, however short.
"""

from __future__ import annotations

import asyncio
import math
import time
from typing import Any

from ddpi_mav.flightlog.writer import FlightLogWriter
from ddpi_mav.link.message_fields import boot_time_getter
from ddpi_mav.link.vehicle import Vehicle

LINK_TOPIC = "/ddpi/link"
_HOLD_MAX = 20_000


class TelemetryLogger:
    """Log the autopilot's messages; ``all_components`` also logs the other components of its system."""

    def __init__(self, vehicle: Vehicle, log: FlightLogWriter, *, all_components: bool = False,
                 link_stats_period_s: float = 1.0) -> None:
        self.vehicle = vehicle
        self.log = log
        self.all_components = all_components
        self.link_stats_period_s = link_stats_period_s
        self.written = 0
        self.link_records = 0
        self.ignored = 0
        self.held_dropped = 0
        self.first_recv_ns: int | None = None  # host time of the first message logged (held ones included)
        self._held: list[tuple[Any, int]] = []
        self._boot_of: dict[type, Any] = {}
        self._last_estimate: dict[type, float] = {}
        self._next_stats: float | None = None  # time.monotonic() of the next periodic link record
        self._task: asyncio.Task | None = None
        self.error: BaseException | None = None

    # -- lifecycle -------------------------------------------------------------------------------
    def start(self) -> TelemetryLogger:
        """Register as a listener, write the first link record if the autopilot is known and start the
        periodic flush / link-statistics task."""
        self.vehicle.add_listener(self)
        if self.vehicle.sysid is not None:
            self.write_link_stats()
        self._task = asyncio.get_running_loop().create_task(self._periodic())
        return self

    async def stop(self) -> None:
        """Unregister, write the final link statistics and flush (the log stays open)."""
        self.vehicle.remove_listener(self)
        if self._task is not None:
            self._task.cancel()
            try:
                await self._task
            except asyncio.CancelledError:
                pass
            self._task = None
        if self.error is None and not self.log.closed:
            self.write_link_stats()
            self.log.flush()

    # -- the listener ----------------------------------------------------------------------------
    def __call__(self, msg: Any, t_recv_ns: int) -> None:
        vehicle = self.vehicle
        if vehicle.sysid is None:
            if len(self._held) < _HOLD_MAX:
                self._held.append((msg, t_recv_ns))
            else:
                self.held_dropped += 1
            return
        if self._held:
            held, self._held = self._held, []
            for old, t_old in held:
                self._write(old, t_old)
        self._write(msg, t_recv_ns)
        if not self.link_records:  # the autopilot has just been identified
            self.write_link_stats()

    def _write(self, msg: Any, t_recv_ns: int) -> None:
        header = msg._header
        vehicle = self.vehicle
        if header.srcSystem != vehicle.sysid or (header.srcComponent != vehicle.compid and not self.all_components):
            self.ignored += 1
            return
        cls = type(msg)
        boot_of = self._boot_of.get(cls)
        if boot_of is None:
            boot_of = self._boot_of[cls] = boot_time_getter(cls)
        t_boot = boot_of(msg)
        if t_boot is None:  # no own timestamp: the clock estimate, kept monotonic per message type
            estimate = vehicle.vehicle_time_s(at_ns=t_recv_ns)
            if not math.isnan(estimate):
                t_boot = max(estimate, self._last_estimate.get(cls, -math.inf))
                self._last_estimate[cls] = t_boot
        self.log.write_mavlink(msg, t_recv_ns, t_boot)
        self.written += 1
        if self.first_recv_ns is None:
            self.first_recv_ns = t_recv_ns

    # -- periodic work ---------------------------------------------------------------------------
    def write_link_stats(self) -> None:
        """Write the link's statistics now on ``/ddpi/link``.

        Top-level ``received``/``lost``/``duplicates``/``reordered`` are the vehicle's system's;
        ``others_frames`` (frames of other systems), ``others_datagrams`` (datagrams from other
        addresses) and ``others`` (their details) what came from elsewhere; ``senders`` per sender.
        """
        self.log.write(LINK_TOPIC, link_fields(self.vehicle, logged=self.written, ignored=self.ignored), time.time_ns())
        self.link_records += 1
        if self._next_stats is None:  # periods counted from the first record, after its log time
            self._next_stats = time.monotonic() + self.link_stats_period_s

    async def _periodic(self) -> None:
        try:
            while True:
                await asyncio.sleep(0.1)
                if self.vehicle.listener_errors:
                    raise self.vehicle.listener_errors[0]
                self.log.flush_if_due()
                if self._next_stats is not None and time.monotonic() >= self._next_stats:
                    self.write_link_stats()  # one per period, never early; a late one does not shift the next
                    self._next_stats += self.link_stats_period_s
        except asyncio.CancelledError:
            raise
        except BaseException as error:  # noqa: BLE001 - surfaced by the owner through .error
            self.error = error


def link_fields(vehicle: Vehicle, **extra: Any) -> dict[str, Any]:
    """The ``/ddpi/link`` record of a vehicle's link now (see :meth:`TelemetryLogger.write_link_stats`)."""
    stats = vehicle.loss_stats()
    own, others = stats["vehicle"], stats["others"]
    est = vehicle.vehicle_time_s(at_ns=time.time_ns())
    return {"t_boot_s": None if math.isnan(est) else est,
            **{k: own[k] for k in ("received", "lost", "duplicates", "reordered", "loss_pct")},
            "bad_frames": stats["bad_frames"], "unknown_frames": stats["unknown_frames"],
            "datagrams": stats["datagrams"], "others_frames": others["frames_foreign"],
            "others_datagrams": others["datagrams_other_address"], **extra,
            "vehicle": f"{vehicle.sysid}/{vehicle.compid}", "others": others, "socket": stats["socket"],
            "senders": stats["senders"], "total": stats["total"]}
