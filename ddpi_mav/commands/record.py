"""``ddpi-mav record``: record a vehicle's telemetry into an MCAP flight log.

Passive: apart from the SET_MESSAGE_INTERVAL requests of ``--message-rate-hz`` it sends nothing
(on a ``udpout`` link, heartbeats until the vehicle answers, so it learns where to send).
Records until ``--duration-s`` elapses or Ctrl-C / SIGTERM, then finishes the file and
prints per-topic counts and rates, packets lost and bad frames.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import signal
import sys
import time
from pathlib import Path

from ddpi_mav.commands.connect_flags import add_connect_arguments, vehicle_options
from ddpi_mav.errors import CommandError, ConfigError, DdpiError, NoHeartbeatError
from ddpi_mav.flightlog.writer import FlightLogWriter
from ddpi_mav.link.codec import message_id
from ddpi_mav.link.url import parse_url
from ddpi_mav.link.vehicle import Vehicle
from ddpi_mav.recorder import TelemetryLogger
from sitl_stub.cli_help import add_alias

HELP = "record telemetry from a vehicle into an MCAP flight log"


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a positive number of seconds, got {text}")
    return value


def _rate(text: str) -> tuple[str, float]:
    name, sep, hz = text.partition("=")
    if not sep:
        raise argparse.ArgumentTypeError(f"expected NAME=HZ (e.g. ATTITUDE=100), got {text!r}")
    try:
        message_id(name.upper())
        rate = float(hz)
    except (ConfigError, ValueError):
        raise argparse.ArgumentTypeError(f"unknown MAVLink message or rate in {text!r}") from None
    if rate < 0:
        raise argparse.ArgumentTypeError(f"rate must be >= 0 Hz (0 disables), got {text!r}")
    return name.upper(), rate


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_connect_arguments(parser, check_url=False)  # a bad URL: one-line error, exit 1 (run)
    parser.add_argument("-o", "--output", required=True, type=Path, metavar="FILE.mcap", help="output flight log")
    parser.add_argument("--duration-s", type=_positive, default=None, metavar="S",
                        help="record for this long, wall s (default: until Ctrl-C or SIGTERM)")
    rates = parser.add_argument("--message-rate-hz", type=_rate, action="append", default=[], metavar="NAME=HZ",
                                help="ask the vehicle to send a message at a rate in Hz, e.g. ATTITUDE=100; 0 disables it "
                                     "(repeatable; default: none, the vehicle's own rates)")
    add_alias(parser, "--rate-hz", rates)
    parser.add_argument("--heartbeat-timeout-s", type=_positive, default=10.0, metavar="S",
                        help="give up if no autopilot is heard within this time, wall s (default: 10, "
                             "or the whole duration when that is shorter)")
    parser.add_argument("--all-components", action="store_true",
                        help="also log the other components of the vehicle's system")


def run(args: argparse.Namespace) -> int:
    parse_url(args.connect)  # unknown scheme -> ConfigError before anything is created
    summary = asyncio.run(_record(args))
    print(summary)
    return 0


async def _record(args: argparse.Namespace) -> str:
    stop = asyncio.Event()
    reason = {"value": "DURATION_ELAPSED"}
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        with contextlib.suppress(NotImplementedError, RuntimeError):
            loop.add_signal_handler(sig, lambda: (reason.update(value="USER_ABORT"), stop.set()))
    log = FlightLogWriter(args.output, {"connection": args.connect, "command": "record"})
    vehicle = Vehicle(args.connect, passive=True, **vehicle_options(args))
    try:
        await vehicle.open()
        logger = TelemetryLogger(vehicle, log, all_components=args.all_components).start()
        t_start = time.monotonic()
        await _wait_vehicle(vehicle, args, stop)
        t_heard = time.monotonic()
        log.add_metadata("ddpi", {"vehicle": {"sysid": vehicle.sysid, "compid": vehicle.compid}})
        log.write_event(vehicle.vehicle_time_s(), "record_start")
        requests = [loop.create_task(_request(vehicle, n, hz)) for n, hz in args.message_rate_hz]
        end = None if args.duration_s is None else t_start + args.duration_s
        await _wait_stop(stop, end, logger)
        for task in requests:
            task.cancel()
        await logger.stop()
        log.write_event(vehicle.vehicle_time_s(), "record_stop", stop_reason=reason["value"])
        return _summary(log, vehicle, _recorded_s(logger, time.monotonic() - t_heard))
    except NoHeartbeatError:
        log.close()
        args.output.unlink(missing_ok=True)  # nothing was recorded
        raise
    finally:
        await vehicle.close()
        log.close()


async def _wait_vehicle(vehicle: Vehicle, args: argparse.Namespace, stop: asyncio.Event) -> None:
    timeout = min(args.heartbeat_timeout_s, args.duration_s or float("inf"))
    heard = asyncio.ensure_future(vehicle.wait_heartbeat(timeout))
    stopped = asyncio.ensure_future(stop.wait())
    await asyncio.wait({heard, stopped}, return_when=asyncio.FIRST_COMPLETED)
    stopped.cancel()
    if not heard.done():
        heard.cancel()
        raise NoHeartbeatError(f"interrupted before an autopilot was heard on {args.connect}")
    heard.result()


async def _wait_stop(stop: asyncio.Event, end: float | None, logger: TelemetryLogger) -> None:
    while not stop.is_set():
        if logger.error is not None:
            raise logger.error if isinstance(logger.error, DdpiError) else DdpiError(str(logger.error))
        if end is not None and time.monotonic() >= end:
            return
        await asyncio.sleep(0.05)


async def _request(vehicle: Vehicle, name: str, hz: float) -> None:
    try:
        result = await vehicle.request_message_interval(name, hz)
    except CommandError as error:
        print(f"warning: {error}", file=sys.stderr)
        return
    if result != 0:
        print(f"warning: SET_MESSAGE_INTERVAL {name}={hz:g} Hz refused (MAV_RESULT {result})", file=sys.stderr)


def _recorded_s(logger: TelemetryLogger, since_heard_s: float) -> float:
    """Seconds the counts cover: since the first message logged (messages held before the first heartbeat
    included), not since the heartbeat, which comes up to a heartbeat period later."""
    if logger.first_recv_ns is None:
        return since_heard_s
    return max(since_heard_s, (time.time_ns() - logger.first_recv_ns) / 1e9)


def _summary(log: FlightLogWriter, vehicle: Vehicle, elapsed_s: float) -> str:
    stats = vehicle.loss_stats()
    lines = [f"recorded {log.message_count} messages in {elapsed_s:.1f} s to {log.path} "
             f"(vehicle {vehicle.sysid}/{vehicle.compid})",
             f"{'topic':<36}{'count':>9}{'rate_hz':>10}"]
    for topic, count in sorted(log.counts.items()):
        lines.append(f"{topic:<36}{count:>9}{count / elapsed_s if elapsed_s > 0 else 0:>10.1f}")
    lines += _link_lines(stats, vehicle)
    return "\n".join(lines)


def _link_lines(stats: dict, vehicle: Vehicle) -> list[str]:
    """The vehicle's loss, then what came from elsewhere (other systems, other addresses, junk)."""
    own, others, sock = stats["vehicle"], stats["others"], stats["socket"]
    lines = [f"link: vehicle {vehicle.sysid}: received {own['received']}, lost {own['lost']} "
             f"({own['loss_pct']:.2f} %), duplicates {own['duplicates']}, reordered {own['reordered']}, "
             f"bad frames {stats['bad_frames']}, unknown frames {stats['unknown_frames']}"]
    drops = "not reported" if sock.get("os_dropped") is None else sock["os_dropped"]
    lines.append(f"from elsewhere: {others['frames_foreign']} frames of other systems"
                 + (f" (autopilots {', '.join(others['autopilots'])})" if others["autopilots"] else "")
                 + f", {others['datagrams_other_address']} datagrams from other addresses, "
                 f"{sock.get('oversized', 0)} oversized datagrams dropped, {others['unsigned_ignored']} unsigned "
                 f"frames ignored; socket drops {drops}")
    return lines
