"""Connection URLs in pymavlink (``udpin:0.0.0.0:14540``) and MAVSDK (``udpin://0.0.0.0:14540``) styles.

``udpin`` binds ``host:port`` and replies to whoever sent last; ``udpout`` sends to ``host:port``
from an ephemeral port; ``udp://`` (MAVSDK legacy) means *in* (empty host = 0.0.0.0). Anything
else is a :class:`~ddpi_mav.errors.ConfigError`.
"""

from __future__ import annotations

import ipaddress
import re
from dataclasses import dataclass

from ddpi_mav.errors import ConfigError

DEFAULT_URL = "udpin://127.0.0.1:14540"
_URL = re.compile(r"^(?P<scheme>[A-Za-z0-9]+):(?://)?(?P<host>\[[^\]]*\]|[^:/]*):(?P<port>\d{1,5})/?$")
_SCHEMES = {"udpin": "in", "udpout": "out", "udp": "in"}


@dataclass(frozen=True)
class Endpoint:
    """A parsed UDP endpoint: ``direction`` ``"in"`` (bind) or ``"out"`` (send to), host, port."""

    direction: str
    host: str
    port: int
    url: str

    @property
    def address(self) -> tuple[str, int]:
        """``(host, port)`` for socket calls."""
        return self.host, self.port


def parse_url(url: str) -> Endpoint:
    """Parse a connection URL; ConfigError naming the URL for anything not understood."""
    text = url.strip()
    match = _URL.match(text)
    if not match:
        scheme = text.split(":", 1)[0] if ":" in text else ""
        if scheme and scheme.lower() not in _SCHEMES:
            raise ConfigError(f"unknown connection URL scheme {scheme!r} in {url!r}; "
                              "use udpin://HOST:PORT, udpout://HOST:PORT or udp://:PORT")
        raise ConfigError(f"cannot parse connection URL {url!r}; "
                          "expected e.g. udpin://127.0.0.1:14540 or udpout:127.0.0.1:14580")
    scheme = match["scheme"].lower()
    if scheme not in _SCHEMES:
        raise ConfigError(f"unknown connection URL scheme {match['scheme']!r} in {url!r}; "
                          "use udpin://HOST:PORT, udpout://HOST:PORT or udp://:PORT")
    direction = _SCHEMES[scheme]
    host = match["host"].strip("[]")
    port = int(match["port"])
    if port > 65535 or (direction == "out" and port == 0):
        raise ConfigError(f"invalid UDP port {port} in {url!r}")
    if not host:
        if direction == "out":
            raise ConfigError(f"udpout needs a host in {url!r}")
        host = "0.0.0.0"
    if direction == "out" and host in ("0.0.0.0", "::"):
        raise ConfigError(f"udpout cannot send to the wildcard address in {url!r}")
    _check_host(host, url)
    return Endpoint(direction, host, port, text)


def _check_host(host: str, url: str) -> None:
    try:
        ipaddress.ip_address(host)
        return
    except ValueError:
        pass
    if host != "localhost" and not re.fullmatch(r"[A-Za-z0-9.-]+", host):
        raise ConfigError(f"invalid host {host!r} in {url!r}")
