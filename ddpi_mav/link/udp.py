"""asyncio UDP transport for MAVLink: datagrams in (host-stamped), datagrams out.

``udpin`` binds the endpoint and replies to whoever sent the last datagram (like pymavlink's
``udpin:`` and MAVSDK's ``udpin://``); ``udpout`` binds an ephemeral port and sends to the
endpoint. Every received datagram is stamped with ``time.time_ns()`` on arrival.
"""

from __future__ import annotations

import asyncio
import socket
import time
from collections.abc import Callable

from ddpi_mav.errors import LinkError
from ddpi_mav.link.url import Endpoint

DatagramHandler = Callable[[bytes, tuple, int], None]
RECV_BUFFER_BYTES = 4 * 1024 * 1024


class UdpLink(asyncio.DatagramProtocol):
    """One UDP socket; use :meth:`open`. ``on_datagram(data, addr, t_recv_ns)`` is called per datagram."""

    def __init__(self, endpoint: Endpoint, on_datagram: DatagramHandler) -> None:
        self.endpoint = endpoint
        self.on_datagram = on_datagram
        self.remote: tuple | None = endpoint.address if endpoint.direction == "out" else None
        self.transport: asyncio.DatagramTransport | None = None
        self.datagrams_received = 0
        self.datagrams_sent = 0
        self.send_errors = 0
        self.unsent = 0   # datagrams dropped because no peer is known yet (udpin before any packet)
        self.closed = asyncio.Event()

    @classmethod
    async def open(cls, endpoint: Endpoint, on_datagram: DatagramHandler) -> UdpLink:
        """Bind the socket; LinkError (naming the address) if that fails."""
        sock = _make_socket(endpoint)
        link = cls(endpoint, on_datagram)
        loop = asyncio.get_running_loop()
        await loop.create_datagram_endpoint(lambda: link, sock=sock)
        return link

    @property
    def local_address(self) -> tuple:
        """``(host, port)`` actually bound."""
        assert self.transport is not None
        return self.transport.get_extra_info("sockname")[:2]

    # -- asyncio.DatagramProtocol ----------------------------------------------------------------
    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        self.transport = transport  # type: ignore[assignment]

    def datagram_received(self, data: bytes, addr: tuple) -> None:
        t_recv_ns = time.time_ns()
        self.datagrams_received += 1
        if self.endpoint.direction == "in":
            self.remote = addr
        self.on_datagram(data, addr, t_recv_ns)

    def error_received(self, exc: Exception) -> None:
        self.send_errors += 1  # e.g. ICMP port unreachable from a peer not up yet

    def connection_lost(self, exc: Exception | None) -> None:
        self.closed.set()

    # -- sending ---------------------------------------------------------------------------------
    def send(self, data: bytes) -> bool:
        """Send one datagram to the peer; False (and counted) if no peer is known or it failed."""
        if self.transport is None or self.transport.is_closing():
            return False
        if self.remote is None:
            self.unsent += 1
            return False
        try:
            self.transport.sendto(data, self.remote)
        except OSError:
            self.send_errors += 1
            return False
        self.datagrams_sent += 1
        return True

    def close(self) -> None:
        """Close the socket (idempotent)."""
        if self.transport is not None and not self.transport.is_closing():
            self.transport.close()


def _make_socket(endpoint: Endpoint) -> socket.socket:
    host, port = endpoint.address
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_DGRAM)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECV_BUFFER_BYTES)
        if endpoint.direction == "in":
            sock.bind((host, port))
        else:
            sock.bind((_local_for(host, family), 0))
        sock.setblocking(False)
    except OSError as error:
        sock.close()
        where = f"{host}:{port}" if endpoint.direction == "in" else "an ephemeral port"
        raise LinkError(f"cannot bind UDP {where} for {endpoint.url}: {error.strerror or error}") from None
    return sock


def _local_for(remote_host: str, family: int) -> str:
    """Bind address for a sending socket: loopback when the peer is on loopback, else any."""
    if remote_host in ("localhost", "::1") or remote_host.startswith("127."):
        return "::1" if family == socket.AF_INET6 else "127.0.0.1"
    return "::" if family == socket.AF_INET6 else "0.0.0.0"
