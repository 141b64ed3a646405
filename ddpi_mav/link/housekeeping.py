"""What the companion sends unprompted: HEARTBEAT (its identity), TIMESYNC requests and answers; link watch.

A mixin of :class:`~ddpi_mav.link.vehicle.Vehicle` (it needs ``send``, ``codec``, ``clock``,
``companion_clock``, ``sysid``/``compid``, ``passive``, the rates and ``link_loss_s``). Identities and
TIMESYNC: docs/link.md.
"""

from __future__ import annotations

import asyncio
import time
from typing import Any

from ddpi_mav.errors import LinkError
from ddpi_mav.link.codec import dialect

#: identity -> (MAV_TYPE of our HEARTBEAT, our component id); an onboard controller takes the vehicle's sysid
IDENTITIES = {"onboard": (dialect.MAV_TYPE_ONBOARD_CONTROLLER, dialect.MAV_COMP_ID_ONBOARD_COMPUTER),
              "gcs": (dialect.MAV_TYPE_GCS, 190)}
GCS_SYSID = 245
_TICK_S = 0.05


def own_ids(identity: str, wanted: int | None, src_system: int | None, src_component: int | None) -> tuple[int, int]:
    """Our (sysid, compid) for an identity (an onboard controller takes the vehicle's sysid, 1 until known)."""
    if identity not in IDENTITIES:
        raise LinkError(f"unknown identity {identity!r}; use one of {', '.join(IDENTITIES)}")
    if src_system is None:
        src_system = GCS_SYSID if identity == "gcs" else (wanted or 1)
    return src_system, IDENTITIES[identity][1] if src_component is None else src_component


class VehicleHousekeeping:
    """Background traffic of :class:`~ddpi_mav.link.vehicle.Vehicle`."""

    identity: str
    codec: Any
    clock: Any
    companion_clock: Any
    endpoint: Any
    sysid: int | None
    compid: int | None
    passive: bool
    heartbeat_hz: float
    timesync_hz: float
    link_loss_s: float
    link_lost: bool
    _timesync_out: dict[int, int]

    def _on_timesync(self, msg: Any, src: tuple[int, int], t_recv_ns: int) -> None:
        if src != (self.sysid, self.compid):
            return
        if msg.tc1 == 0:  # the vehicle asks: answer (unless passive) with our clock; its ts1 is its clock now
            self.clock.add_message(t_recv_ns, msg.ts1 * 1e-9)
            if not self.passive:
                tc1 = self.companion_clock.now_ns(self.vehicle_time_s(at_ns=t_recv_ns), t_recv_ns)
                self.send(self.codec.mav.timesync_encode(tc1, msg.ts1))
            return
        t_send = self._timesync_out.pop(msg.ts1, None)
        if t_send is not None:
            self.clock.add_timesync(t_send, t_recv_ns, msg.tc1 * 1e-9)

    # -- background ------------------------------------------------------------------------------
    async def _housekeeping(self) -> None:
        next_hb = next_sync = time.monotonic()
        while True:
            now = time.monotonic()
            announce = self.endpoint.direction == "out" and self.sysid is None
            if (self.heartbeat_hz > 0 or announce) and now >= next_hb:
                self.send(self.codec.mav.heartbeat_encode(IDENTITIES[self.identity][0], dialect.MAV_AUTOPILOT_INVALID,
                                                          0, 0, dialect.MAV_STATE_ACTIVE))
                next_hb = now + 1.0 / (self.heartbeat_hz or 1.0)
            if self.timesync_hz > 0 and self.sysid is not None and now >= next_sync:
                self._send_timesync()
                fast = self.clock.samples() < 5
                next_sync = now + (0.1 if fast else 1.0 / self.timesync_hz)
            if self.sysid is not None and self.heartbeat_age_s() > self.link_loss_s:
                self.link_lost = True
            await asyncio.sleep(_TICK_S)

    def _send_timesync(self) -> None:
        t_ns = time.time_ns()
        cutoff = t_ns - 5_000_000_000
        for ts in [ts for ts in self._timesync_out if ts < cutoff]:
            del self._timesync_out[ts]
        self._timesync_out[t_ns] = t_ns
        self.send(self.codec.mav.timesync_encode(0, t_ns))
