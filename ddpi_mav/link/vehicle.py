"""Vehicle: an asyncio handle on one PX4 autopilot over MAVLink (UDP, TCP or a serial port).

>>> async with await Vehicle.connect("udpin://127.0.0.1:14540") as vehicle:   # doctest: +SKIP
...     await vehicle.arm(); await vehicle.set_mode("OFFBOARD")

It waits for the autopilot heartbeat, tracks arming, PX4 mode and link loss, matches command
ACKs (0.5 s x 4 sends), requests message rates, estimates the vehicle clock (TIMESYNC plus
message timestamps; any clock rate), counts loss per sender and optionally signs (MAVLink 2).
What counts as the vehicle's (system id, reply address, signatures) is decided by
:class:`~ddpi_mav.link.gate.Gate`; see docs/link.md.
"""

from __future__ import annotations

import asyncio
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ddpi_mav.errors import LinkError, NoHeartbeatError
from ddpi_mav.link.actions import VehicleActions
from ddpi_mav.link.clock import CompanionClock, VehicleClock
from ddpi_mav.link.codec import MavlinkCodec
from ddpi_mav.link.command import CommandSender
from ddpi_mav.link.gate import Gate
from ddpi_mav.link.housekeeping import VehicleHousekeeping, own_ids
from ddpi_mav.link.receive import Listener, VehicleReceiver
from ddpi_mav.link.signing_key import load_signing_key
from ddpi_mav.link.statustext import StatusTextJoiner
from ddpi_mav.link.stream import describe_down
from ddpi_mav.link.transport import Transport, open_transport
from ddpi_mav.link.url import DEFAULT_URL, parse_url
from ddpi_mav.samples import AttitudeSample, HeartbeatSample, PositionSample


def _stderr_warning(text: str) -> None:
    import sys

    print(f"warning: {text}", file=sys.stderr, flush=True)


class TelemetryTimeout(LinkError, TimeoutError):
    """No telemetry newer than the requested vehicle time arrived in time."""


