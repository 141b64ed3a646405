"""The link next to strangers, over real loopback UDP: reply address, which vehicle, junk, dialect,
identity, signing (issue 13, items 1-3, 5-7b)."""

import asyncio
import socket
import time

import pytest

from ddpi_mav.errors import NoHeartbeatError
from ddpi_mav.link.codec import MavlinkCodec, dialect
from ddpi_mav.link.testpeer import FakeAutopilot, PeerConfig
from ddpi_mav.link.udp import UdpLink
from ddpi_mav.link.url import parse_url
from ddpi_mav.link.vehicle import Vehicle

pytestmark = pytest.mark.timeout(60)
OFFBOARD = 393216


async def _until(condition, timeout_s=10.0):
    """Wait until ``condition()`` holds, at most ``timeout_s`` (a bound: the assertion that follows checks)."""
    deadline = time.monotonic() + timeout_s
    while not condition() and time.monotonic() < deadline:
        await asyncio.sleep(0.01)


class Stray:
    """A stranger's socket on loopback: sends what it is told, counts what comes back."""

    def __init__(self, sysid=42):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.codec = MavlinkCodec(sysid, 1)

    def heartbeat(self, custom_mode=OFFBOARD, status=dialect.MAV_STATE_ACTIVE):
        mav = self.codec.mav
        return self.codec.encode(mav.heartbeat_encode(2, 12, 29, custom_mode, status))

    def send(self, dest, data):
        self.sock.sendto(data, dest)

    def replies(self):
        n = 0
        while True:
            try:
                self.sock.recvfrom(65536)
            except BlockingIOError:
                return n
            n += 1

    def close(self):
        self.sock.close()


async def _stray_traffic(stray, dest, seconds, per_tick=8, min_ticks=40):
    """Garbage, foreign autopilot frames and oversized datagrams, ~per_tick x 200 per second, for ``seconds`` and at
    least ``min_ticks`` ticks (a busy machine runs fewer of them in the time)."""
    end, ticks = time.monotonic() + seconds, 0
    while time.monotonic() < end or ticks < min_ticks:
        ticks += 1
        for k in range(per_tick):
            stray.send(dest, [b"\xfd\x09garbage", stray.heartbeat(), bytes(5000)][k % 3])
        await asyncio.sleep(0.005)


def test_replies_go_only_to_the_vehicle_never_to_a_stray_sender():
    async def main():
        vehicle = Vehicle("udpin://127.0.0.1:0", sysid=1)
        await vehicle.open()
        stray = Stray()
        noise = asyncio.ensure_future(_stray_traffic(stray, vehicle.local_address, 2.0))
        await asyncio.sleep(0.2)   # the stray is heard first
        peer = FakeAutopilot(PeerConfig(gcs=vehicle.local_address)).start()
        try:
            await vehicle.wait_heartbeat(5.0)
            await vehicle.arm()
            await vehicle.set_mode("OFFBOARD")
            for _ in range(200):
                vehicle.send(vehicle.codec.mav.set_attitude_target_encode(0, 1, 1, 7, [1, 0, 0, 0], 0, 0, 0, 0.5))
                await asyncio.sleep(0.005)
            await noise
            await _until(lambda: peer.received["SET_ATTITUDE_TARGET"] >= 200)  # the peer's thread reads them
            assert stray.replies() == 0
            assert peer.received["SET_ATTITUDE_TARGET"] == 200 and peer.armed
            stats = vehicle.loss_stats()
            assert stats["socket"]["from_others"] > 100 and stats["reply_address"].endswith(f":{peer.address[1]}")
            assert stats["others"]["frames_foreign"] > 50
        finally:
            noise.cancel()
            peer.stop()
            stray.close()
            await vehicle.close()
    asyncio.run(main())


@pytest.mark.parametrize("wanted", [None, 1])
def test_which_vehicle_sysid_flag_and_the_warning_naming_every_autopilot(wanted):
    async def main():
        warnings = []
        vehicle = Vehicle("udpin://127.0.0.1:0", passive=True, sysid=wanted, warn=warnings.append)
        await vehicle.open()
        stray = Stray()
        stray.send(vehicle.local_address, stray.heartbeat())   # sysid 42 heard first
        await asyncio.sleep(0.1)
        peer = FakeAutopilot(PeerConfig(gcs=vehicle.local_address)).start()
        try:
            await vehicle.wait_heartbeat(5.0)
            await asyncio.sleep(0.3)   # the peer's first heartbeat
            for _ in range(3):
                stray.send(vehicle.local_address, stray.heartbeat())
                await asyncio.sleep(0.05)
            if wanted is None:  # the warning comes once the peer's heartbeat is heard too
                await _until(lambda: any("42/1" in w and "1/1" in w for w in warnings))
                assert vehicle.sysid == 42 and any("42/1" in w and "1/1" in w for w in warnings)
            else:
                assert vehicle.sysid == 1 and vehicle.mode == "HOLD" and not warnings
        finally:
            peer.stop()
            stray.close()
            await vehicle.close()
    asyncio.run(main())


