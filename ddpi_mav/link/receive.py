"""The receive path of a :class:`~ddpi_mav.link.vehicle.Vehicle`: datagrams or stream reads -> frames -> the gate's verdict
-> the vehicle's identity, the per-message handlers (heartbeat, attitude, position, ACK, TIMESYNC, status
text), the latest message of each type with its vehicle boot time (s), the telemetry waiters and the listeners.

A mixin: it needs the vehicle's ``codec``, ``gate``, ``clock``, ``commands``, ``identity``, ``warn`` and the
state attributes it fills (``sysid``/``compid``, ``heartbeat``, ``attitude``, ``position``...). docs/link.md.
"""

from __future__ import annotations

import asyncio
import math
import time
from collections.abc import Callable
from typing import Any

from ddpi_mav.link import telemetry as tm
from ddpi_mav.link.gate import CANDIDATE, DROP
from ddpi_mav.link.message_fields import boot_time_getter
from ddpi_mav.samples import AttitudeSample, HeartbeatSample, PositionSample

Listener = Callable[[Any, int], None]


class VehicleReceiver:
    """Incoming traffic of :class:`~ddpi_mav.link.vehicle.Vehicle`."""

    codec: Any
    gate: Any
    clock: Any
    commands: Any
    endpoint: Any
    identity: str
    warn: Callable[[str], None] | None
    sysid: int | None
    compid: int | None
    attitude: AttitudeSample | None
    position: PositionSample | None
    heartbeat: HeartbeatSample | None
    last_statustext: str
    link_lost: bool
    listener_errors: list[BaseException]
    _fixed_src: bool
    _link: Any
    _feed: Callable[[bytes], list]
    _listeners: list[Listener]
    _latest: dict[str, tuple[Any, int]]
    _latest_boot: dict[str, float]
    _waiters: list[tuple[float, frozenset[str] | None, asyncio.Future]]
    _heard: asyncio.Event
    _last_hb_mono: float | None
    _boot_of: dict[type, Callable[[Any], float | None]]
    _vt_last: float
    _autopilots_warned: int
    _statustext: Any
    _handlers: dict[str, Callable[[Any, tuple[int, int], int], None]]

    # -- listeners -------------------------------------------------------------------------------
    def add_listener(self, listener: Listener) -> Listener:
        """Call ``listener(msg, t_recv_ns)`` for every decoded, non-duplicate, trusted message of the
        vehicle's system (before the vehicle is identified: of any system; see :class:`Gate`)."""
        self._listeners.append(listener)
        return listener

    def remove_listener(self, listener: Listener) -> None:
        """Stop calling a listener (no error if it is not registered)."""
        if listener in self._listeners:
            self._listeners.remove(listener)

    # -- receive path ----------------------------------------------------------------------------
    def _on_datagram(self, data: bytes, addr: tuple, t_recv_ns: int) -> None:
        gate, t_s = self.gate, time.monotonic()
        for frame in self._feed(data):
            verdict = gate.accept(frame, addr, t_s)
            if verdict == DROP:
                continue
            if verdict != CANDIDATE and self.sysid is None:
                self._identified()
            msg, src = frame.msg, (frame.sysid, frame.compid)
            if verdict != CANDIDATE:
                if gate.address is not None and self._link is not None:
                    self._link.pin_remote(gate.address)
                handler = self._handlers.get(msg._type)
                if handler is not None:
                    handler(msg, src, t_recv_ns)
                if src == gate.pinned:
                    self._on_autopilot(msg, msg._type, t_recv_ns)
            for listener in self._listeners:
                try:
                    listener(msg, t_recv_ns)
                except Exception as error:  # noqa: BLE001 - a failing listener must not stop the link
                    self.listener_errors.append(error)
                    self.remove_listener(listener)
        if self.gate.pinned is not None and len(self.gate.autopilots) != self._autopilots_warned:
            self._warn_autopilots()

    def _identified(self) -> None:
        """The gate pinned the vehicle: adopt its ids (an onboard controller takes its sysid)."""
        self.sysid, self.compid = self.gate.pinned
        if self.identity == "onboard" and not self._fixed_src:
            self.codec.mav.srcSystem = self.sysid
            self.gate.own = (self.sysid, self.codec.mav.srcComponent)
            self.commands.set_own_ids(self.gate.own)
        self._heard.set()

    def _warn_autopilots(self) -> None:
        self._autopilots_warned = len(self.gate.autopilots)
        text = self.gate.autopilots_warning(self.endpoint.url)
        if text and self.warn is not None:
            self.warn(text)

    def _on_autopilot(self, msg: Any, name: str, t_recv_ns: int) -> None:
        self._latest[name] = (msg, t_recv_ns)
        boot_of = self._boot_of.get(type(msg))
        if boot_of is None:
            boot_of = self._boot_of[type(msg)] = boot_time_getter(type(msg))
        t_boot = boot_of(msg)
        if t_boot is None:
            return
        resets = self.clock.resets
        self.clock.add_message(t_recv_ns, t_boot)
        if self.clock.resets != resets:
            self._vt_last = -math.inf
            self._latest_boot.clear()
        self._latest_boot[name] = t_boot
        if self._waiters:
            for after, types, fut in list(self._waiters):
                if t_boot > after and (types is None or name in types) and not fut.done():
                    fut.set_result(t_boot)

    def _on_heartbeat(self, msg: Any, src: tuple[int, int], t_recv_ns: int) -> None:
        if src != (self.sysid, self.compid):
            return
        self.heartbeat = tm.heartbeat_sample(msg, src, t_recv_ns)
        self._last_hb_mono = time.monotonic()
        self.link_lost = False

    def _on_attitude(self, msg: Any, src: tuple[int, int], t_recv_ns: int) -> None:
        if src == (self.sysid, self.compid):
            self.attitude = tm.attitude_sample(msg, t_recv_ns)

    def _on_position(self, msg: Any, src: tuple[int, int], t_recv_ns: int) -> None:
        if src == (self.sysid, self.compid):
            self.position = tm.position_sample(msg, t_recv_ns)

    def _on_ack(self, msg: Any, src: tuple[int, int], _t_recv_ns: int) -> None:
        self.commands.on_ack(msg, src)

    def _on_statustext(self, msg: Any, src: tuple[int, int], _t_recv_ns: int) -> None:
        if src[0] == self.sysid:
            text = self._statustext.feed(msg, src)
            if text is not None:
                self.last_statustext = text
