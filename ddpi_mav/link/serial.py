"""Serial connector of a :class:`~ddpi_mav.link.stream.StreamLink`: ``serial:///dev/PATH[:BAUD]`` with the
stdlib ``termios`` (raw mode, 8N1, no flow control, the given baud rate; no pyserial needed).

The device is opened when the link opens, so that a wrong path or a missing permission fails at once
(ConfigError, one line saying how to fix it); later, an unplugged USB adapter is reopened by the link.
"""

from __future__ import annotations

import asyncio
import os
import termios
import tty

from ddpi_mav.errors import ConfigError
from ddpi_mav.link.url import Endpoint, baud_constant


class SerialFile:
    """An open non-blocking tty file descriptor with the socket-like calls the stream link uses."""

    def __init__(self, fd: int) -> None:
        self.fd = fd

    def fileno(self) -> int:
        return self.fd

    def recv(self, n: int) -> bytes:
        return os.read(self.fd, n)

    def send(self, data: bytes) -> int:
        return os.write(self.fd, data)

    def close(self) -> None:
        try:
            os.close(self.fd)
        except OSError:
            pass


def open_serial(path: str, baud: int, url: str) -> SerialFile:
    """Open ``path`` raw at ``baud``; OSError from the OS is passed on (the caller words it)."""
    speed = baud_constant(baud, url)
    fd = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    try:
        if not os.isatty(fd):
            raise ConfigError(f"{path} is not a serial device (a tty) in {url!r}")
        tty.setraw(fd)
        attrs = termios.tcgetattr(fd)
        attrs[2] = (attrs[2] | termios.CLOCAL | termios.CREAD) & ~termios.CRTSCTS
        attrs[4] = attrs[5] = speed
        termios.tcsetattr(fd, termios.TCSANOW, attrs)
    except BaseException:
        os.close(fd)
        raise
    return SerialFile(fd)


class SerialPort:
    """``serial:///dev/PATH[:BAUD]``."""

    def __init__(self, endpoint: Endpoint) -> None:
        self.endpoint = endpoint

    def prepare(self) -> SerialFile:
        """Open the device now; ConfigError naming it (and the usual fix) if that fails."""
        path, url = self.endpoint.path, self.endpoint.url
        try:
            return open_serial(path, self.endpoint.baud, url)
        except FileNotFoundError:
            raise ConfigError(f"no serial device {path} ({url}); check the path "
                              "(ls /dev/serial/by-id/ /dev/ttyUSB* /dev/ttyACM* /dev/ttyAMA*)") from None
        except PermissionError:
            raise ConfigError(f"no permission to open {path} ({url}); add your user to the dialout group "
                              "(sudo usermod -aG dialout $USER, then log in again)") from None
        except OSError as error:
            raise ConfigError(f"cannot open serial device {path} ({url}): {error.strerror or error}") from None

    async def connect(self) -> SerialFile:
        """Reopen the device after it went away (OSError while it is still missing)."""
        await asyncio.sleep(0)
        try:
            return open_serial(self.endpoint.path, self.endpoint.baud, self.endpoint.url)
        except ConfigError as error:  # e.g. the path now names something that is not a tty
            raise OSError(str(error)) from None

    def local_address(self, _conn: SerialFile | None) -> tuple:
        """``(path, baud)``."""
        return self.endpoint.path, self.endpoint.baud

    def close(self) -> None:
        """Nothing held between connections."""
