"""COMMAND_LONG / COMMAND_INT -> autopilot actions and their COMMAND_ACK (PX4 semantics, PX4_CONTRACT.md
section 5). Parameters arrive as floats p1..p7, COMMAND_INT's x/y already in degrees (as PX4's vehicle_command).
"""

from __future__ import annotations

import math
from typing import Callable

from pymavlink.dialects.v20 import common as mavlink2

from sitl_stub.handler_context import HandlerContext
from sitl_stub.modes import ACCEPTED, DENIED, FAILED, UNSUPPORTED, Mode

FORCE_MAGIC = 21196


def _round(v: float) -> int | None:
    return int(round(v)) if math.isfinite(v) else None


def _arm(eng: HandlerContext, p: tuple) -> tuple[int, list]:
    arm, force = _round(p[0]), _round(p[1]) == FORCE_MAGIC
    if arm == 1:
        return eng.autopilot.arm(eng.t_s, force), []
    if arm == 0:
        return eng.autopilot.disarm(eng.t_s, force), []
    return DENIED, []


def _do_set_mode(eng: HandlerContext, p: tuple) -> tuple[int, list]:
    base = _round(p[0])
    if base is None or not base & mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
        return DENIED, []  # legacy base-mode-only requests are not mapped
    return eng.autopilot.set_mode(Mode.from_px4(_round(p[1]) or 0, _round(p[2]) or 0), eng.t_s), []


def _reposition(eng: HandlerContext, p: tuple) -> tuple[int, list]:
    """DO_REPOSITION: p1 speed (m/s, <= 0 keeps the cruise speed), p2 & 1 switch to Hold, p4 yaw (rad, NaN: face
    the target), p5/p6 latitude/longitude (deg; NaN keeps the position), p7 altitude AMSL (m; NaN keeps it)."""
    lat, lon, alt = p[4], p[5], p[6]
    n, e = eng.home.local(round(lat * 1e7), round(lon * 1e7)) if math.isfinite(lat) and math.isfinite(lon) \
        else (math.nan, math.nan)
    d = eng.home.alt_m - alt if math.isfinite(alt) else math.nan
    speed = p[0] if math.isfinite(p[0]) else -1.0
    change_mode = bool((_round(p[1]) or 0) & 1)
    return eng.autopilot.reposition((n, e, d), p[3], speed, change_mode, eng.t_s), []


def _orbit(eng: HandlerContext, p: tuple) -> tuple[int, list]:
    """DO_ORBIT: p1 radius (m, > 0 clockwise), p2 tangential speed (m/s), p3 yaw behaviour, p5/p6 centre
    latitude/longitude (deg; NaN or out of range: here), p7 altitude AMSL (m; NaN: the current one)."""
    lat, lon, alt = p[4], p[5], p[6]
    valid = math.isfinite(lat) and math.isfinite(lon) and abs(lat) <= 90 and abs(lon) <= 180
    center = eng.home.local(round(lat * 1e7), round(lon * 1e7)) if valid else (math.nan, math.nan)
    d = eng.home.alt_m - alt if math.isfinite(alt) else math.nan
    return eng.autopilot.orbit(p[0], p[1], p[2], center, d, eng.t_s), []


def _change_speed(eng: HandlerContext, p: tuple) -> tuple[int, list]:
    """DO_CHANGE_SPEED: p2 > 0 sets the auto modes' cruise speed, anything else restores MPC_XY_CRUISE (PX4
    navigator: the speed type p1 is not told apart)."""
    eng.autopilot.nav.cruise_m_s = float(p[1]) if math.isfinite(p[1]) and p[1] > 0 else None
    return ACCEPTED, []


def _request(eng: HandlerContext, msg_id: int | None) -> tuple[int, list]:
    msg = eng.build(msg_id) if msg_id is not None else None
    return (ACCEPTED, [msg]) if msg is not None else (DENIED, [])


def _set_interval(eng: HandlerContext, p: tuple) -> tuple[int, list]:
    msg_id = _round(p[0])
    ok = msg_id is not None and eng.set_interval(msg_id, p[1])
    return (ACCEPTED if ok else FAILED), []


def _get_interval(eng: HandlerContext, p: tuple) -> tuple[int, list]:
    msg_id = _round(p[0])
    st = eng.streams.get(msg_id) if msg_id is not None else None
    if st is None:
        return (ACCEPTED, [eng.mav.message_interval_encode(msg_id or 0, 0)])
    interval = -1 if st.interval_s is None else int(round(st.interval_s * 1e6))
    return ACCEPTED, [eng.mav.message_interval_encode(msg_id, interval)]


COMMANDS: dict[int, Callable[[HandlerContext, tuple], tuple[int, list]]] = {
    mavlink2.MAV_CMD_COMPONENT_ARM_DISARM: _arm,
    mavlink2.MAV_CMD_DO_SET_MODE: _do_set_mode,
    mavlink2.MAV_CMD_NAV_TAKEOFF: lambda e, p: (e.autopilot.takeoff(p[6], e.home.alt_m, e.t_s), []),
    mavlink2.MAV_CMD_NAV_LAND: lambda e, p: (e.autopilot.set_mode(Mode.LAND, e.t_s), []),
    mavlink2.MAV_CMD_NAV_RETURN_TO_LAUNCH: lambda e, p: (e.autopilot.set_mode(Mode.RTL, e.t_s), []),
    mavlink2.MAV_CMD_DO_REPOSITION: _reposition,
    mavlink2.MAV_CMD_DO_CHANGE_SPEED: _change_speed,
    mavlink2.MAV_CMD_DO_ORBIT: _orbit,
    mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL: _set_interval,
    mavlink2.MAV_CMD_GET_MESSAGE_INTERVAL: _get_interval,
    mavlink2.MAV_CMD_REQUEST_MESSAGE: lambda e, p: _request(e, _round(p[0])),
    mavlink2.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: lambda e, p: _request(e, mavlink2.MAVLINK_MSG_ID_AUTOPILOT_VERSION),
    mavlink2.MAV_CMD_GET_HOME_POSITION: lambda e, p: _request(e, mavlink2.MAVLINK_MSG_ID_HOME_POSITION),
    mavlink2.MAV_CMD_REQUEST_PROTOCOL_VERSION: lambda e, p: (DENIED, []),  # PROTOCOL_VERSION not in the dialect
}
ANY_TARGET = (mavlink2.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, mavlink2.MAV_CMD_REQUEST_PROTOCOL_VERSION)


def command(eng: HandlerContext, msg, cmd: int, params: tuple, ts: int, tc: int) -> None:
    """Run a COMMAND_LONG/INT addressed to us and ACK it to the sender (UNSUPPORTED if unknown)."""
    if cmd in ANY_TARGET:
        if ts not in (0, eng.sysid):
            return
    elif ts != eng.sysid or tc not in (0, eng.compid):
        return  # PX4 ignores commands for others (and target_system 0)
    fn = COMMANDS.get(cmd)
    result, followups = fn(eng, params) if fn else (UNSUPPORTED, [])
    eng.stats.commands[cmd] = eng.stats.commands.get(cmd, 0) + 1
    eng.send(eng.mav.command_ack_encode(cmd, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()))
    for m in followups:
        eng.send(m)
