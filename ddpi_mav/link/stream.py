"""A byte-stream link (TCP client or server, serial port) on the running loop that reconnects when it drops.

Reads are handed on as they arrive (frames may be split across them: the codec's ``feed_stream``
reassembles). When the peer closes or the device goes away (EOF, ECONNRESET, EIO on an unplugged
USB adapter) the connection is closed and reopened in the background, retrying after
:data:`RETRY_FIRST_S`, doubling up to :data:`RETRY_MAX_S`; the vehicle's heartbeat watchdog sets
``link_lost`` if it stays down longer than ``link_loss_s``. Writes that the OS cannot take at once
wait in a buffer of at most :data:`MAX_PENDING_BYTES` (beyond it, and while disconnected, messages
are dropped and counted in ``unsent``). Every read is stamped with ``time.time_ns()``.
"""

from __future__ import annotations

import asyncio
import os
import time
from collections.abc import Callable

from ddpi_mav.link.udp import DatagramHandler as DataHandler
from ddpi_mav.link.serial import SerialPort
from ddpi_mav.link.tcp import TcpClient, TcpServer
from ddpi_mav.link.url import Endpoint

RETRY_FIRST_S = 0.1
RETRY_MAX_S = 2.0
READ_BYTES = 65536
MAX_PENDING_BYTES = 64 * 1024


def _reason(error: OSError) -> str:
    """The OS's words for an error ("Connection refused"), else its text."""
    return os.strerror(error.errno) if error.errno else str(error)


def _connector(endpoint: Endpoint) -> TcpClient | TcpServer | SerialPort:
    """The connector of a stream endpoint: prepare(), await connect(), local_address(conn), close()."""
    if endpoint.transport == "tcp":
        return TcpServer(endpoint) if endpoint.direction == "in" else TcpClient(endpoint)
    return SerialPort(endpoint)


class StreamLink:
    """One reconnecting byte stream; use :meth:`open`. ``on_data(chunk, addr, t_recv_ns)`` gets every read."""

    stream = True

    def __init__(self, endpoint: Endpoint, on_data: DataHandler, connector,
                 on_reconnect: Callable[[], None] | None = None) -> None:
        self.endpoint = endpoint
        self.on_data = on_data
        self.on_reconnect = on_reconnect
        self.connector = connector
        #: the ``addr`` handed to ``on_data``: one per link (a stream has one peer, no reply address to pin)
        self.peer: tuple = (endpoint.path, endpoint.baud) if endpoint.transport == "serial" else endpoint.address
        self.conn = None
        self.datagrams_received = 0   # reads (named like UdpLink's counter)
        self.bytes_received = 0
        self.datagrams_sent = 0
        self.send_errors = 0
        self.unsent = 0
        self.connects = 0
        self.drops = 0
        self.last_error = ""
        self._pending = bytearray()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._task: asyncio.Task | None = None
        self._closed = False

    @classmethod
    async def open(cls, endpoint: Endpoint, on_data: DataHandler,
                   on_reconnect: Callable[[], None] | None = None) -> StreamLink:
        """Prepare the connector (LinkError/ConfigError at once for a bad device or address) and connect
        in the background."""
        connector = _connector(endpoint)
        link = cls(endpoint, on_data, connector, on_reconnect)
        link._loop = asyncio.get_running_loop()
        first = connector.prepare()   # serial: opened now so that a wrong path fails here
        if first is not None:
            link._attach(first)
        link._task = link._loop.create_task(link._keep_connected())
        return link

    @property
    def local_address(self) -> tuple:
        """Our end: the bound/listening ``(host, port)``, or ``(path, baud)`` of a serial port."""
        return self.connector.local_address(self.conn)

    @property
    def closed(self) -> bool:
        """True once :meth:`close` ran."""
        return self._closed

    @property
    def connected(self) -> bool:
        """True while a connection is up."""
        return self.conn is not None

    def pin_remote(self, addr: tuple) -> None:
        """Nothing to do: a stream has one peer."""

    def stats(self) -> dict[str, int | None]:
        """Counters of the stream (reads, sends, drops and reconnects)."""
        return {"datagrams": self.datagrams_received, "bytes": self.bytes_received, "sent": self.datagrams_sent,
                "unsent": self.unsent, "send_errors": self.send_errors, "connects": self.connects,
                "disconnects": self.drops}

    # -- connection ------------------------------------------------------------------------------
    async def _keep_connected(self) -> None:
        delay = RETRY_FIRST_S
        while not self._closed:
            if self.conn is not None:
                await asyncio.sleep(0.05)
                continue
            try:
                conn = await self.connector.connect()
            except OSError as error:
                self.last_error = _reason(error)
                await asyncio.sleep(delay)
                delay = min(2 * delay, RETRY_MAX_S)
                continue
            delay = RETRY_FIRST_S
            if self._closed:
                conn.close()
                return
            if self.connects and self.on_reconnect is not None:
                self.on_reconnect()
            self._attach(conn)

    def _attach(self, conn) -> None:
        self.conn = conn
        self.connects += 1
        self._pending.clear()
        self._loop.add_reader(conn.fileno(), self._on_readable)

    def _drop(self, reason: str, count: bool = True) -> None:
        conn, self.conn = self.conn, None
        if conn is None:
            return
        self.drops += count
        self.last_error = reason
        self._pending.clear()
        if self._loop is not None and not self._loop.is_closed():
            self._loop.remove_reader(conn.fileno())
            self._loop.remove_writer(conn.fileno())
        conn.close()

    # -- data ------------------------------------------------------------------------------------
    def _on_readable(self) -> None:
        conn = self.conn
        if conn is None:
            return
        try:
            data = conn.recv(READ_BYTES)
        except (BlockingIOError, InterruptedError):
            return
        except OSError as error:  # ECONNRESET, EIO (device gone)
            self._drop(_reason(error))
            return
        if not data:
            self._drop("closed by the peer")
            return
        self.datagrams_received += 1
        self.bytes_received += len(data)
        self.on_data(data, self.peer, time.time_ns())

    def send(self, data: bytes) -> bool:
        """Write one message; False (and counted) while disconnected or when the OS buffer is full."""
        conn = self.conn
        if self._closed or conn is None or len(self._pending) + len(data) > MAX_PENDING_BYTES:
            self.unsent += 1
            return False
        if self._pending:
            self._pending += data
            self.datagrams_sent += 1
            return True
        try:
            sent = conn.send(data)
        except (BlockingIOError, InterruptedError):
            sent = 0
        except OSError as error:
            self.send_errors += 1
            self._drop(_reason(error))
            return False
        if sent < len(data):
            self._pending += data[sent:]
            self._loop.add_writer(conn.fileno(), self._flush)
        self.datagrams_sent += 1
        return True

    def _flush(self) -> None:
        conn = self.conn
        if conn is None:
            return
        try:
            sent = conn.send(bytes(self._pending))
        except (BlockingIOError, InterruptedError):
            return
        except OSError as error:
            self.send_errors += 1
            self._drop(_reason(error))
            return
        del self._pending[:sent]
        if not self._pending:
            self._loop.remove_writer(conn.fileno())

    def close(self) -> None:
        """Stop reconnecting and close the connection (idempotent)."""
        if self._closed:
            return
        self._closed = True
        if self._task is not None:
            self._task.cancel()
        self._drop("closed", count=False)
        self.connector.close()


def describe_down(link: StreamLink) -> str:
    """Why nothing is heard on a stream, for an error message ("" while connected)."""
    if link.conn is not None:
        return ""
    return f"; not connected ({link.last_error})" if link.last_error else "; not connected yet"

