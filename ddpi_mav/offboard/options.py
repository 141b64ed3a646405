"""Command-line flags shared by ``collect`` and ``fly``, and the code that runs a flight from them.

Flag values are checked in argparse ``type=`` functions, so bad values are usage errors (exit 2)
before anything connects or arms.
"""

from __future__ import annotations

import argparse
import asyncio
import math
import signal
import sys
from typing import Any

from ddpi_mav.commands.connect_flags import add_connect_arguments, connection_url, vehicle_options
from ddpi_mav.errors import FlightError
from ddpi_mav.offboard.control import INNER_MODES
from ddpi_mav.offboard.flight import COMMANDERS, fly
from ddpi_mav.offboard.safety import BatteryLimits, Geofence, Limits, StopReason, Watchdog
from ddpi_mav.offboard.plan import FlightResult, Progress, StreamConfig
from ddpi_mav.offboard.timing import format_summary
from ddpi_mav.quad.behaviour import AttitudePD, BehaviourPolicy, Exploration, Policy, PositionPD
from ddpi_mav.quad.reference import REFERENCES, Reference, ReferenceSpec, make_reference
from sitl_stub.cli_help import add_alias, split_list
from sitl_stub.cli_help import finite as _number

STATE_MESSAGES = ("ATTITUDE", "LOCAL_POSITION_NED")
ECHO_MESSAGES = ("ATTITUDE_TARGET", "ACTUATOR_CONTROL_TARGET")


