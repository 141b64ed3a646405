"""Command line: ``sitl-stub`` / ``python -m sitl_stub``. Precedence: flags > ``--config`` TOML > defaults.

TOML layout (every table optional)::

    mass_kg = 2.0                     # plant parameters at top level, or in a [vehicle] table
    [server]
    bind = "127.0.0.1:14580"
    gcs = "127.0.0.1:14540"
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
import sys
from typing import Any

from sitl_stub.codec import read_signing_key
from sitl_stub.params import ConfigError, VehicleParams, add_vehicle_arguments, apply_vehicle_arguments, read_toml
from sitl_stub.server import StubConfig, StubServer
from sitl_stub.telemetry import Home

SERVER_KEYS = {"bind", "gcs", "speed", "lockstep", "lockstep_step_s", "seed", "loss", "physics_rate_hz",
               "signing_key_file", "home", "min_wake_s"}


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
    p = argparse.ArgumentParser(prog="sitl-stub", description="A PX4-style quadrotor over MAVLink/UDP.")
    p.add_argument("--bind", type=host_port, help="address to listen on (default 127.0.0.1:14580)")
    p.add_argument("--gcs", type=host_port, help="where to send until a peer is heard (default 127.0.0.1:14540)")
    time_mode = p.add_mutually_exclusive_group()
    time_mode.add_argument("--speed", type=_positive, help="simulated time runs F x wall time (default 1)")
    time_mode.add_argument("--lockstep", action="store_true", default=None,
                           help="simulated time advances only when a set-point arrives")
    p.add_argument("--lockstep-step-s", type=_positive, help="simulated time per set-point in lockstep (default 0.01)")
    p.add_argument("--min-wake-s", type=float, help="accelerated time: run physics in batches of at least this "
                   "much wall time (default 0.001; 0 = wake for every step, more CPU)")
    p.add_argument("--seed", type=int, help="seed of sensor noise and simulated loss (default 0)")
    p.add_argument("--loss", type=_fraction, help="fraction of outgoing datagrams dropped (default 0)")
    p.add_argument("--physics-rate-hz", type=float, choices=(500.0, 1000.0), help="physics rate (default 500)")
    p.add_argument("--home", type=float, nargs=3, metavar=("LAT_DEG", "LON_DEG", "ALT_M"), help="local origin")
    p.add_argument("--signing-key-file", help="MAVLink 2 signing key (32 bytes, 64 hex digits or a passphrase)")
    p.add_argument("--param", type=_param, action="append", default=[], metavar="NAME=VALUE",
                   help="set a PX4 parameter at start, e.g. COM_OF_LOSS_T=1.0 (repeatable)")
    p.add_argument("--config", help="TOML file with [vehicle], [server] and [params] tables")
    add_vehicle_arguments(p)
    return p


def config_from_args(args: argparse.Namespace) -> StubConfig:
    """StubConfig from parsed flags and the optional TOML file (ConfigError on bad values)."""
    doc: dict[str, Any] = read_toml(args.config) if args.config else {}
    unknown = set(doc) - {"vehicle", "server", "params"} - {f for f in VehicleParams.__dataclass_fields__} - {"noise"}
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
        for key in ("bind", "gcs"):
            if key in server:
                kw[key] = server[key] if isinstance(server[key], tuple) else host_port(server[key])
    except argparse.ArgumentTypeError as exc:
        raise ConfigError(str(exc)) from exc
    for key in ("speed", "lockstep_step_s", "loss", "physics_rate_hz", "min_wake_s"):
        if key in server:
            kw[key] = float(server[key])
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
