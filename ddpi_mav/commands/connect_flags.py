"""Connection flags shared by every command that connects to a vehicle (``record``, ``collect``, ``fly``).

``--connect``, ``--sysid``/``--compid`` (which vehicle), ``--signing-key`` (MAVLink 2 signing; the
stub's flag has the same name) and ``--identity`` (what our HEARTBEAT says). Bad values are usage
errors (exit 2) before anything connects. :func:`vehicle_options` turns them into
:class:`~ddpi_mav.link.vehicle.Vehicle` keyword arguments.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from ddpi_mav.errors import ConfigError
from ddpi_mav.link.url import DEFAULT_URL, parse_url
from sitl_stub.cli_help import add_alias

IDENTITY_CHOICES = ("onboard", "gcs")


def connection_url(text: str) -> str:
    """A MAVLink URL as ``ddpi_mav.link.url.parse_url`` accepts it (a bad one is a usage error)."""
    try:
        parse_url(text)
    except ConfigError as error:
        raise argparse.ArgumentTypeError(str(error)) from None
    return text


def mavlink_id(text: str) -> int:
    """A MAVLink system or component id, 1..255."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if not 1 <= value <= 255:
        raise argparse.ArgumentTypeError(f"a MAVLink id is in 1..255, got {value}")
    return value


def add_connect_arguments(parser: Any, check_url: bool = True) -> None:
    """Add the connection flags to a parser or argument group (``check_url``: a bad URL is a usage error)."""
    parser.add_argument("--connect", type=connection_url if check_url else str, default=DEFAULT_URL, metavar="URL",
                        help=f"udpin://HOST:PORT, udpout://HOST:PORT or udp://:PORT (default: {DEFAULT_URL})")
    parser.add_argument("--sysid", type=mavlink_id, default=None, metavar="N",
                        help="the vehicle's MAVLink system id, an integer 1..255 (default: the first autopilot heard; "
                             "a warning names every autopilot when more than one is heard)")
    parser.add_argument("--compid", type=mavlink_id, default=None, metavar="N",
                        help="the autopilot's component id, an integer 1..255 (default: the first autopilot of that "
                             "system)")
    key = parser.add_argument("--signing-key", type=Path, default=None, metavar="FILE",
                        help="MAVLink 2 signing key file (32 bytes, 64 hex digits or a passphrase); "
                             "then only frames signed with it are accepted (default: no signing)")
    add_alias(parser, "--signing-key-file", key)
    parser.add_argument("--identity", choices=IDENTITY_CHOICES, default="onboard",
                        help="our HEARTBEAT: onboard = MAV_TYPE_ONBOARD_CONTROLLER, component 191 of the "
                             "vehicle's system (default); gcs = MAV_TYPE_GCS 245/190 (see docs/link.md)")


def vehicle_options(args: argparse.Namespace) -> dict[str, Any]:
    """Vehicle keyword arguments from the parsed connection flags."""
    return {"sysid": args.sysid, "compid": args.compid, "signing_key": args.signing_key, "identity": args.identity}
