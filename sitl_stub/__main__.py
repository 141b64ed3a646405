"""Command line: ``sitl-stub`` / ``python -m sitl_stub``. Precedence: flags > ``--config`` TOML > defaults.

TOML layout (every table optional)::

    mass_kg = 2.0                     # plant parameters at top level, or in a [vehicle] table
    [server]
    bind = "127.0.0.1:14580"
    gcs = "127.0.0.1:14540"
    tcp = "127.0.0.1:5760"            # optional: also listen for one TCP client
    serial = "/dev/pts/5"             # optional: also talk over a tty (opened raw)
    speed = 1.0                       # or lockstep = true, lockstep_step_s = 0.01
    seed = 0
    loss = 0.0
    [params]                          # PX4 parameters, e.g.
    COM_OF_LOSS_T = 1.0
"""

from __future__ import annotations

import argparse
import math
import signal
from dataclasses import astuple
import sys
from importlib import metadata
from typing import Any

from sitl_stub.cli_help import ListAction, add_alias, finite, format_value, make_parser
from sitl_stub.codec import read_signing_key
from sitl_stub.params import (FLAG_KEYS, ConfigError, VehicleParams, add_vehicle_arguments, apply_vehicle_arguments,
                              read_toml)
from sitl_stub.server import StubConfig, StubServer
from sitl_stub.telemetry import Home

SERVER_KEYS = {"bind", "gcs", "speed", "lockstep", "lockstep_step_s", "seed", "loss", "physics_rate_hz",
               "signing_key_file", "home", "min_wake_s", "tcp", "serial"}


def host_port(text: str) -> tuple[str, int]:
    """'HOST:PORT' -> (host, port); port 0 = any free port."""
    host, sep, port = str(text).rpartition(":")
    try:
        number = int(port)
    except ValueError:
        number = -1
    if not sep or not host or not 0 <= number <= 65535:
        raise argparse.ArgumentTypeError(f"expected HOST:PORT, got {text!r}")
    return host, number


def _positive(text: str) -> float:
    value = float(text)
    if not (value > 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text!r}")
    return value


def _non_negative(text: str) -> float:
    value = finite(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text!r}")
    return value


def _fraction(text: str) -> float:
    value = float(text)
    if not 0 <= value < 1:
        raise argparse.ArgumentTypeError(f"must be in [0, 1), got {text!r}")
    return value


def _param(text: str) -> tuple[str, float]:
    name, sep, value = text.partition("=")
    try:
        return name.strip().upper(), float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE, got {text!r}") from None


def build_parser() -> argparse.ArgumentParser:
    p = make_parser("sitl-stub", "A PX4-style quadrotor over MAVLink/UDP (and TCP, serial). Lists are comma-separated (N,E,D); "
                    "flags override the --config TOML file, which overrides the defaults.")
    d = StubConfig()  # the defaults the help states
    p.add_argument("--version", action="version", version=f"sitl-stub {_version()}")
    p.add_argument("--bind", type=host_port, metavar="HOST:PORT",
                   help=f"address to listen on, port 0 = any free port (default: {_address(d.bind)})")
    p.add_argument("--gcs", type=host_port, metavar="HOST:PORT",
                   help=f"where to send until a peer is heard (default: {_address(d.gcs)})")
    p.add_argument("--tcp", type=host_port, metavar="HOST:PORT",
                   help="also listen for one TCP client at a time here, port 0 = any free port "
                   "(default: none, UDP only)")
    p.add_argument("--serial", metavar="PATH",
                   help="also talk over this tty, opened raw (a UART, or a pseudo-terminal's /dev/pts/N; "
                   "the baud rate is the device's) (default: none)")
    time_mode = p.add_mutually_exclusive_group()
    time_mode.add_argument("--speed", type=_positive, metavar="F",
                           help=f"simulated time runs F x wall time, a factor (default: {d.speed:g})")
    time_mode.add_argument("--lockstep", action="store_true", default=None,
                           help="simulated time advances only when a set-point arrives (default: off, real time)")
    p.add_argument("--lockstep-step-s", type=_positive, metavar="S",
                   help=f"simulated time per set-point in lockstep, s (default: {d.lockstep_step_s:g})")
    p.add_argument("--min-wake-s", type=_non_negative, metavar="S",
                   help="accelerated time: run physics in batches of at least this much wall time, s "
                   f"(default: {d.min_wake_s:g}; 0 = wake for every step, more CPU)")
    p.add_argument("--seed", type=int, metavar="N", help=f"seed of sensor noise and simulated loss, an integer (default: {d.seed})")
    p.add_argument("--loss", type=_fraction, metavar="P",
                   help=f"fraction of outgoing datagrams dropped, 0..1 (default: {d.loss:g})")
    p.add_argument("--physics-rate-hz", type=float, choices=(500.0, 1000.0), metavar="HZ",
                   help=f"physics steps per second, 500 or 1000 Hz (default: {d.physics_rate_hz:g})")
    p.add_argument("--home", action=ListAction, count=3, metavar="LAT_DEG,LON_DEG,ALT_M",
                   help="global position of the local origin: latitude, longitude in deg, altitude in m "
                   f"(default: {format_value(astuple(d.home))}, PX4's SITL home)")
    key = p.add_argument("--signing-key", dest="signing_key_file", metavar="FILE",
                         help="MAVLink 2 signing key file (32 bytes, 64 hex digits or a passphrase); "
                         "default: no signing")
    add_alias(p, "--signing-key-file", key)
    p.add_argument("--param", type=_param, action="append", default=[], metavar="NAME=VALUE",
                   help="set a PX4 parameter at start, e.g. COM_OF_LOSS_T=1.0 (repeatable; default: none, "
                   "PX4's defaults)")
    p.add_argument("--config", metavar="FILE.toml",
                   help="TOML file with [vehicle], [server] and [params] tables (default: none)")
    add_vehicle_arguments(p)
    return p