def positive(text: str) -> float:
    value = _number(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
    return value


def non_negative(text: str) -> float:
    value = _number(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text}")
    return value


def rate_hz(text: str) -> float:
    value = _number(text)
    if not 2.0 < value <= 500.0:
        raise argparse.ArgumentTypeError(f"set-point rate must be in (2, 500] Hz, got {text}")
    return value


def tilt_deg(text: str) -> float:
    value = _number(text)
    if not 0.0 < value <= 90.0:
        raise argparse.ArgumentTypeError(f"tilt limit must be in (0, 90] deg, got {text}")
    return value


def unit_interval(text: str) -> float:
    value = _number(text)
    if not 0.0 < value < 1.0:
        raise argparse.ArgumentTypeError(f"must be in (0, 1), got {text}")
    return value


def battery_pct(text: str) -> float:
    value = _number(text)
    if not 0.0 <= value < 100.0:
        raise argparse.ArgumentTypeError(f"battery threshold must be in [0, 100) %, got {text}")
    return value


def floats(n: int):
    """argparse ``type=`` of ``n`` comma-separated finite numbers (a tuple)."""
    def parse(text: str) -> tuple[float, ...]:
        return split_list(text, n)
    parse.__name__ = f"{n} numbers"
    return parse


def one_line_usage_errors(parser: argparse.ArgumentParser) -> None:
    """Make usage errors a single line on stderr (exit 2) instead of the usage block plus the error."""
    def error(message: str) -> None:
        parser.exit(2, f"{parser.prog}: error: {message} (see --help)\n")
    parser.error = error  # type: ignore[method-assign]


def add_flight_arguments(parser: argparse.ArgumentParser, default_duration_s: float) -> None:
    """Connection, trajectory, streaming and safety flags (usage errors become one line)."""
    one_line_usage_errors(parser)
    g = parser.add_argument_group("vehicle and log")
    add_connect_arguments(g)
    g.add_argument("-o", "--output", required=True, metavar="FILE.mcap", help="flight log to write")
    g.add_argument("--commander", choices=COMMANDERS, default="mavlink",
                   help="command channel: our own MAVLink commands or MAVSDK's Action/Offboard plugins")
    g.add_argument("--heartbeat-timeout-s", type=positive, default=10.0, metavar="S",
                   help="how long to wait for the autopilot's first heartbeat, wall s")
    t = parser.add_argument_group("trajectory (NED; the origin is relative to where the vehicle starts)")
    t.add_argument("--trajectory", choices=list(REFERENCES), default="spiral", help="reference shape")
    t.add_argument("--duration-s", type=positive, default=default_duration_s, metavar="S",
                   help="tracking time, vehicle s")
    t.add_argument("--radius-m", type=positive, default=2.0, metavar="M",
                   help="radius of the spiral/circle, north amplitude of the figure-eight, m")
    t.add_argument("--rate-rad-s", type=float, default=0.5, metavar="W",
                   help="angular rate of spiral/circle/figure-eight, rad/s")
    t.add_argument("--climb-m-s", type=float, default=None, metavar="V",
                   help="climb rate, m/s (default: spiral 0.8, others 0)")
    t.add_argument("--speed-m-s", type=float, default=0.5, metavar="V", help="line speed, m/s")
    t.add_argument("--heading-deg", type=float, default=0.0, metavar="DEG", help="line heading from north, deg")
    t.add_argument("--yaw-deg", type=float, default=0.0, metavar="DEG", help="yaw set-point, deg")
    t.add_argument("--takeoff-alt-m", type=non_negative, default=2.5, metavar="M",
                   help="height of the trajectory's origin above the start, m")
    t.add_argument("--start-ned-m", type=floats(3), default=None, metavar="N,E,D",
                   help="absolute NED origin of the trajectory, m (default: relative to the start, "
                        "--takeoff-alt-m above it)")
    t.add_argument("--no-takeoff", action="store_true", help="no climb into the trajectory's start")
    t.add_argument("--climb-speed-m-s", type=positive, default=1.0, metavar="V",
                   help="speed of the climb to the start, m/s")
    s = parser.add_argument_group("streaming and safety")
    s.add_argument("--inner", choices=INNER_MODES, default="autopilot",
                   help="autopilot: SET_ATTITUDE_TARGET (attitude and thrust); torque: SET_ACTUATOR_CONTROL_TARGET")
    rate = s.add_argument("--setpoint-rate-hz", type=rate_hz, default=100.0, metavar="HZ",
                          help="set-point rate on the vehicle clock, Hz, in (2, 500]")
    add_alias(s, "--rate-hz", rate)
    s.add_argument("--state-rate-hz", type=positive, default=250.0, metavar="HZ",
                   help="ATTITUDE/LOCAL_POSITION_NED rate asked of the vehicle, Hz")
    s.add_argument("--echo-rate-hz", type=positive, default=1000.0, metavar="HZ",
                   help="ATTITUDE_TARGET/ACTUATOR_CONTROL_TARGET rate asked, Hz; above the set-point rate, so one "
                        "echo per set-point")
    s.add_argument("--tilt-max-deg", type=tilt_deg, default=35.0, metavar="DEG",
                   help="tilt limit of the attitude set-point, deg, in (0, 90]")
    s.add_argument("--thrust-max", type=unit_interval, default=None, metavar="T",
                   help="cap of the normalised thrust, in (0, 1) (default: none, full thrust 1)")
    s.add_argument("--torque-max", type=floats(3), default=(1.0, 1.0, 1.0), metavar="R,P,Y",
                   help="caps of the normalised |torque| per axis, --inner torque")
    s.add_argument("--stop-mode", choices=("HOLD", "LAND"), default="HOLD", help="mode requested on every stop")
    s.add_argument("--geofence-ned-m", type=floats(6), default=None, metavar="NMIN,NMAX,EMIN,EMAX,DMIN,DMAX",
                   help="absolute NED box, m (default: the planned path + --geofence-margin-m)")
    s.add_argument("--geofence-margin-m", type=positive, default=5.0, metavar="M",
                   help="margin of the default geofence around the planned path, m")
    s.add_argument("--link-loss-s", type=positive, default=1.5, metavar="S",
                   help="no heartbeat for this long stops the flight (LINK_LOST), s")
    s.add_argument("--ready-timeout-s", type=positive, default=60.0, metavar="S",
                   help="wait up to this long, wall s, for the vehicle to report ready to arm (its first position "
                   "estimate, then PX4's pre-arm checks), then stop with NOT_READY (default: 60)")
    s.add_argument("--min-battery-pct", type=battery_pct, default=15.0, metavar="PCT",
                   help="stop with LOW_BATTERY below this remaining charge, %% (0 = off) (default: 15)")
    s.add_argument("--min-battery-v", type=non_negative, default=0.0, metavar="V",
                   help="stop with LOW_BATTERY below this pack voltage, V (default: 0 = off)")
    s.add_argument("--quiet", action="store_true", help="no progress lines")


def add_pd_arguments(parser: argparse.ArgumentParser) -> None:
    """Gains of the behaviour (PD) policy."""
    g = parser.add_argument_group("PD behaviour policy")
    g.add_argument("--hover-thrust", type=unit_interval, default=None, metavar="T",
                   help="normalised hover thrust, in (0, 1) (default: the vehicle's MPC_THR_HOVER, else 0.5)")
    g.add_argument("--pos-gains", type=floats(2), default=(4.0, 4.0), metavar="KP,KD",
                   help="position PD gains, 1/s^2 and 1/s")
    g.add_argument("--pd-feedforward", action="store_true",
                   help="add the reference acceleration to the position PD (the seed's PD has none)")
    g.add_argument("--att-kp", type=floats(3), default=AttitudePD().kp, metavar="R,P,Y",
                   help="attitude P gains, normalised torque per rad")
    g.add_argument("--att-kd", type=floats(3), default=AttitudePD().kd, metavar="R,P,Y",
                   help="attitude D gains, normalised torque per rad/s")


def reference_from_args(args: argparse.Namespace) -> Reference:
    origin = args.start_ned_m if args.start_ned_m is not None else (0.0, 0.0, -args.takeoff_alt_m)
    spec = ReferenceSpec(name=args.trajectory, radius_m=args.radius_m, rate_rad_s=args.rate_rad_s,
                         climb_m_s=args.climb_m_s, speed_m_s=args.speed_m_s, heading_rad=math.radians(args.heading_deg),
                         yaw_rad=math.radians(args.yaw_deg), origin_ned_m=tuple(origin))
    return make_reference(spec)


def config_from_args(args: argparse.Namespace) -> StreamConfig:
    limits = Limits(tilt_max_rad=math.radians(args.tilt_max_deg), thrust_max=args.thrust_max or 1.0,
                    torque_max=tuple(args.torque_max))
    fence = None
    if args.geofence_ned_m is not None:
        b = args.geofence_ned_m
        fence = Geofence((b[0], b[2], b[4]), (b[1], b[3], b[5]))
    rates = {name: args.state_rate_hz for name in STATE_MESSAGES}
    rates.update({name: args.echo_rate_hz for name in ECHO_MESSAGES})
    return StreamConfig(rate_hz=args.setpoint_rate_hz, inner=args.inner, limits=limits,
                        watchdog=Watchdog(link_loss_s=args.link_loss_s), takeoff=not args.no_takeoff,
                        climb_speed_m_s=args.climb_speed_m_s, origin_relative=args.start_ned_m is None,
                        stop_mode=args.stop_mode, telemetry_rates_hz=rates, geofence=fence,
                        geofence_margin_m=args.geofence_margin_m, ready_timeout_wall_s=args.ready_timeout_s,
                        battery=BatteryLimits(args.min_battery_pct, args.min_battery_v))


def pd_policy_from_args(args: argparse.Namespace, hover_thrust: float) -> BehaviourPolicy:
    kp, kd = args.pos_gains
    return BehaviourPolicy(PositionPD(kp, kd, args.pd_feedforward), AttitudePD(tuple(args.att_kp), tuple(args.att_kd)),
                           hover_thrust)


def print_progress(p: Progress) -> None:
    """One progress line on stderr: the phase, the vehicle time into it, the tracking error, the rate."""
    err = "" if math.isnan(p.error_m) else f"  error {p.error_m:6.3f} m (rms {p.rms_error_m:.3f})"
    wait = f"  {p.waiting}" if p.waiting else ""
    print(f"[{p.phase:>9}] t {p.elapsed_s:6.1f} s{err}  {p.rate_hz:6.1f} Hz{wait}", file=sys.stderr, flush=True)


def print_result(result: FlightResult, out: Any = sys.stdout) -> None:
    print(f"stop: {result.stop_reason.name} ({result.detail})", file=out)
    if result.tracking_t_s.size:
        print(f"tracked {result.tracking_s:.1f} s: RMS position error {result.rms_error_m():.3f} m, "
              f"last 10 s {result.rms_error_m(last_s=10.0):.3f} m", file=out)
    print("timing: " + format_summary(result.timing), file=out)
    if result.log_path:
        print(f"log: {result.log_path}", file=out)


#: exit code of a flight stopped by Ctrl-C (128 + SIGINT, as the shell reports it)
EXIT_INTERRUPTED = 130


def run_flight(args: argparse.Namespace, policy_for: Any, exploration: Exploration, metadata: dict) -> int:
    """Connect, build the policy (``policy_for(hover_thrust_param) -> Policy``), fly, print; exit code.

    0 when the flight ran its duration, 130 when Ctrl-C stopped it (USER_ABORT) or came while
    connecting, a FlightError (exit 1) for every other stop reason.
    """
    result = asyncio.run(_run(args, policy_for, exploration, metadata))
    if result is None:
        print(f"ddpi-mav {metadata.get('command', 'fly')}: interrupted while connecting; nothing was armed",
              file=sys.stderr)
        return EXIT_INTERRUPTED
    print_result(result)
    if result.stop_reason is StopReason.USER_ABORT:
        print(f"ddpi-mav {metadata.get('command', 'fly')}: interrupted: flight stopped: USER_ABORT: {result.detail}",
              file=sys.stderr)
        return EXIT_INTERRUPTED
    if result.stop_reason is not StopReason.DURATION_ELAPSED:
        raise FlightError(f"flight stopped early: {result.stop_reason.name}: {result.detail}")
    return 0


async def _run(args: argparse.Namespace, policy_for: Any, exploration: Exploration,
               metadata: dict) -> FlightResult | None:
    from ddpi_mav.link.vehicle import Vehicle
    from ddpi_mav.offboard.flight import fly_vehicle
    from ddpi_mav.offboard.params import read_param

    abort = asyncio.Event()
    loop = asyncio.get_running_loop()
    loop.add_signal_handler(signal.SIGINT, abort.set)
    config = config_from_args(args)
    vehicle = await _unless_aborted(abort, Vehicle.connect(args.connect, heartbeat_timeout_s=args.heartbeat_timeout_s,
                                                           link_loss_s=config.watchdog.link_loss_s,
                                                           **vehicle_options(args)))
    if vehicle is None:
        return None
    async with vehicle:
        policy: Policy = policy_for(await read_param(vehicle, "MPC_THR_HOVER"))
        return await fly_vehicle(vehicle, policy, reference_from_args(args), args.duration_s, args.output,
                                 config=config, exploration=exploration, commander=args.commander, abort=abort,
                                 progress=None if args.quiet else print_progress, metadata=metadata,
                                 url=args.connect)


async def _unless_aborted(abort: asyncio.Event, coro: Any) -> Any:
    """Await ``coro`` unless Ctrl-C comes first (then None: nothing was armed)."""
    task, stop = asyncio.ensure_future(coro), asyncio.ensure_future(abort.wait())
    try:
        done, _ = await asyncio.wait({task, stop}, return_when=asyncio.FIRST_COMPLETED)
    finally:
        stop.cancel()
    if task not in done:
        task.cancel()
        await asyncio.gather(task, return_exceptions=True)
        return None
    return task.result()


__all__ = ["add_flight_arguments", "add_pd_arguments", "run_flight", "fly", "connection_url"]
