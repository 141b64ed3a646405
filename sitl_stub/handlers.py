"""Incoming MAVLink messages -> engine actions (PX4 semantics, PX4_CONTRACT.md sections 3 and 5).

Every handler takes the engine (as a ``handler_context.HandlerContext``) and the message and returns the
number of offboard set-points it accepted (0 or 1), which lockstep time uses.
"""

from __future__ import annotations

import math
from typing import Callable

from pymavlink.dialects.v20 import common as mavlink2

from sitl_stub import ftp
from sitl_stub.autopilot import StatusText
from sitl_stub.commands import command
from sitl_stub.handler_context import HandlerContext
from sitl_stub.modes import DENIED, SEVERITY_CRITICAL, Mode
from sitl_stub.setpoints import MAV_FRAME_LOCAL_NED, ActuatorTarget, AttitudeTarget, local_ned_target
from sitl_stub.px4params import decode_wire_value

CAPABILITIES = (mavlink2.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | mavlink2.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | mavlink2.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT | mavlink2.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
                | mavlink2.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
                | mavlink2.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                | mavlink2.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT)
FLIGHT_SW_VERSION = (1 << 24) | (15 << 16) | (0 << 8) | 255  # reported as PX4 v1.15.0 release
NAN3 = (math.nan, math.nan, math.nan)
GLOBAL_INT_FRAMES = (5, 6, 11)  # MAV_FRAME_GLOBAL_INT, GLOBAL_RELATIVE_ALT_INT, GLOBAL_TERRAIN_ALT_INT


def _for_us(eng: HandlerContext, ts: int, tc: int) -> bool:
    return ts in (0, eng.sysid) and tc in (0, eng.compid)


# --- commands ---------------------------------------------------------------------------------
def _command_long(eng: HandlerContext, m) -> int:
    p = (m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7)
    command(eng, m, m.command, p, m.target_system, m.target_component)
    return 0


def _command_int(eng: HandlerContext, m) -> int:
    p = (m.param1, m.param2, m.param3, m.param4, m.x * 1e-7, m.y * 1e-7, m.z)  # degE7 -> deg, as PX4
    command(eng, m, m.command, p, m.target_system, m.target_component)
    return 0


def _set_mode(eng: HandlerContext, m) -> int:
    if m.target_system != eng.sysid:
        return 0
    main, sub = (m.custom_mode >> 16) & 0xFF, (m.custom_mode >> 24) & 0xFF
    result = eng.autopilot.set_mode(Mode.from_px4(main, sub), eng.t_s) if m.base_mode & 1 else DENIED
    eng.send(eng.mav.command_ack_encode(mavlink2.MAV_CMD_DO_SET_MODE, result, 0, 0, m.get_srcSystem(),
                                        m.get_srcComponent()))
    return 0


# --- set-points -------------------------------------------------------------------------------
def _accept(eng: HandlerContext, target) -> int:
    eng.autopilot.setpoint(target, eng.t_s)
    eng.stats.setpoints += 1
    return 1


def _set_attitude_target(eng: HandlerContext, m) -> int:
    if not _for_us(eng, m.target_system, m.target_component):
        return 0
    mask = m.type_mask
    attitude = not mask & 128
    rates_on = not mask & 1 and not mask & 2
    q = tuple(float(v) for v in m.q)
    if not (attitude or rates_on) or (attitude and not all(math.isfinite(v) for v in q)):
        return 0
    rates = (math.nan if mask & 1 else m.body_roll_rate, math.nan if mask & 2 else m.body_pitch_rate,
             math.nan if mask & 4 else m.body_yaw_rate)
    thrust = None if mask & 64 or not math.isfinite(m.thrust) else float(m.thrust)
    return _accept(eng, AttitudeTarget(q if attitude else None, rates, thrust, mask))  # type: ignore[arg-type]


def _set_actuator_control_target(eng: HandlerContext, m) -> int:
    if not _for_us(eng, m.target_system, m.target_component) or m.group_mlx != 0:
        return 0
    c = [float(v) if math.isfinite(v) else 0.0 for v in m.controls[:4]]
    return _accept(eng, ActuatorTarget((c[0], c[1], c[2], c[3])))


def _set_position_target_local_ned(eng: HandlerContext, m) -> int:
    if not _for_us(eng, m.target_system, m.target_component):
        return 0
    target = local_ned_target(m.coordinate_frame, m.type_mask, (m.x, m.y, m.z), (m.vx, m.vy, m.vz),
                              (m.afx, m.afy, m.afz), m.yaw, m.yaw_rate, eng.plant.x[6:10])  # type: ignore[arg-type]
    if isinstance(target, str):
        eng.autopilot.events.append(StatusText(SEVERITY_CRITICAL, target))
        return 0
    return _accept(eng, target)


def _set_position_target_global_int(eng: HandlerContext, m) -> int:
    """As PX4 v1.14: a position (all of x, y, z used) in GLOBAL_INT (AMSL), GLOBAL_RELATIVE_ALT_INT (above home)
    or GLOBAL_TERRAIN_ALT_INT (above the ground: the home altitude here) becomes local NED; any other frame is
    refused; with any of x, y, z ignored the whole position is; velocity and acceleration are NED as given."""
    if not _for_us(eng, m.target_system, m.target_component):
        return 0
    frame, mask, p = m.coordinate_frame, m.type_mask, NAN3
    if not mask & 7:
        if frame not in GLOBAL_INT_FRAMES:
            eng.autopilot.events.append(StatusText(SEVERITY_CRITICAL,
                                                   f"SET_POSITION_TARGET_GLOBAL_INT invalid coordinate frame {frame}"))
            return 0
        n, e = eng.home.local(m.lat_int, m.lon_int)
        p = (n, e, eng.home.alt_m - m.alt if frame == mavlink2.MAV_FRAME_GLOBAL_INT else -m.alt)
    target = local_ned_target(MAV_FRAME_LOCAL_NED, mask | 7 if p is NAN3 else mask, p, (m.vx, m.vy, m.vz),
                              (m.afx, m.afy, m.afz), m.yaw, m.yaw_rate, eng.plant.x[6:10])  # type: ignore[arg-type]
    if isinstance(target, str):
        if "force" in target:  # PX4 prints the LOCAL_NED text here too; an empty global set-point is silent
            eng.autopilot.events.append(StatusText(SEVERITY_CRITICAL, target))
        return 0
    return _accept(eng, target)


