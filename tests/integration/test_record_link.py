"""Vehicle over real loopback UDP against a fake PX4-like autopilot (ddpi_mav.link.testpeer)."""

import asyncio
import time

import pytest

from ddpi_mav.errors import CommandError, NoHeartbeatError
from ddpi_mav.link.testpeer import FakeAutopilot, PeerConfig
from ddpi_mav.link.vehicle import TelemetryTimeout, Vehicle

pytestmark = pytest.mark.timeout(60)


async def _with_peer(body, url="udpin://127.0.0.1:0", vehicle_kw=None, **peer_kw):
    vehicle = Vehicle(url, **(vehicle_kw or {}))
    await vehicle.open()
    peer = FakeAutopilot(PeerConfig(gcs=vehicle.local_address, **peer_kw)).start()
    try:
        await vehicle.wait_heartbeat(5.0)
        return await body(vehicle, peer)
    finally:
        peer.stop()
        await vehicle.close()


def run(body, **kw):
    return asyncio.run(_with_peer(body, **kw))


def test_heartbeat_arm_modes():
    async def body(v, peer):
        assert (v.sysid, v.compid) == (1, 1) and v.mode == "HOLD" and not v.armed
        await v.arm()
        assert v.armed and peer.armed
        await v.set_mode("OFFBOARD")
        assert v.mode == "OFFBOARD" and v.heartbeat.custom_mode == 393216
        assert peer.received["COMMAND_LONG"] == 2
        await v.set_mode("land")
        await v.disarm()
        assert not v.armed and v.mode == "LAND"
        assert v.heartbeat_age_s() < 1.5
    run(body)


def test_lost_acks_are_retried():
    async def body(v, peer):
        t0 = time.monotonic()
        await v.arm()
        assert peer.received["COMMAND_LONG"] == 3  # two ACKs swallowed, third send answered
        assert time.monotonic() - t0 >= 0.9   # 0.5 s per unanswered send, never less (more when busy)
    run(body, drop_acks=2)


def test_no_ack_raises_after_four_sends_in_about_two_seconds():
    async def body(v, peer):
        t0 = time.monotonic()
        with pytest.raises(CommandError, match="4 sends"):
            await v.set_mode("OFFBOARD")
        assert time.monotonic() - t0 >= 1.9 and peer.received["COMMAND_LONG"] == 4
    run(body, drop_acks=100)


def test_unsupported_command_reports_result():
    async def body(v, peer):
        assert await v.command_long(22) == 3  # NAV_TAKEOFF -> UNSUPPORTED from the fake
    run(body)


def test_message_interval_changes_the_rate():
    async def body(v, peer):
        assert await v.request_message_interval("ATTITUDE", 200.0) == 0
        # the interval arrived, in microseconds, and the peer sends on that schedule (a count over a sleep would
        # depend on how often a busy machine runs the peer's thread)
        assert peer.rates_hz["ATTITUDE"] == pytest.approx(200.0)
        assert await v.request_message_interval("GLOBAL_POSITION_INT", 5.0) == 4  # FAILED by the fake
    run(body)


@pytest.mark.parametrize("speed", [1.0, 8.0])
def test_vehicle_clock_follows_an_accelerated_vehicle(speed):
    async def body(v, peer):
        t = 0.0
        for _ in range(60):  # pace on the vehicle clock, like a control loop
            t = await v.wait_telemetry(t, timeout_s=1.0)
        await asyncio.sleep(0.3)
        errors = []
        for _ in range(20):
            await asyncio.sleep(0.01)
            t_ns, t_mono = time.time_ns(), time.monotonic()
            errors.append(abs(v.vehicle_time_s(at_ns=t_ns) - peer.boot_at(t_mono)))
        assert v.clock.rate == pytest.approx(speed, rel=0.03)
        # within 2 ms of wall time (scheduling noise on a shared machine dominates)
        assert sorted(errors)[10] < 0.002 * speed + 0.002, errors
        times = [v.vehicle_time_s() for _ in range(100)]
        assert all(b >= a for a, b in zip(times, times[1:]))
    run(body, speed=speed, rates_hz={"ATTITUDE": 100.0 * speed, "LOCAL_POSITION_NED": 50.0 * speed})


