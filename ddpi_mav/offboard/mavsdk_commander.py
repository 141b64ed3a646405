"""The MAVSDK 4.x commander: arm, offboard start/stop and set-points through MAVSDK's own plugins.

The only module that imports ``mavsdk``. MAVSDK runs on a ``raw://`` connection bridged onto the
:class:`~ddpi_mav.link.vehicle.Vehicle`'s link, so one URL and one socket serve both: frames
the vehicle receives go into ``Mavsdk.pass_received_raw_bytes`` (except high-rate telemetry
MAVSDK does not need for commanding), and the frames MAVSDK emits are sent on the vehicle's
link. Telemetry, the vehicle clock and the log stay with the Vehicle, so the streamer is
the same for every commander.

Set-points use ``Offboard.set_attitude`` (roll/pitch/yaw in degrees from the quaternion, which
MAVSDK turns back into the same quaternion, type_mask 7) and ``Offboard.set_actuator_control``
(group 0: torques, thrust). MAVSDK also repeats the last set-point at 20 Hz by itself.

Position set-points (``fly --policy autopilot``) use ``Offboard.set_position_velocity_acceleration_ned``
(position, velocity and acceleration), ``set_position_velocity_ned`` (``--autopilot-setpoint pv``),
``set_velocity_ned`` (the idle zero-velocity set-point) or ``set_position_ned``: all
SET_POSITION_TARGET_LOCAL_NED in LOCAL_NED, yaw in degrees.

Measured limitation of MAVSDK 4.1.0: ``set_attitude`` sends at once on every call, but
``set_actuator_control`` only stores the value for MAVSDK's own 20 Hz repeat, and each call
restarts that timer: called at 100 Hz it sends almost nothing (259 calls in 3 s -> 7 messages).
So an actuator set-point goes through ``set_actuator_control`` (MAVSDK's offboard state: what
``start()`` needs, and the latest value for its repeats) *and* is sent at once with MAVSDK's
``MavlinkDirect.send_message`` (SET_ACTUATOR_CONTROL_TARGET, same values), so torque flights
run at the streamer's rate through MAVSDK too.
"""

from __future__ import annotations

import asyncio
import json
import logging
import math
from typing import Any

from mavsdk import log_subscribe
from mavsdk.asyncio import Configuration, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.mavlink_direct import MavlinkDirectAsync
from mavsdk.asyncio.plugins.offboard import OffboardAsync
from mavsdk.plugins.action import ActionError
from mavsdk.plugins.mavlink_direct import MavlinkDirectError, MavlinkMessage
from mavsdk.plugins.offboard import (AccelerationNed, ActuatorControl, ActuatorControlGroup, Attitude, OffboardError,
                                     PositionNedYaw, VelocityNedYaw)

from ddpi_mav import frames
from ddpi_mav.errors import CommandError, NoHeartbeatError, TemporarilyRejectedError
from ddpi_mav.link.codec import MavlinkCodec
from ddpi_mav.offboard.commander import setpoint_controls
from ddpi_mav.samples import SetpointSample

_LOG = logging.getLogger(__name__)
#: message types not handed to MAVSDK (it does not need them to command; they are the bulk of the traffic)
#: message types MAVSDK emits that are not forwarded to the vehicle. PING: optional (latency statistics only),
#: and the autopilot's PING reply echoes MAVSDK's own clock in ``time_usec``, which a receiver would
#: take for the vehicle's boot time (ddpi_mav.link.message_fields.boot_time_getter does).
NOT_SENT = frozenset({"PING"})
NOT_BRIDGED = frozenset({
    "ATTITUDE", "ATTITUDE_QUATERNION", "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT", "ATTITUDE_TARGET",
    "ACTUATOR_CONTROL_TARGET", "HIGHRES_IMU", "POSITION_TARGET_LOCAL_NED", "SERVO_OUTPUT_RAW", "ODOMETRY",
})


def _quiet(level: Any, message: str, file: str | None, line: int) -> bool:
    _LOG.debug("mavsdk %s: %s", getattr(level, "name", level), message)
    return True  # suppress MAVSDK's own printing


def attitude_of(setpoint: SetpointSample) -> Attitude:
    """MAVSDK ``Attitude`` (degrees, thrust 0..1) of an attitude set-point."""
    roll, pitch, yaw = (math.degrees(float(a)) for a in frames.euler_from_quat(setpoint.q_wxyz))
    return Attitude(roll, pitch, yaw, float(setpoint.thrust))


def actuator_control_of(setpoint: SetpointSample) -> ActuatorControl:
    """MAVSDK ``ActuatorControl`` with one group (group 0) of an actuator set-point."""
    return ActuatorControl([ActuatorControlGroup(setpoint_controls(setpoint))])


def actuator_message_of(setpoint: SetpointSample, target_system: int) -> MavlinkMessage:
    """SET_ACTUATOR_CONTROL_TARGET (group 0) of an actuator set-point, for ``MavlinkDirect.send_message``."""
    fields = {"time_usec": int(max(setpoint.t_boot_s, 0.0) * 1e6), "group_mlx": 0, "target_system": target_system,
              "target_component": 1, "controls": setpoint_controls(setpoint)}
    return MavlinkMessage("SET_ACTUATOR_CONTROL_TARGET", 0, 0, target_system, 1, json.dumps(fields))


