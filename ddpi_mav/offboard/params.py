"""Read one autopilot parameter (PARAM_REQUEST_READ -> PARAM_VALUE) over a Vehicle's link."""

from __future__ import annotations

import asyncio
from typing import Any

#: MAV_PARAM_TYPE_REAL32: the value is a plain float (PX4 sends int32 params bytewise; not handled here)
MAV_PARAM_TYPE_REAL32 = 9


async def read_param(vehicle: Any, name: str, timeout_s: float = 0.5, retries: int = 2) -> float | None:
    """The value of a REAL32 parameter, or None if the vehicle does not answer (never raises)."""
    loop = asyncio.get_running_loop()
    found: asyncio.Future = loop.create_future()

    def on_message(msg: Any, _t_recv_ns: int) -> None:
        if msg.get_type() != "PARAM_VALUE" or found.done():
            return
        param_id = msg.param_id.decode(errors="replace") if isinstance(msg.param_id, bytes) else str(msg.param_id)
        if param_id.rstrip("\x00") == name and msg.param_type == MAV_PARAM_TYPE_REAL32:
            found.set_result(float(msg.param_value))

    vehicle.add_listener(on_message)
    try:
        for _ in range(1 + retries):
            vehicle.send(vehicle.codec.mav.param_request_read_encode(vehicle.sysid, vehicle.compid, name.encode(), -1))
            try:
                return await asyncio.wait_for(asyncio.shield(found), timeout_s)
            except asyncio.TimeoutError:
                continue
        return None
    finally:
        vehicle.remove_listener(on_message)
