"""asyncio UDP transport for MAVLink: datagrams in (host-stamped), datagrams out.

``udpin`` binds the endpoint and sends only to the address its owner *pins* (:meth:`UdpLink.pin_remote`:
the vehicle pins the address its valid frames come from); until then nothing is sent. A datagram
from anywhere else never moves the reply address (unlike pymavlink's ``udpin:``, which follows any
sender). ``udpout`` binds an ephemeral port and sends to the endpoint. Every received datagram is
stamped with ``time.time_ns()`` on arrival.

A datagram longer than :data:`MAX_DATAGRAM_BYTES` is dropped unread (counted in ``oversized``):
PX4 packs frames into a transmit buffer of ``MAVLINK_MAX_PACKET_LEN`` = 280 bytes per datagram
(``mavlink_main.h`` ``_buf``) and reads into 1,600 bytes, so 2,048 leaves room for routers that
pack an Ethernet MTU. On Linux the kernel's receive-queue drops are read from ``SO_RXQ_OVFL``
ancillary data (``os_dropped``; None where the OS does not report them).

The socket is registered with the event loop's reader callback and drained (up to
``RECV_BATCH`` datagrams) on each wake-up, instead of asyncio's one-datagram-per-wake-up
``DatagramProtocol``: at thousands of datagrams per second that halves the CPU per message.
"""

from __future__ import annotations

import asyncio
import socket
import struct
import sys
import time
from collections.abc import Callable

from ddpi_mav.errors import LinkError
from ddpi_mav.link.url import Endpoint

DatagramHandler = Callable[[bytes, tuple, int], None]
RECV_BUFFER_BYTES = 4 * 1024 * 1024
RECV_BATCH = 256
MAX_DATAGRAM_BYTES = 2048  #: longer datagrams cannot be MAVLink traffic from PX4: dropped unread
_SO_RXQ_OVFL = getattr(socket, "SO_RXQ_OVFL", 40 if sys.platform.startswith("linux") else None)
_CMSG_SPACE = socket.CMSG_SPACE(4)


class UdpLink:
    """One non-blocking UDP socket on the running loop; use :meth:`open`.

    ``on_datagram(data, addr, t_recv_ns)`` is called for every datagram, in arrival order.
    """

    def __init__(self, endpoint: Endpoint, on_datagram: DatagramHandler, sock: socket.socket) -> None:
        self.endpoint = endpoint
        self.on_datagram = on_datagram
        self.sock = sock
        self.remote: tuple | None = endpoint.address if endpoint.direction == "out" else None
        self.datagrams_received = 0
        self.datagrams_sent = 0
        self.send_errors = 0
        self.unsent = 0   # datagrams not sent because no peer is known yet (udpin before the vehicle is pinned)
        self.oversized = 0     # datagrams longer than MAX_DATAGRAM_BYTES, dropped unread
        self.from_others = 0   # datagrams from an address other than the pinned remote
        self.remote_changes = 0
        self._ovfl = _enable_rxq_ovfl(sock)
        #: kernel receive-queue drops (SO_RXQ_OVFL, cumulative; reported only once non-zero); None if unknown
        self.os_dropped: int | None = 0 if self._ovfl else None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._closed = False

    @classmethod
    async def open(cls, endpoint: Endpoint, on_datagram: DatagramHandler) -> UdpLink:
        """Bind the socket and start reading; LinkError (naming the address) if binding fails."""
        link = cls(endpoint, on_datagram, _make_socket(endpoint))
        if endpoint.direction == "out":
            link.remote = _resolve(endpoint, link.sock.family)
        link._loop = asyncio.get_running_loop()
        link._loop.add_reader(link.sock.fileno(), link._drain)
        return link

    @property
    def local_address(self) -> tuple:
        """``(host, port)`` actually bound."""
        return self.sock.getsockname()[:2]

    @property
    def closed(self) -> bool:
        """True once :meth:`close` ran."""
        return self._closed

    def pin_remote(self, addr: tuple) -> None:
        """Send to ``addr`` from now on (``udpin``; the owner calls it for the vehicle's address)."""
        if self.endpoint.direction == "in" and addr != self.remote:
            if self.remote is not None:
                self.remote_changes += 1
            self.remote = addr

    def stats(self) -> dict[str, int | None]:
        """Datagram counters of the socket."""
        return {"datagrams": self.datagrams_received, "sent": self.datagrams_sent, "unsent": self.unsent,
                "send_errors": self.send_errors, "oversized": self.oversized, "os_dropped": self.os_dropped,
                "from_others": self.from_others, "remote_changes": self.remote_changes}

    def _drain(self) -> None:
        recv, handle, ovfl = self.sock.recvmsg, self.on_datagram, self._ovfl
        anc = _CMSG_SPACE if ovfl else 0
        for _ in range(RECV_BATCH):
            try:
                data, ancdata, flags, addr = recv(MAX_DATAGRAM_BYTES + 1, anc)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:  # e.g. ICMP port unreachable reported on a later recv
                self.send_errors += 1
                return
            self.datagrams_received += 1
            if ancdata:
                self._read_drops(ancdata)
            if self.remote is not None and addr != self.remote:
                self.from_others += 1
            if len(data) > MAX_DATAGRAM_BYTES or flags & socket.MSG_TRUNC:
                self.oversized += 1
                continue
            handle(data, addr, time.time_ns())

    def _read_drops(self, ancdata: list) -> None:
        for level, kind, value in ancdata:
            if level == socket.SOL_SOCKET and kind == _SO_RXQ_OVFL and len(value) >= 4:
                self.os_dropped = struct.unpack("=I", value[:4])[0]

    def send(self, data: bytes) -> bool:
        """Send one datagram to the peer; False (and counted) if no peer is known or it failed."""
        if self._closed:
            return False
        if self.remote is None:
            self.unsent += 1
            return False
        try:
            self.sock.sendto(data, self.remote)
        except OSError:
            self.send_errors += 1
            return False
        self.datagrams_sent += 1
        return True

    def close(self) -> None:
        """Stop reading and close the socket (idempotent)."""
        if self._closed:
            return
        self._closed = True
        if self._loop is not None and not self._loop.is_closed():
            self._loop.remove_reader(self.sock.fileno())
        self.sock.close()


def _enable_rxq_ovfl(sock: socket.socket) -> bool:
    """Ask the kernel for its receive-queue drop counter (Linux); False where unsupported."""
    if _SO_RXQ_OVFL is None:
        return False
    try:
        sock.setsockopt(socket.SOL_SOCKET, _SO_RXQ_OVFL, 1)
    except OSError:
        return False
    return True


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


def _resolve(endpoint: Endpoint, family: int) -> tuple:
    """The peer address of a ``udpout`` endpoint, resolved once (LinkError if the name is unknown)."""
    try:
        infos = socket.getaddrinfo(endpoint.host, endpoint.port, family, socket.SOCK_DGRAM)
    except OSError as error:
        raise LinkError(f"cannot resolve {endpoint.host!r} for {endpoint.url}: {error.strerror or error}") from None
    return infos[0][4]