def position_call(offboard: Any, setpoint: SetpointSample) -> Any:
    """The ``Offboard`` coroutine that sends a position set-point (see the module docstring)."""
    yaw_deg = math.degrees(setpoint.yaw_rad) if setpoint.yaw_rad is not None else math.nan
    p, v, a = setpoint.p_ned_m, setpoint.v_ned_m_s, setpoint.a_ned_m_s2
    pos = PositionNedYaw(*(float(x) for x in p), yaw_deg) if p is not None else None
    vel = VelocityNedYaw(*(float(x) for x in v), yaw_deg) if v is not None else None
    if pos is not None and vel is not None and a is not None:
        return offboard.set_position_velocity_acceleration_ned(pos, vel, AccelerationNed(*(float(x) for x in a)))
    if pos is not None and vel is not None:
        return offboard.set_position_velocity_ned(pos, vel)
    if vel is not None:
        return offboard.set_velocity_ned(vel)
    if pos is not None:
        return offboard.set_position_ned(pos)
    raise CommandError("a position set-point needs a position or a velocity")


class MavsdkCommander:
    """Commands through MAVSDK (with the companion's own ids, so replies find it) bridged onto ``vehicle``'s link."""

    name = "mavsdk"

    def __init__(self, vehicle: Any, discovery_timeout_s: float = 5.0) -> None:
        self.vehicle = vehicle
        self.discovery_timeout_s = discovery_timeout_s
        self._mavsdk: Mavsdk | None = None
        self._offboard: OffboardAsync | None = None
        self._action: ActionAsync | None = None
        self._direct: MavlinkDirectAsync | None = None
        self._decoder = MavlinkCodec()
        self._bridging = False
        self.frames_in = 0
        self.frames_out = 0

    async def open(self) -> None:
        """Create MAVSDK on ``raw://``, start the bridge and wait for the autopilot (NoHeartbeatError)."""
        log_subscribe(_quiet)
        loop = asyncio.get_running_loop()
        mav = self.vehicle.codec.mav  # MAVSDK speaks with the companion's ids: the bridge re-frames with them
        self._mavsdk = Mavsdk(Configuration.create_manual(mav.srcSystem, mav.srcComponent, False))
        await self._mavsdk.add_any_connection("raw://")
        self._mavsdk._mavsdk.subscribe_raw_bytes_to_be_sent(
            lambda data: loop.call_soon_threadsafe(self._to_vehicle, data))
        self._bridging = True
        self.vehicle.add_listener(self._to_mavsdk)
        system = await self._mavsdk.first_autopilot(timeout_s=self.discovery_timeout_s)
        if system is None:
            raise NoHeartbeatError(f"MAVSDK found no autopilot within {self.discovery_timeout_s:g} s")
        self._offboard, self._action = OffboardAsync(system), ActionAsync(system)
        self._direct = MavlinkDirectAsync(system)

    def _to_mavsdk(self, msg: Any, t_recv_ns: int) -> None:
        if not self._bridging or msg.get_type() in NOT_BRIDGED or msg.get_srcSystem() != self.vehicle.sysid:
            return
        buf = msg.get_msgbuf()
        if buf:
            self.frames_in += 1
            self._mavsdk._mavsdk.pass_received_raw_bytes(bytes(buf))

    def _to_vehicle(self, data: bytes) -> None:
        if not self._bridging:
            return
        for msg in self._decoder.feed(data):
            if msg.get_type() in NOT_SENT:
                continue
            self.frames_out += 1
            self.vehicle.send(msg)

    async def arm(self) -> None:
        try:
            await self._action.arm()
        except ActionError as error:  # MAVSDK reports MAV_RESULT_TEMPORARILY_REJECTED as COMMAND_DENIED
            kind = TemporarilyRejectedError if error.result.name == "COMMAND_DENIED" else CommandError
            raise kind(f"MAVSDK arm failed: {error.result.name}") from error

    async def start_offboard(self) -> None:
        try:
            await self._offboard.start()
        except OffboardError as error:
            raise CommandError(f"MAVSDK offboard start failed: {error.result.name}") from error

    async def send_setpoint(self, setpoint: SetpointSample) -> None:
        try:
            if setpoint.kind == "attitude":
                await self._offboard.set_attitude(attitude_of(setpoint))
            elif setpoint.kind == "position":
                await position_call(self._offboard, setpoint)
            else:
                await self._offboard.set_actuator_control(actuator_control_of(setpoint))
                await self._direct.send_message(actuator_message_of(setpoint, self.vehicle.sysid))
        except (OffboardError, MavlinkDirectError) as error:
            raise CommandError(f"MAVSDK set-point failed: {error.result.name}") from error

    async def stop(self, mode: str = "HOLD") -> None:
        """``Offboard.stop()`` (stops MAVSDK's stream, requests Hold), then ``Action.land()`` for LAND."""
        try:
            await self._offboard.stop()
            if mode.upper() == "LAND":
                await self._action.land()
        except (OffboardError, ActionError) as error:
            raise CommandError(f"MAVSDK stop ({mode}) failed: {error.result.name}") from error

    async def disarm(self) -> None:
        try:
            await self._action.disarm()
        except ActionError as error:
            raise CommandError(f"MAVSDK disarm failed: {error.result.name}") from error

    async def close(self) -> None:
        self._bridging = False
        if self._mavsdk is not None:
            self._mavsdk.destroy()
            self._mavsdk = None