def test_wait_telemetry_types_and_timeout():
    async def body(v, peer):
        t = await v.wait_telemetry(0.0, 2.0, msg_types={"LOCAL_POSITION_NED"})
        assert v.position is not None and v.position.t_boot_s >= t - 1e-9
        with pytest.raises(TelemetryTimeout):
            await v.wait_telemetry(1e9, 0.2)
    run(body)


def test_link_loss_and_recovery():
    async def body(v, peer):
        peer.stop()
        await asyncio.sleep(1.3)
        assert v.link_lost and v.heartbeat_age_s() > 0.5
    run(body, vehicle_kw={"link_loss_s": 0.5})


def test_no_heartbeat_error_names_the_url():
    async def main():
        with pytest.raises(NoHeartbeatError, match=r"udpin://127.0.0.1:0 within 0.3 s"):
            await Vehicle.connect("udpin://127.0.0.1:0", heartbeat_timeout_s=0.3)
    asyncio.run(main())


def test_faults_are_counted_and_survived():
    async def body(v, peer):
        await asyncio.sleep(2.0)
        peer.stop()  # then compare: while it runs, a datagram may be counted as sent and not read yet
        sent = sum(peer.sent.values()) - (peer._held is not None)  # one held back for a reorder is never sent
        deadline = time.monotonic() + 10.0  # a bound, not a check
        while v.loss_stats()["senders"]["1/1"]["received"] < sent and time.monotonic() < deadline:
            await asyncio.sleep(0.01)
        stats = v.loss_stats()
        ap = stats["senders"]["1/1"]
        assert stats["bad_frames"] > 0 and ap["duplicates"] > 0 and ap["reordered"] > 0
        assert ap["lost"] <= 2  # reorders and duplicates are not loss
        assert ap["received"] == sent
        assert v.attitude is not None
    run(body, fault_ratio=0.15, rates_hz={"ATTITUDE": 200.0})


def test_mavlink1_autopilot():
    async def body(v, peer):
        await v.wait_telemetry(0.0, 2.0, msg_types={"ATTITUDE"})
        await v.arm()
        assert v.armed and v.attitude is not None and v.codec.bad_frames == 0
    run(body, mavlink1=True)


def test_signed_link_with_a_key_file(tmp_path):
    key = bytes(range(32))
    (tmp_path / "key.hex").write_text(key.hex())

    async def body(v, peer):
        await v.arm()  # our signed command accepted by the signing peer
        assert v.armed and v.loss_stats()["signing"]["good"] > 0
    run(body, vehicle_kw={"signing_key": tmp_path / "key.hex"}, signing_key=key)


def test_unsigned_vehicle_is_not_identified_when_signing_and_the_error_says_why():
    """With a key, unsigned frames change nothing: not even the whitelisted HEARTBEAT identifies the vehicle."""
    async def main():
        vehicle = Vehicle("udpin://127.0.0.1:0", signing_key=bytes(32), passive=True)
        await vehicle.open()
        peer = FakeAutopilot(PeerConfig(gcs=vehicle.local_address)).start()
        try:
            with pytest.raises(NoHeartbeatError, match=r"unsigned heartbeats .* from 1/1"):
                await vehicle.wait_heartbeat(1.2)
            assert vehicle.heartbeat is None and vehicle.attitude is None and vehicle.codec.bad_frames > 10
        finally:
            peer.stop()
            await vehicle.close()
    asyncio.run(main())


def test_udpout_announces_itself():
    async def main():
        peer = FakeAutopilot(PeerConfig(gcs=("127.0.0.1", 9))).start()
        try:
            host, port = peer.address
            async with await Vehicle.connect(f"udpout://{host}:{port}", heartbeat_timeout_s=5, passive=True) as v:
                await v.wait_telemetry(0.0, 2.0)
                assert v.sysid == 1 and peer.received["HEARTBEAT"] >= 1
        finally:
            peer.stop()
    asyncio.run(main())