def _address(address: tuple[str, int] | None) -> str:
    return "none" if address is None else f"{address[0]}:{address[1]}"


def _version() -> str:
    try:
        return metadata.version("ddpi-mav")
    except metadata.PackageNotFoundError:
        return "unknown (not installed)"


def config_from_args(args: argparse.Namespace) -> StubConfig:
    """StubConfig from parsed flags and the optional TOML file (ConfigError on bad values)."""
    doc: dict[str, Any] = read_toml(args.config) if args.config else {}
    unknown = set(doc) - {"vehicle", "server", "params", "noise", *VehicleParams.__dataclass_fields__, *FLAG_KEYS}
    if unknown:
        raise ConfigError(f"{args.config}: unknown keys {sorted(unknown)}")
    table = doc.get("vehicle", {k: v for k, v in doc.items() if not isinstance(v, dict)})
    profile = args.profile or str(table.get("profile", "ideal"))
    vehicle = apply_vehicle_arguments(VehicleParams.from_mapping(table, VehicleParams.for_profile(profile)), args)
    vehicle = vehicle.replace(profile=profile)
    server = dict(doc.get("server", {}))
    if set(server) - SERVER_KEYS:
        raise ConfigError(f"{args.config}: unknown [server] keys {sorted(set(server) - SERVER_KEYS)}")
    for key in SERVER_KEYS:
        flag = getattr(args, key, None)
        if flag is not None and flag != []:
            server[key] = flag
    kw: dict[str, Any] = {"params": vehicle}
    try:
        for key in ("bind", "gcs", "tcp"):
            if key in server:
                kw[key] = server[key] if isinstance(server[key], tuple) else host_port(server[key])
    except argparse.ArgumentTypeError as exc:
        raise ConfigError(str(exc)) from exc
    for key in ("speed", "lockstep_step_s", "loss", "physics_rate_hz", "min_wake_s"):
        if key in server:
            kw[key] = float(server[key])
    if server.get("serial"):
        kw["serial"] = str(server["serial"])
    if "seed" in server:
        kw["seed"] = int(server["seed"])
    kw["lockstep"] = bool(server.get("lockstep", False))
    if "home" in server:
        kw["home"] = Home(*(float(v) for v in server["home"]))
    if server.get("signing_key_file"):
        try:
            kw["signing_key"] = read_signing_key(server["signing_key_file"])
        except OSError as exc:
            raise ConfigError(f"cannot read signing key: {exc}") from exc
    kw["param_overrides"] = {**{k.upper(): float(v) for k, v in doc.get("params", {}).items()}, **dict(args.param)}
    return StubConfig(**kw)


def _terminate(_signum, _frame) -> None:
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    """Run the stub until Ctrl-C or SIGTERM. Exit 0 on a clean stop, 2 on a usage/config error."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        server = StubServer(config_from_args(args))
        server.bind()
    except (ConfigError, ValueError, TypeError) as exc:
        print(f"sitl-stub: error: {exc}", file=sys.stderr)
        return 2
    print(server.banner(), flush=True)
    previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        signal.signal(signal.SIGTERM, previous)
        server.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
