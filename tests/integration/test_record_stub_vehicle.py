"""Vehicle against the real sitl_stub in-process: commands, and the clock estimate at x1 and x10."""

import asyncio
import statistics

import pytest

from ddpi_mav.link.vehicle import Vehicle
from sitl_stub.server import StubConfig, StubServer

pytestmark = pytest.mark.timeout(60)


async def _session(speed, body):
    vehicle = Vehicle("udpin://127.0.0.1:0")
    await vehicle.open()
    try:
        with StubServer(StubConfig(bind=("127.0.0.1", 0), gcs=vehicle.local_address, speed=speed)) as stub:
            await vehicle.wait_heartbeat(5.0)
            return await body(vehicle, stub)
    finally:
        await vehicle.close()


def test_arm_mode_disarm_against_the_stub():
    async def body(v, stub):
        assert (v.sysid, v.compid) == (1, 1)
        await v.arm()
        assert stub.truth().armed
        await v.set_mode("HOLD")
        await v.disarm()
        assert not v.armed and not stub.truth().armed
        assert v.loss_stats()["senders"]["1/1"]["lost"] == 0
    asyncio.run(_session(1.0, body))


@pytest.mark.parametrize("speed", [1.0, 10.0])
def test_vehicle_time_follows_the_stub_clock(speed):
    async def body(v, stub):
        t = 0.0
        for _ in range(100):  # pace on the vehicle clock
            t = await v.wait_telemetry(t, timeout_s=2.0, msg_types={"ATTITUDE"})
        errors = []
        for _ in range(60):
            await asyncio.sleep(0.007)
            errors.append(v.vehicle_time_s() - stub.sim_time_s)
        s = stub.stats()
        achieved = s["sim_time_s"] / s["wall_time_s"]
        assert v.clock.rate == pytest.approx(achieved, rel=0.15)
        # the stub computes physics in bursts and may slip under load; the median is what pacing sees
        assert abs(statistics.median(errors)) < 0.003 * speed + 0.002, errors
    asyncio.run(_session(speed, body))