# --- parameters, time, ping, signing ------------------------------------------------------------
def _param_value(eng: HandlerContext, index: int):
    p = eng.params.at(index)
    return eng.mav.param_value_encode(p.name.encode(), p.wire_value(), p.type, len(eng.params), index)


def _param_request_list(eng: HandlerContext, m) -> int:
    if _for_us(eng, m.target_system, m.target_component):
        for k in range(len(eng.params)):
            eng.send(_param_value(eng, k))
    return 0


def _param_name(m) -> str:
    pid = m.param_id
    return (pid.decode(errors="replace") if isinstance(pid, bytes) else str(pid)).rstrip("\x00")


def _param_request_read(eng: HandlerContext, m) -> int:
    if _for_us(eng, m.target_system, m.target_component):
        k = m.param_index if m.param_index >= 0 else eng.params.index(_param_name(m))
        if k is not None and eng.params.at(k) is not None:
            eng.send(_param_value(eng, k))
    return 0


def _param_set(eng: HandlerContext, m) -> int:
    if _for_us(eng, m.target_system, m.target_component):
        name = _param_name(m)
        k = eng.params.index(name)
        if k is not None:
            eng.params.set(name, decode_wire_value(m.param_value, m.param_type))
            eng.send(_param_value(eng, k))
    return 0


def _timesync(eng: HandlerContext, m) -> int:
    if m.tc1 == 0:  # a request; tc1 = our boot time in ns (never 0, which would read as a request)
        eng.send(eng.mav.timesync_encode(max(1, int(round(eng.t_s * 1e9))), m.ts1))
    return 0


def _ping(eng: HandlerContext, m) -> int:
    if m.target_system == 0 and m.target_component == 0:
        eng.send(eng.mav.ping_encode(m.time_usec, m.seq, m.get_srcSystem(), m.get_srcComponent()))
    return 0


def _file_transfer(eng: HandlerContext, m) -> int:
    """MAVLink FTP: answered at once as PX4 does for a vehicle without files (see ``ftp``)."""
    if m.target_network == 0 and _for_us(eng, m.target_system, m.target_component):
        out = ftp.reply(bytes(m.payload))
        if out is not None:
            eng.send(eng.mav.file_transfer_protocol_encode(0, m.get_srcSystem(), m.get_srcComponent(), list(out)))
    return 0


def _setup_signing(eng: HandlerContext, m) -> int:
    """Key change: only while signing is on (so the frame was verified), the target is us, and disarmed."""
    if eng.codec.signing and m.target_system == eng.sysid and not eng.autopilot.armed:
        key = bytes(m.secret_key)
        if any(key):
            eng.codec.enable_signing(key, max(m.initial_timestamp, eng.codec.mav.signing.timestamp))
        else:
            eng.codec.disable_signing()
    return 0


HANDLERS: dict[int, Callable[[HandlerContext, object], int]] = {
    mavlink2.MAVLINK_MSG_ID_COMMAND_LONG: _command_long,
    mavlink2.MAVLINK_MSG_ID_COMMAND_INT: _command_int,
    mavlink2.MAVLINK_MSG_ID_SET_MODE: _set_mode,
    mavlink2.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET: _set_attitude_target,
    mavlink2.MAVLINK_MSG_ID_SET_ACTUATOR_CONTROL_TARGET: _set_actuator_control_target,
    mavlink2.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED: _set_position_target_local_ned,
    mavlink2.MAVLINK_MSG_ID_SET_POSITION_TARGET_GLOBAL_INT: _set_position_target_global_int,
    mavlink2.MAVLINK_MSG_ID_PARAM_REQUEST_LIST: _param_request_list,
    mavlink2.MAVLINK_MSG_ID_PARAM_REQUEST_READ: _param_request_read,
    mavlink2.MAVLINK_MSG_ID_PARAM_SET: _param_set,
    mavlink2.MAVLINK_MSG_ID_TIMESYNC: _timesync,
    mavlink2.MAVLINK_MSG_ID_PING: _ping,
    mavlink2.MAVLINK_MSG_ID_SETUP_SIGNING: _setup_signing,
    mavlink2.MAVLINK_MSG_ID_FILE_TRANSFER_PROTOCOL: _file_transfer,
}


def dispatch(eng: HandlerContext, msg) -> int:
    """Handle one decoded message; returns the number of set-points accepted."""
    fn = HANDLERS.get(msg.get_msgId())
    return fn(eng, msg) if fn is not None else 0


def build_extra(eng: HandlerContext, msg_id: int):
    """Messages produced on request only: AUTOPILOT_VERSION, HEARTBEAT; None for anything else."""
    if msg_id == mavlink2.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
        return eng.mav.autopilot_version_encode(CAPABILITIES, FLIGHT_SW_VERSION, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8,
                                                0, 0, 0x5354554201)
    if msg_id == mavlink2.MAVLINK_MSG_ID_HEARTBEAT:
        return eng.heartbeat_msg()
    return None
