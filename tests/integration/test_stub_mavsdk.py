"""MAVSDK 4.x (the real ctypes library, asyncio API) flies the stub: connect, telemetry, arm, offboard
attitude held for 5 s of wall time (MAVSDK's own watchdog runs on wall time), stop -> HOLD (issue 3)."""

from __future__ import annotations

import asyncio
import socket
import time

import pytest

mavsdk_asyncio = pytest.importorskip("mavsdk.asyncio")
from mavsdk.asyncio import ComponentType, Configuration, Mavsdk  # noqa: E402
from mavsdk.asyncio.plugins.action import ActionAsync  # noqa: E402
from mavsdk.asyncio.plugins.offboard import Attitude, OffboardAsync  # noqa: E402
from mavsdk.asyncio.plugins.telemetry import FlightMode, TelemetryAsync  # noqa: E402

from sitl_stub.server import StubConfig, StubServer  # noqa: E402

pytestmark = pytest.mark.timeout(60)


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


async def _first(agen, timeout=5.0):
    async def get():
        async for item in agen:
            return item
    return await asyncio.wait_for(get(), timeout)


async def _scenario(port: int, stub: StubServer) -> dict:
    out: dict = {}
    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(config) as mavsdk:
        await mavsdk.add_any_connection(f"udpin://127.0.0.1:{port}")
        system = await mavsdk.first_autopilot(10.0)
        assert system is not None, "no autopilot discovered"
        telemetry, action, offboard = TelemetryAsync(system), ActionAsync(system), OffboardAsync(system)
        out["position"] = await _first(telemetry.subscribe_position())
        out["ned"] = await _first(telemetry.subscribe_position_velocity_ned())
        out["attitude"] = await _first(telemetry.subscribe_attitude_euler())
        out["health_all_ok"] = await _first(_until(telemetry.subscribe_health_all_ok(), True), 5.0)
        out["armable"] = (await _first(telemetry.subscribe_health())).is_armable
        out["takeoff_alt_m"] = await action.get_takeoff_altitude()
        await action.arm()
        out["armed"] = await _first(telemetry.subscribe_armed())
        await offboard.set_attitude(Attitude(0.0, 0.0, 0.0, 0.51))
        await offboard.start()
        modes = []
        t_end, t_end_vehicle = time.monotonic() + 5.0, stub.truth().t_boot_s + 5.0
        async for mode in telemetry.subscribe_flight_mode():  # reported on every heartbeat
            modes.append(mode)
            # 5 s held (MAVSDK's watchdog runs on wall time), 4 heartbeats and 5 s of flight (vehicle time, which
            # the stub runs slower than real time on a busy machine) seen
            if time.monotonic() >= t_end and len(modes) >= 4 and stub.truth().t_boot_s >= t_end_vehicle:
                break
        out["modes"] = modes
        out["active"] = await offboard.is_active()
        out["climbed_m"] = -stub.truth().p_ned_m[2]
        await offboard.stop()
        out["after_stop"] = await _first(_until(telemetry.subscribe_flight_mode(), FlightMode.HOLD), 5.0)
    return out


async def _until(agen, value):
    async for item in agen:
        if item == value:
            yield item


def test_mavsdk_connects_arms_holds_offboard_for_5_s_and_stops_to_hold():
    port = _free_udp_port()
    stub = StubServer(StubConfig(bind=("127.0.0.1", 0), gcs=("127.0.0.1", port), speed=1.0)).start()
    try:
        out = asyncio.run(asyncio.wait_for(_scenario(port, stub), 100.0))  # a hang bound
    finally:
        stub.stop()
    assert abs(out["position"].latitude_deg - 47.397742) < 1e-5 and out["position"].relative_altitude_m == 0
    assert out["ned"].position.down_m == 0.0 and out["attitude"].roll_deg == 0.0
    assert out["health_all_ok"] is True and out["armable"] is True  # SYS_STATUS bits + HOME_POSITION answered
    assert out["takeoff_alt_m"] == 2.5  # PARAM_REQUEST_READ MIS_TAKEOFF_ALT
    assert out["armed"] is True
    assert len(out["modes"]) >= 4 and all(m == FlightMode.OFFBOARD for m in out["modes"][1:]), out["modes"]
    assert out["active"] is True  # MAVSDK's heartbeat watchdog never stopped the stream
    assert out["climbed_m"] > 1.0  # thrust 0.51 > hover 0.5003: the vehicle really flew
    assert out["after_stop"] == FlightMode.HOLD
