"""Connection URLs in pymavlink (``udpin:0.0.0.0:14540``) and MAVSDK (``udpin://0.0.0.0:14540``) styles.

UDP: ``udpin`` binds ``host:port`` and replies to whoever the vehicle's frames come from; ``udpout``
sends to ``host:port`` from an ephemeral port; ``udp://`` (MAVSDK legacy) means *in* (empty host =
0.0.0.0). Byte streams: ``tcp://HOST:PORT`` connects to a TCP server (mavlink-router, MAVProxy, a
SITL), ``tcpin://HOST:PORT`` listens for one client (empty host = 127.0.0.1), ``serial:///dev/PATH[:BAUD]``
opens a serial device (default :data:`DEFAULT_BAUD`). Anything else is a
:class:`~ddpi_mav.errors.ConfigError` in one line that says how to fix it.
"""

from __future__ import annotations

import ipaddress
import re
import termios
from dataclasses import dataclass

from ddpi_mav.errors import ConfigError

DEFAULT_URL = "udpin://127.0.0.1:14540"
DEFAULT_BAUD = 57600  #: serial default, as MAVSDK and PX4's TELEM ports
_URL = re.compile(r"^(?P<scheme>[A-Za-z0-9]+):(?://)?(?P<host>\[[^\]]*\]|[^:/]*):(?P<port>\d{1,5})/?$")
_SERIAL = re.compile(r"^serial:(?://)?(?P<path>/[^:]*)(?::(?P<baud>[^:]*))?$", re.IGNORECASE)
#: scheme -> (transport, direction)
_SCHEMES = {"udpin": ("udp", "in"), "udpout": ("udp", "out"), "udp": ("udp", "in"),
            "tcp": ("tcp", "out"), "tcpin": ("tcp", "in"), "serial": ("serial", "out")}
_FORMS = "use udpin://HOST:PORT, udpout://HOST:PORT, udp://:PORT, tcp://HOST:PORT, tcpin://HOST:PORT or serial:///dev/PATH[:BAUD]"


@dataclass(frozen=True)
class Endpoint:
    """A parsed endpoint: ``direction`` ``"in"`` (bind/listen) or ``"out"`` (send to/connect), host, port.

    ``transport`` is ``"udp"``, ``"tcp"`` or ``"serial"``; a serial endpoint has ``path`` and ``baud``
    (bits per second) and no host/port.
    """

    direction: str
    host: str
    port: int
    url: str
    transport: str = "udp"
    path: str = ""
    baud: int = 0

    @property
    def address(self) -> tuple[str, int]:
        """``(host, port)`` for socket calls."""
        return self.host, self.port

    @property
    def stream(self) -> bool:
        """True for byte-stream transports (TCP, serial): frames may span reads."""
        return self.transport != "udp"


def parse_url(url: str) -> Endpoint:
    """Parse a connection URL; ConfigError naming the URL for anything not understood."""
    text = url.strip()
    if text.lower().startswith("serial:"):
        return _parse_serial(text, url)
    match = _URL.match(text)
    if not match:
        scheme = text.split(":", 1)[0] if ":" in text else ""
        if scheme and scheme.lower() not in _SCHEMES:
            raise ConfigError(f"unknown connection URL scheme {scheme!r} in {url!r}; {_FORMS}")
        raise ConfigError(f"cannot parse connection URL {url!r}; "
                          "expected e.g. udpin://127.0.0.1:14540, tcp://127.0.0.1:5760 or serial:///dev/ttyAMA0:921600")
    scheme = match["scheme"].lower()
    if scheme not in _SCHEMES:
        raise ConfigError(f"unknown connection URL scheme {match['scheme']!r} in {url!r}; {_FORMS}")
    transport, direction = _SCHEMES[scheme]
    host = match["host"].strip("[]")
    port = int(match["port"])
    name = f"{transport.upper()} port"
    if port > 65535 or (direction == "out" and port == 0):
        raise ConfigError(f"invalid {name} {port} in {url!r} (1..65535)")
    if not host:
        if direction == "out":
            raise ConfigError(f"{scheme} needs a host in {url!r}, e.g. {scheme}://127.0.0.1:{port}")
        host = "0.0.0.0" if transport == "udp" else "127.0.0.1"
    if direction == "out" and host in ("0.0.0.0", "::"):
        raise ConfigError(f"{scheme} cannot send to the wildcard address in {url!r}")
    _check_host(host, url)
    return Endpoint(direction, host, port, text, transport)


def _parse_serial(text: str, url: str) -> Endpoint:
    match = _SERIAL.match(text)
    if not match or not match["path"].strip("/"):
        raise ConfigError(f"cannot parse serial URL {url!r}; expected serial:///dev/PATH[:BAUD], "
                          "e.g. serial:///dev/ttyAMA0:921600")
    baud_text = match["baud"]
    if baud_text is None:
        baud = DEFAULT_BAUD
    elif not baud_text.isdigit() or int(baud_text) == 0:
        raise ConfigError(f"serial baud rate must be a positive integer in {url!r} (got {baud_text!r}); "
                          f"e.g. serial://{match['path']}:921600, or leave it out for {DEFAULT_BAUD}")
    else:
        baud = int(baud_text)
    baud_constant(baud, url)  # ConfigError for a rate the OS cannot set
    return Endpoint("out", "", 0, text, "serial", match["path"], baud)


def baud_constant(baud: int, url: str) -> int:
    """termios speed constant of ``baud`` bit/s; ConfigError listing the nearest supported ones."""
    speed = getattr(termios, f"B{baud}", None)
    if speed is None:
        common = [b for b in (9600, 19200, 38400, 57600, 115200, 230400, 460800, 921600, 1500000)
                  if hasattr(termios, f"B{b}")]
        raise ConfigError(f"serial baud rate {baud} is not supported in {url!r}; "
                          f"use one of {', '.join(map(str, common))}")
    return speed


def _check_host(host: str, url: str) -> None:
    try:
        ipaddress.ip_address(host)
        return
    except ValueError:
        pass
    if host != "localhost" and not re.fullmatch(r"[A-Za-z0-9.-]+", host):
        raise ConfigError(f"invalid host {host!r} in {url!r}")
