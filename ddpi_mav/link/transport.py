"""The transport interface of a :class:`~ddpi_mav.link.vehicle.Vehicle` and the factory that opens one.

A transport moves bytes: ``on_data(data, addr, t_recv_ns)`` is called for everything received (a UDP
datagram, or a chunk of a TCP/serial byte stream when :attr:`Transport.stream` is True), ``send``
writes one framed message. One module per kind: ``udp`` (datagrams), ``stream`` (a reconnecting byte
stream over ``tcp`` or ``serial``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

from ddpi_mav.link.stream import StreamLink
from ddpi_mav.link.udp import DatagramHandler as DataHandler
from ddpi_mav.link.udp import UdpLink
from ddpi_mav.link.url import Endpoint


class Transport(Protocol):
    """What the vehicle needs of a link (UdpLink and StreamLink have it)."""

    endpoint: Endpoint
    stream: bool
    datagrams_received: int

    @property
    def local_address(self) -> tuple: ...

    @property
    def closed(self) -> bool: ...

    def pin_remote(self, addr: tuple) -> None: ...

    def send(self, data: bytes) -> bool: ...

    def stats(self) -> dict[str, int | None]: ...

    def close(self) -> None: ...


async def open_transport(endpoint: Endpoint, on_data: DataHandler,
                         on_reconnect: Callable[[], None] | None = None) -> Transport:
    """Open the transport of ``endpoint`` (LinkError/ConfigError naming it if that fails at once)."""
    if endpoint.transport == "udp":
        return await UdpLink.open(endpoint, on_data)
    return await StreamLink.open(endpoint, on_data, on_reconnect)