class Vehicle(VehicleActions, VehicleHousekeeping, VehicleReceiver):
    """A MAVLink autopilot seen through one endpoint (UDP, TCP, serial); build it with :meth:`connect`.

    Parameters (of :meth:`connect` and the constructor)
    ----------
    url : str
        ``udpin://HOST:PORT``, ``udpout://HOST:PORT``, ``udp://:PORT``, ``tcp://HOST:PORT``,
        ``tcpin://HOST:PORT``, ``serial:///dev/PATH[:BAUD]`` or pymavlink style (docs/link.md).
    heartbeat_timeout_s : float
        How long :meth:`connect` waits for the autopilot heartbeat (NoHeartbeatError after).
    link_loss_s : float
        Wall seconds without an autopilot heartbeat after which :attr:`link_lost` is set.
    passive : bool
        Send nothing unprompted (no heartbeats, TIMESYNC), except heartbeats on a ``udpout``
        link until the vehicle is heard (so that it learns our address).
    signing_key : bytes or path, optional
        MAVLink 2 signing key (32 bytes, or a key file, see ``signing_key.load_signing_key``).
    sysid, compid : int, optional
        The vehicle to talk to (default: the first autopilot heard; ``target_system`` is an alias).
    identity : ``"onboard"`` or ``"gcs"``
        What our HEARTBEAT says: an onboard controller (MAV_TYPE_ONBOARD_CONTROLLER, the vehicle's
        sysid, component 191) or a ground station (MAV_TYPE_GCS, 245/190). ``src_system`` and
        ``src_component`` override the ids.
    warn : callable, optional
        Receives one-line warnings (another autopilot heard...); default: stderr.
    """

    def __init__(self, url: str = DEFAULT_URL, *, link_loss_s: float = 3.0, src_system: int | None = None,
                 src_component: int | None = None, passive: bool = False, heartbeat_hz: float = 1.0,
                 timesync_hz: float = 2.0, target_system: int | None = None,
                 signing_key: bytes | str | Path | None = None, sysid: int | None = None,
                 compid: int | None = None, identity: str = "onboard",
                 warn: Callable[[str], None] | None = _stderr_warning) -> None:
        self.endpoint = parse_url(url)
        key = signing_key if isinstance(signing_key, (bytes, type(None))) else load_signing_key(signing_key)
        self.identity = identity
        wanted = sysid if sysid is not None else target_system
        self._fixed_src = src_system is not None
        src_system, src_component = own_ids(identity, wanted, src_system, src_component)
        self.codec = MavlinkCodec(src_system, src_component, signing_key=key)
        self.gate = Gate(wanted, compid, require_signed=key is not None, own=(src_system, src_component))
        self.warn = warn
        self.companion_clock = CompanionClock()
        self.link_loss_s = float(link_loss_s)
        self.passive = passive
        self.heartbeat_hz = 0.0 if passive else heartbeat_hz
        self.timesync_hz = 0.0 if passive else timesync_hz
        self.target_system = wanted
        self.clock = VehicleClock()
        self.sysid: int | None = None
        self.compid: int | None = None
        self.attitude: AttitudeSample | None = None
        self.position: PositionSample | None = None
        self.heartbeat: HeartbeatSample | None = None
        self.last_statustext = ""
        self._statustext = StatusTextJoiner()
        self.link_lost = False
        self.listener_errors: list[BaseException] = []
        self._link: Transport | None = None
        self._feed = self.codec.feed_stream if self.endpoint.stream else self.codec.feed_frames
        self._listeners: list[Listener] = []
        self._latest: dict[str, tuple[Any, int]] = {}
        self._latest_boot: dict[str, float] = {}
        self._waiters: list[tuple[float, frozenset[str] | None, asyncio.Future]] = []
        self._heard = asyncio.Event()
        self._last_hb_mono: float | None = None
        self._boot_of: dict[type, Callable[[Any], float | None]] = {}
        self._timesync_out: dict[int, int] = {}
        self._vt_last = -math.inf
        self._tasks: list[asyncio.Task] = []
        self._autopilots_warned = 0
        self.commands = CommandSender(self.codec.mav, self.send, (src_system, src_component))
        self._handlers = {"HEARTBEAT": self._on_heartbeat, "ATTITUDE": self._on_attitude,
                          "LOCAL_POSITION_NED": self._on_position, "COMMAND_ACK": self._on_ack,
                          "TIMESYNC": self._on_timesync, "STATUSTEXT": self._on_statustext}

    # -- lifecycle -------------------------------------------------------------------------------
    @classmethod
    async def connect(cls, url: str = DEFAULT_URL, heartbeat_timeout_s: float = 10.0, link_loss_s: float = 3.0,
                      **kwargs: Any) -> Vehicle:
        """Open the link and wait for the autopilot heartbeat; NoHeartbeatError/LinkError on failure."""
        vehicle = cls(url, link_loss_s=link_loss_s, **kwargs)
        await vehicle.open()
        try:
            await vehicle.wait_heartbeat(heartbeat_timeout_s)
        except BaseException:
            await vehicle.close()
            raise
        return vehicle

    async def open(self) -> None:
        """Open the transport and start the background tasks (heartbeat, TIMESYNC, link watch)."""
        self._link = await open_transport(self.endpoint, self._on_datagram, self.codec.reset_stream)
        self._tasks.append(asyncio.get_running_loop().create_task(self._housekeeping()))

    async def wait_heartbeat(self, timeout_s: float) -> None:
        """Wait until an autopilot heartbeat identified :attr:`sysid`/:attr:`compid`."""
        try:
            await asyncio.wait_for(self._heard.wait(), timeout_s)
        except asyncio.TimeoutError:
            link = self._link
            unit = "reads" if self.endpoint.stream else "datagrams"
            heard = f"{link.datagrams_received} {unit}, {self.codec.bad_frames} bad frames" if link else "nothing"
            if link is not None and self.endpoint.stream:
                heard += describe_down(link)
            raise NoHeartbeatError(f"no autopilot heartbeat on {self.endpoint.url} within {timeout_s:g} s "
                                   f"(received {heard}{self.gate.discovery_hint()}{self._signing_hint()})") from None

    def _signing_hint(self) -> str:
        stats = self.codec.signing_stats() if self.codec.mav.signing.secret_key else None
        return f"; {stats['bad']} frames signed with another key (or replayed)" if stats and stats["bad"] else ""

    async def close(self) -> None:
        """Stop the background tasks and close the transport (idempotent)."""
        for task in self._tasks:
            task.cancel()
        for task in self._tasks:
            try:
                await task
            except (asyncio.CancelledError, Exception):  # noqa: BLE001 - shutting down
                pass
        self._tasks.clear()
        if self._link is not None:
            self._link.close()
        for _after, _types, fut in self._waiters:
            if not fut.done():
                fut.set_exception(LinkError(f"link {self.endpoint.url} closed"))

    async def __aenter__(self) -> Vehicle:
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.close()

    @property
    def local_address(self) -> tuple:
        """``(host, port)`` our socket is bound to."""
        if self._link is None:
            raise LinkError("link not open")
        return self._link.local_address

    # -- state -----------------------------------------------------------------------------------
    @property
    def armed(self) -> bool:
        """Armed state from the last autopilot heartbeat."""
        return bool(self.heartbeat and self.heartbeat.armed)

    @property
    def mode(self) -> str:
        """PX4 mode name from the last autopilot heartbeat (``""`` before one)."""
        return self.heartbeat.mode if self.heartbeat else ""

    def heartbeat_age_s(self) -> float:
        """Wall seconds since the last autopilot heartbeat (inf before the first)."""
        return math.inf if self._last_hb_mono is None else time.monotonic() - self._last_hb_mono

    def latest(self, msg_name: str) -> tuple[Any, int] | None:
        """The last ``(message, t_recv_ns)`` of a type from the autopilot, or None."""
        return self._latest.get(msg_name)

    def vehicle_time_s(self, at_ns: int | None = None) -> float:
        """Best estimate of the vehicle boot time (s) now (or at host time ``at_ns``); NaN before any sample.

        Without ``at_ns`` the result never decreases between calls (until a vehicle reboot).
        """
        est = self.clock.estimate(time.time_ns() if at_ns is None else at_ns)
        if est is None:
            return math.nan
        if at_ns is None:
            est = max(est, self._vt_last)
            self._vt_last = est
        return est

    async def wait_telemetry(self, after_t_boot_s: float, timeout_s: float = 1.0,
                             msg_types: frozenset[str] | set[str] | tuple[str, ...] | None = None) -> float:
        """Wait for an autopilot message stamped later than ``after_t_boot_s``; its ``t_boot_s``.

        ``msg_types`` restricts the wait to some message names (e.g. ``{"ATTITUDE"}``). Returns at
        once if one already arrived. TelemetryTimeout after ``timeout_s`` wall seconds.
        """
        types = frozenset(msg_types) if msg_types else None
        latest = self._latest_time(types)
        if latest is not None and latest > after_t_boot_s:
            return latest
        fut = asyncio.get_running_loop().create_future()
        entry = (after_t_boot_s, types, fut)
        self._waiters.append(entry)
        try:
            return await asyncio.wait_for(fut, timeout_s)
        except asyncio.TimeoutError:
            raise TelemetryTimeout(f"no telemetry after t_boot {after_t_boot_s:.3f} s within {timeout_s:g} s "
                                   f"(last autopilot heartbeat {self.heartbeat_age_s():.1f} s ago)") from None
        finally:
            if entry in self._waiters:
                self._waiters.remove(entry)

    def _latest_time(self, types: frozenset[str] | None) -> float | None:
        if types is None:
            return self.clock.latest_t_boot_s
        times = [self._latest_boot[t] for t in types if t in self._latest_boot]
        return max(times) if times else None

    # -- sending ---------------------------------------------------------------------------------
    def send(self, msg: Any) -> bool:
        """Frame and send a pymavlink message (built with ``vehicle.codec.mav.*_encode``)."""
        if self._link is None:
            raise LinkError("link not open")
        return self._link.send(self.codec.encode(msg))

    # -- statistics ---------------------------------------------------------------------------
    def loss_stats(self) -> dict[str, Any]:
        """Per-sender received/lost/duplicates/reordered from sequence numbers, frame errors, and
        separately the vehicle's system (``vehicle``) and everything else (``others``); docs/link.md."""
        signing = self.codec.signing_stats() if self.codec.mav.signing.secret_key else None
        return self.gate.stats(self.codec.bad_frames, self.codec.unknown_frames, signing,
                               self._link.stats() if self._link else {})