def test_oversized_datagrams_are_dropped_unread_and_kernel_drops_are_counted():
    async def main():
        got = []
        link = await UdpLink.open(parse_url("udpin://127.0.0.1:0"), lambda d, a, t: got.append(len(d)))
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
            tx.sendto(bytes(65000), link.local_address)
            tx.sendto(bytes(100), link.local_address)
            await _until(lambda: got)
            assert got == [100] and link.oversized == 1
            for _ in range(20000):   # the loop does not read meanwhile: the receive queue overflows
                tx.sendto(bytes(1000), link.local_address)
            await asyncio.sleep(0.3)
            tx.sendto(bytes(10), link.local_address)   # queued after the drops: carries their count
            await _until(lambda: got[-1] == 10)
        stats = link.stats()
        link.close()
        assert stats["os_dropped"] > 0
        assert stats["datagrams"] + stats["os_dropped"] == 20003
    asyncio.run(main())


def test_undecodable_px4_messages_are_not_counted_as_lost():
    async def main():
        vehicle = Vehicle("udpin://127.0.0.1:0", passive=True)
        await vehicle.open()
        ap = MavlinkCodec(1, 1)
        try:
            with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
                tx.sendto(ap.encode(ap.mav.heartbeat_encode(2, 12, 29, 0, 3)), vehicle.local_address)
                for i in range(300):
                    frame = bytearray(ap.encode(ap.mav.attitude_encode(i, 0, 0, 0, 0, 0, 0)))
                    if i % 3 == 0:
                        frame[7:10] = (380 + i % 2 * 31).to_bytes(3, "little")   # ids 380 / 411
                    tx.sendto(bytes(frame), vehicle.local_address)
                    await asyncio.sleep(0.001)
            await _until(lambda: vehicle.loss_stats()["vehicle"]["received"] >= 301)
            stats = vehicle.loss_stats()
            assert stats["vehicle"]["lost"] == 0 and stats["vehicle"]["received"] == 301
        finally:
            await vehicle.close()
    asyncio.run(main())


def test_identifies_as_an_onboard_controller_of_the_vehicle():
    async def main():
        vehicle = Vehicle("udpin://127.0.0.1:0")
        await vehicle.open()
        ap = MavlinkCodec(1, 1)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as rx:
            rx.setblocking(False)
            rx.sendto(ap.encode(ap.mav.heartbeat_encode(2, 12, 29, 0, 3)), vehicle.local_address)
            beats = []

            def heard():  # our 1 Hz heartbeat goes out once the vehicle is pinned
                while True:
                    try:
                        data = rx.recvfrom(4096)[0]
                    except BlockingIOError:
                        return bool(beats)
                    beats.extend(m for m in ap.feed(data, datagram=True) if m.get_type() == "HEARTBEAT")

            await _until(heard)
            await vehicle.close()
        hb = beats[0]
        assert vehicle.loss_stats()["others"]["own_echoes"] == 0
        assert hb.type == dialect.MAV_TYPE_ONBOARD_CONTROLLER and hb.autopilot == dialect.MAV_AUTOPILOT_INVALID
        assert (hb.get_srcSystem(), hb.get_srcComponent()) == (1, dialect.MAV_COMP_ID_ONBOARD_COMPUTER)
    asyncio.run(main())


def test_a_heartbeat_signed_with_a_wrong_key_identifies_nothing():
    async def main():
        vehicle = Vehicle("udpin://127.0.0.1:0", passive=True, signing_key=b"a" * 32)
        await vehicle.open()
        peer = FakeAutopilot(PeerConfig(gcs=vehicle.local_address, signing_key=b"b" * 32)).start()
        try:
            with pytest.raises(NoHeartbeatError, match="frames signed with another key"):
                await vehicle.wait_heartbeat(1.5)
            assert vehicle.heartbeat is None and vehicle.loss_stats()["signing"]["bad"] >= 1
        finally:
            peer.stop()
            await vehicle.close()
    asyncio.run(main())


def test_with_a_key_an_unsigned_heartbeat_cannot_fake_a_mode_change():
    async def main():
        key = bytes(range(32))
        vehicle = Vehicle("udpin://127.0.0.1:0", signing_key=key)
        await vehicle.open()
        peer = FakeAutopilot(PeerConfig(gcs=vehicle.local_address, signing_key=key)).start()
        forger = Stray(sysid=1)   # claims to be the vehicle, unsigned (HEARTBEAT is on the whitelist)
        try:
            await vehicle.wait_heartbeat(5.0)
            for _ in range(10):
                forger.send(vehicle.local_address, forger.heartbeat(OFFBOARD))
                await asyncio.sleep(0.02)
            assert vehicle.mode == "HOLD" and vehicle.loss_stats()["others"]["unsigned_ignored"] >= 10
        finally:
            peer.stop()
            forger.close()
            await vehicle.close()
    asyncio.run(main())


def test_hostile_benchmark_record_keeps_the_vehicle_and_only_the_vehicle():
    """tools/bench_hostile.py, short: ~1,100 datagrams/s, 10 % of 65,000 B, blasts, sysid 42 heard first."""
    from tools.bench_hostile import run as bench

    (r,) = bench(scenarios=("record",), rate=1100.0, seconds=2.5, sysid=1)
    assert r["exit"] == 0 and r["stray_oversized"] > 100
    assert r["vehicle_logged"] >= 0.99 * r["vehicle_sent"] > 0
    assert r["foreign_logged"] == 0 and r["stray_replies"] == 0
    assert "vehicle 1:" in r["summary"][0] and "(autopilots 42/1)" in r["summary"][1]
