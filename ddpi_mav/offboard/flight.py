"""``fly()``: connect, plan, log and stream one offboard flight (the entry point for the CLI and the demo).

>>> result = asyncio.run(fly("udpin://127.0.0.1:14540", BehaviourPolicy(), Spiral(origin_ned_m=(0, 0, -2.5)),
...                          duration_s=20, log_path="flight.mcap"))            # doctest: +SKIP
>>> result.stop_reason, result.rms_error_m(last_s=10)                          # doctest: +SKIP
"""

from __future__ import annotations

import asyncio
import json
from dataclasses import replace
from collections.abc import Callable
from typing import Any

from ddpi_mav import __version__
from ddpi_mav.errors import ConfigError
from ddpi_mav.flightlog import FlightLogWriter
from ddpi_mav.link.vehicle import Vehicle
from ddpi_mav.offboard.commander import Commander, MavlinkCommander
from ddpi_mav.offboard.control import CascadeController
from ddpi_mav.offboard.position_target import POSITION_MODE, AutopilotPolicy, PositionTargetController
from ddpi_mav.offboard.plan import (
    FlightPlan, FlightResult, Progress, StreamConfig, plan_flight, request_telemetry, telemetry_requests,
)
from ddpi_mav.offboard.streamer import Streamer
from ddpi_mav.quad.behaviour import Exploration, Policy
from ddpi_mav.quad.reference import Reference
from ddpi_mav.recorder import TelemetryLogger

COMMANDERS = ("mavlink", "mavsdk")
SETPOINT_MESSAGES = {"autopilot": "SET_ATTITUDE_TARGET", "torque": "SET_ACTUATOR_CONTROL_TARGET",
                     POSITION_MODE: "SET_POSITION_TARGET_LOCAL_NED"}


def make_controller(policy: Policy | AutopilotPolicy, config: StreamConfig,
                    exploration: Exploration) -> tuple[CascadeController | PositionTargetController, StreamConfig]:
    """The step controller of ``policy`` and the config it flies with (``inner="position"`` for the autopilot)."""
    if isinstance(policy, AutopilotPolicy):
        return PositionTargetController(policy, exploration), replace(config, inner=POSITION_MODE)
    if config.inner == POSITION_MODE:
        raise ConfigError("inner mode 'position' flies the autopilot policy only")
    return CascadeController(policy, config.limits, config.inner, exploration), config


def make_commander(name: str, vehicle: Vehicle) -> Commander:
    """``"mavlink"`` (the package's own link) or ``"mavsdk"`` (MAVSDK bridged onto the same link)."""
    if name == "mavlink":
        return MavlinkCommander(vehicle)
    if name == "mavsdk":
        from ddpi_mav.offboard.mavsdk_commander import MavsdkCommander  # imports mavsdk only when asked

        return MavsdkCommander(vehicle)
    raise ConfigError(f"unknown commander {name!r}; choose one of {', '.join(COMMANDERS)}")


def flight_metadata(vehicle: Vehicle, url: str, plan: FlightPlan, policy: Policy, exploration: Exploration,
                    config: StreamConfig, commander: str, extra: dict | None = None) -> dict[str, Any]:
    """The ``ddpi`` metadata record: everything needed to train from the log without the command line."""
    loops = {"position": {"state": ["pn", "vn", "pe", "ve", "pd", "vd"], "input": "u_p_ned_m_s2",
                          "input_units": "m/s^2 (NED acceleration)", "hover_thrust": policy.hover_thrust}}
    if config.inner == POSITION_MODE:
        loops = {}  # the autopilot closes both loops: nothing to train from
    if config.inner == "torque":
        loops["attitude"] = {"state": ["phi", "phidot", "theta", "thetadot", "psi", "psidot"],
                             "input": "torque", "input_units": "normalised -1..1 (SET_ACTUATOR_CONTROL_TARGET)"}
    meta = {
        "software_version": __version__,
        "connection": url,
        "vehicle": {"sysid": vehicle.sysid, "compid": vehicle.compid},
        "commander": commander,
        "trajectory": plan.describe(),
        "behaviour": {"policy": policy.describe(), "exploration": exploration.describe()},
        "loops": loops,
        "inner": {"mode": config.inner, "setpoint": SETPOINT_MESSAGES[config.inner]},
        "stream": config.describe(),
    }
    meta.update(extra or {})
    return {k: v if isinstance(v, str) else json.dumps(v) for k, v in meta.items()}


async def fly_vehicle(vehicle: Vehicle, policy: Policy, reference: Reference, duration_s: float,
                      log_path: str | None, *, config: StreamConfig | None = None,
                      exploration: Exploration | None = None, commander: str = "mavlink",
                      abort: asyncio.Event | None = None, progress: Callable[[Progress], None] | None = None,
                      metadata: dict | None = None, url: str = "") -> FlightResult:
    """Fly on an already connected :class:`Vehicle` (telemetry requested here); see :func:`fly`."""
    exploration = exploration or Exploration()
    controller, config = make_controller(policy, config or StreamConfig(), exploration)
    cmd = make_commander(commander, vehicle)
    await cmd.open()
    log = logger = None
    try:
        await request_telemetry(vehicle, telemetry_requests(config))
        plan = await plan_flight(vehicle, reference, duration_s, config, cmd)
        if log_path is not None:
            meta = flight_metadata(vehicle, url or vehicle.endpoint.url, plan, policy, exploration, config,
                                   commander, metadata)
            log = FlightLogWriter(log_path, metadata=meta)
            logger = TelemetryLogger(vehicle, log, all_components=True).start()  # /vehicle/* and /ddpi/link
        streamer = Streamer(vehicle, cmd, controller, plan, config, log, abort, progress)
        return await streamer.run()
    finally:
        if logger is not None:
            await logger.stop()
        if log is not None:
            log.close()
        await cmd.close()


async def fly(vehicle_url: str, policy: Policy, reference: Reference, duration_s: float, log_path: str | None,
              *, config: StreamConfig | None = None, exploration: Exploration | None = None,
              commander: str = "mavlink", heartbeat_timeout_s: float = 10.0, abort: asyncio.Event | None = None,
              progress: Callable[[Progress], None] | None = None, metadata: dict | None = None) -> FlightResult:
    """Connect to ``vehicle_url``, fly ``policy`` along ``reference`` for ``duration_s`` and log to ``log_path``.

    ``reference.origin_ned_m`` is relative to where the vehicle starts unless
    ``config.origin_relative`` is False. ``exploration`` (collect) is added during tracking only.
    Returns a :class:`FlightResult`; raises NoHeartbeatError/LinkError/ConfigError/FlightError
    before anything is armed when the flight cannot start.
    """
    config = config or StreamConfig()
    vehicle = await Vehicle.connect(vehicle_url, heartbeat_timeout_s=heartbeat_timeout_s,
                                    link_loss_s=config.watchdog.link_loss_s)
    async with vehicle:
        return await fly_vehicle(vehicle, policy, reference, duration_s, log_path, config=config,
                                 exploration=exploration, commander=commander, abort=abort, progress=progress,
                                 metadata=metadata, url=vehicle_url)
