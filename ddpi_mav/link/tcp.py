"""TCP connectors of a :class:`~ddpi_mav.link.stream.StreamLink`: ``tcp://`` connects, ``tcpin://`` listens.

``tcpin`` binds its address when the link opens (LinkError naming it if that fails) and serves one
client at a time: the next connection is accepted when the current one has closed. ``tcp`` connects
(and reconnects) in the background; a refused connection is retried by the link.
"""

from __future__ import annotations

import asyncio
import socket

from ddpi_mav.errors import LinkError
from ddpi_mav.link.url import Endpoint

CONNECT_TIMEOUT_S = 2.0


def _tuned(sock: socket.socket) -> socket.socket:
    sock.setblocking(False)
    sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)  # a set-point is one small frame: no Nagle delay
    return sock


class TcpClient:
    """``tcp://HOST:PORT``: connect to a server (mavlink-router, MAVProxy, a SITL)."""

    def __init__(self, endpoint: Endpoint) -> None:
        self.endpoint = endpoint

    def prepare(self) -> None:
        """Nothing is opened before the first connect (a refused connect is retried)."""
        return None

    async def connect(self) -> socket.socket:
        """A connected non-blocking socket; OSError if refused or timed out."""
        host, port = self.endpoint.address
        loop = asyncio.get_running_loop()
        infos = await loop.getaddrinfo(host, port, type=socket.SOCK_STREAM)
        family, kind, proto, _name, addr = infos[0]
        sock = socket.socket(family, kind, proto)
        sock.setblocking(False)
        try:
            await asyncio.wait_for(loop.sock_connect(sock, addr), CONNECT_TIMEOUT_S)
        except asyncio.TimeoutError:
            sock.close()
            raise OSError(f"connect to {host}:{port} timed out") from None
        except BaseException:
            sock.close()
            raise
        return _tuned(sock)

    def local_address(self, conn: socket.socket | None) -> tuple:
        """Our ``(host, port)`` while connected, else the server's."""
        return conn.getsockname()[:2] if conn is not None else self.endpoint.address

    def close(self) -> None:
        """Nothing held between connections."""


class TcpServer:
    """``tcpin://HOST:PORT``: listen and serve one client at a time."""

    def __init__(self, endpoint: Endpoint) -> None:
        self.endpoint = endpoint
        host, port = endpoint.address
        family = socket.AF_INET6 if ":" in host else socket.AF_INET
        self.sock = socket.socket(family, socket.SOCK_STREAM)
        try:
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            self.sock.bind((host, port))
            self.sock.listen(1)
            self.sock.setblocking(False)
        except OSError as error:
            self.sock.close()
            raise LinkError(f"cannot listen on TCP {host}:{port} for {endpoint.url}: "
                            f"{error.strerror or error}") from None

    def prepare(self) -> None:
        """Listening already; the first client is accepted in the background."""
        return None

    async def connect(self) -> socket.socket:
        """The next client (waits for one)."""
        conn, _addr = await asyncio.get_running_loop().sock_accept(self.sock)
        return _tuned(conn)

    def local_address(self, _conn: socket.socket | None) -> tuple:
        """The listening ``(host, port)`` (the bound port when 0 was asked for)."""
        return self.sock.getsockname()[:2]

    def close(self) -> None:
        """Stop listening."""
        self.sock.close()
