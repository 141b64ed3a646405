"""Byte-stream links of the stub beside its UDP socket: a TCP listener (one client at a time) and a serial tty.

The stub's codec parses one datagram at a time, so a stream is cut into whole MAVLink frames first
(:func:`split_frames`: by the length in each header; bytes before a frame start are skipped, a
partial frame waits for the rest). Frames go to the connected client only; what the OS cannot take
at once waits in a buffer of at most ``MAX_PENDING`` bytes (beyond it frames are dropped and counted).
A serial device that fails (EIO: the other end of a pseudo-terminal closed) is reopened at most once a
second; a TCP client that leaves makes room for the next one.
"""

from __future__ import annotations

import os
import socket
import termios
import tty

from sitl_stub.link import Address, LinkStats
from sitl_stub.params import ConfigError

_V1, _V2 = 0xFE, 0xFD
MAX_PENDING = 256 * 1024
READ_BYTES = 65536
REOPEN_S = 1.0


def split_frames(buf: bytes) -> tuple[bytes, bytes]:
    """(the whole frames at the start of ``buf`` joined, the rest): garbage before a start byte is dropped."""
    pos, n, out = 0, len(buf), []
    while pos < n:
        magic = buf[pos]
        if magic not in (_V1, _V2):
            starts = [i for i in (buf.find(b"\xfd", pos), buf.find(b"\xfe", pos)) if i >= 0]
            pos = min(starts) if starts else n
            continue
        if pos + 3 > n:
            break
        length = buf[pos + 1]
        end = pos + (12 + length + (13 if buf[pos + 2] & 1 else 0) if magic == _V2 else 8 + length)
        if end > n:
            break
        out.append(buf[pos:end])
        pos = end
    return b"".join(out), buf[pos:]


class _ByteStream:
    """The connected end: reads cut into frames, buffered non-blocking writes."""

    kind = "stream"

    def __init__(self) -> None:
        self.conn: int | socket.socket | None = None
        self.stats = LinkStats()
        self.connects = 0
        self._rx = b""
        self._tx = bytearray()

    # subclasses: _read(n), _write(data), _close_conn(), fds(), on_readable(fd)
    def recv(self) -> list[tuple[bytes, Address]]:
        """Whole frames waiting on the connection (one chunk), as ``(data, peer)`` like ``UdpLink.recv``."""
        if self.conn is None:
            return []
        try:
            data = self._read(READ_BYTES)
        except (BlockingIOError, InterruptedError):
            return []
        except OSError:
            self.disconnect()
            return []
        if not data:
            self.disconnect()
            return []
        self.stats.rx_datagrams += 1
        frames, self._rx = split_frames(self._rx + data)
        return [(frames, self.peer)] if frames else []

    def heard(self, _addr: Address, _wall_s: float) -> None:
        """A stream has one peer: nothing to remember."""

    def send(self, frames: list[bytes], _wall_s: float) -> None:
        """Write frames to the client (dropped, counted, while none is connected or the buffer is full)."""
        if not frames:
            return
        data = b"".join(frames)
        if self.conn is None or len(self._tx) + len(data) > MAX_PENDING:
            self.stats.tx_dropped += 1
            return
        self._tx += data
        self.flush()

    def flush(self) -> None:
        """Write as much of the buffer as the OS takes now."""
        while self._tx and self.conn is not None:
            try:
                sent = self._write(bytes(self._tx))
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                self.stats.tx_errors += 1
                self.disconnect()
                return
            del self._tx[:sent]
            self.stats.tx_datagrams += 1

    def disconnect(self) -> None:
        """Close the connected end (the listener or device path stays)."""
        if self.conn is not None:
            self._close_conn()
            self.conn = None
        self._rx, self._tx = b"", bytearray()

    @property
    def peers(self) -> dict:
        return {self.peer: 0.0} if self.conn is not None else {}


class TcpListenLink(_ByteStream):
    """``--tcp HOST:PORT``: listen; serve one client at a time (a second one waits in the backlog)."""

    kind = "tcp"

    def __init__(self, bind: Address) -> None:
        super().__init__()
        self.listener = socket.socket(socket.AF_INET6 if ":" in bind[0] else socket.AF_INET, socket.SOCK_STREAM)
        try:
            self.listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            self.listener.bind(bind)
            self.listener.listen(1)
        except OSError as exc:
            self.listener.close()
            raise ConfigError(f"cannot listen on TCP {bind[0]}:{bind[1]}: {exc}") from exc
        self.listener.setblocking(False)
        self.address: Address = self.listener.getsockname()[:2]
        self.peer: Address = ("", 0)

    def fds(self) -> list:
        return [self.listener if self.conn is None else self.conn]

    def poll(self, _wall_s: float) -> None:
        """Accept a waiting client when none is connected."""
        if self.conn is not None:
            return
        try:
            conn, addr = self.listener.accept()
        except (BlockingIOError, InterruptedError):
            return
        conn.setblocking(False)
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.conn, self.peer = conn, addr[:2]
        self.connects += 1

    def _read(self, n: int) -> bytes:
        return self.conn.recv(n)  # type: ignore[union-attr]

    def _write(self, data: bytes) -> int:
        return self.conn.send(data)  # type: ignore[union-attr]

    def _close_conn(self) -> None:
        self.conn.close()  # type: ignore[union-attr]

    def describe(self) -> str:
        return f"tcp {self.address[0]}:{self.address[1]} (one client at a time)"

    def close(self) -> None:
        self.disconnect()
        self.listener.close()


class SerialLink(_ByteStream):
    """``--serial PATH``: a tty (a UART, or one end of a pseudo-terminal) opened raw."""

    kind = "serial"

    def __init__(self, path: str) -> None:
        super().__init__()
        self.path = path
        self.peer = (path, 0)
        self._retry_at = 0.0
        try:
            self._open()
        except OSError as exc:
            raise ConfigError(f"cannot open serial device {path}: {exc.strerror or exc}") from exc

    def _open(self) -> None:
        fd = os.open(self.path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        if not os.isatty(fd):
            os.close(fd)
            raise ConfigError(f"{self.path} is not a tty")
        tty.setraw(fd, termios.TCSANOW)
        self.conn = fd
        self.connects += 1

    def fds(self) -> list:
        return [self.conn] if self.conn is not None else []

    def poll(self, wall_s: float) -> None:
        """Reopen the device (at most once per REOPEN_S) after it failed."""
        if self.conn is None and wall_s >= self._retry_at:
            self._retry_at = wall_s + REOPEN_S
            try:
                self._open()
            except (OSError, ConfigError):
                pass

    def _read(self, n: int) -> bytes:
        return os.read(self.conn, n)  # type: ignore[arg-type]

    def _write(self, data: bytes) -> int:
        return os.write(self.conn, data)  # type: ignore[arg-type]

    def _close_conn(self) -> None:
        os.close(self.conn)  # type: ignore[arg-type]

    def describe(self) -> str:
        return f"serial {self.path}"

    def close(self) -> None:
        self.disconnect()
