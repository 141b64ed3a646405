"""Ending a flight: the stop request (HOLD or LAND) and the disarm of a vehicle armed but never flown, each
bounded in wall seconds and reported as text ("ok", "not needed" or why not), never raised."""

from __future__ import annotations

import asyncio
from collections.abc import Awaitable
from typing import Any

from ddpi_mav.errors import DdpiError
from ddpi_mav.offboard.safety import StopReason

#: wall seconds a stop-time command gets after LINK_LOST (one try: the link is most likely gone)
LINK_LOST_TIMEOUT_S = 0.5


async def bounded(command: Awaitable[Any], timeout_s: float, reason: StopReason) -> str:
    """Await a stop-time command within ``timeout_s`` wall seconds (at most 0.5 s after LINK_LOST)."""
    if reason is StopReason.LINK_LOST:
        timeout_s = min(LINK_LOST_TIMEOUT_S, timeout_s)
    try:
        await asyncio.wait_for(command, timeout_s)
        return "ok"
    except asyncio.TimeoutError:
        return f"no answer within {timeout_s:g} s"
    except DdpiError as error:
        return f"failed: {error}"


async def request_stop(commander: Any, stop_mode: str, mode_now: str, timeout_s: float, reason: StopReason) -> str:
    """Ask for ``stop_mode`` (HOLD/LAND) within ``timeout_s`` wall seconds.

    After OFFBOARD_LEFT or PILOT_TAKEOVER nothing is requested: a pilot or the autopilot's failsafe
    chose the new mode ``mode_now``, and the companion must not take the vehicle back from them.
    """
    if reason in (StopReason.OFFBOARD_LEFT, StopReason.PILOT_TAKEOVER):
        return f"not requested: the vehicle is in {mode_now}, chosen by someone else"
    return await bounded(commander.stop(stop_mode), timeout_s, reason)


async def disarm_if_grounded(commander: Any, armed_by_flight: bool, engaged: bool, timeout_s: float,
                             reason: StopReason) -> str:
    """Disarm a vehicle the flight armed and never flew (OFFBOARD never engaged).

    E.g. OFFBOARD_REJECTED after arming (PX4 >= 1.14 with ``--inner torque``) would otherwise leave it
    armed on the ground until the autopilot's own auto-disarm.
    """
    if not armed_by_flight or engaged:
        return "not needed"
    return await bounded(commander.disarm(), timeout_s, reason)
