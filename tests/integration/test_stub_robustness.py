"""Garbage, broken frames and MAVLink 2 signing over the wire (issue 3)."""

from __future__ import annotations

import random
import socket
import time

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from tests.integration.test_stub_rawclient import RawClient, connected, start_stub

pytestmark = pytest.mark.timeout(60)
KEY = bytes(range(1, 33))


def _frame(mav, msg) -> bytes:
    buf = msg.pack(mav)
    mav.seq = (mav.seq + 1) % 256
    return buf


def test_ten_thousand_random_bad_and_truncated_datagrams_do_not_stop_it():
    rng = random.Random(3)
    with connected(speed=5.0) as (client, stub):
        mav = client.mav
        client.heartbeat()
        good = [_frame(mav, mav.command_long_encode(1, 1, 512, 0, 148, 0, 0, 0, 0, 0, 0)),
                _frame(mav, mav.heartbeat_encode(6, 8, 0, 0, 0)),
                _frame(mav, mav.set_attitude_target_encode(0, 1, 1, 7, [1, 0, 0, 0], 0, 0, 0, 0.5))]
        garbage = []
        for k in range(10_000):
            kind = k % 5
            if kind < 2:
                data = rng.randbytes(rng.randint(1, 280))
            elif kind == 2:
                data = bytes([rng.choice((0xFD, 0xFE))]) + rng.randbytes(rng.randint(0, 280))
            elif kind == 3:
                f = bytearray(rng.choice(good))
                f[-1] ^= 0xFF  # bad CRC
                data = bytes(f)
            else:
                f = rng.choice(good)
                data = f[: rng.randint(1, len(f) - 1)]  # truncated
            garbage.append(data)
        rx0 = stub.stats()["rx_datagrams"]
        for k, data in enumerate(garbage):
            client.send_bytes(data)
            if k % 200 == 199:  # let the stub drain its socket (a loaded machine would drop the rest)
                deadline = time.monotonic() + 2.0
                while stub.stats()["rx_datagrams"] < rx0 + k + 1 and time.monotonic() < deadline:
                    time.sleep(0.002)
        mark = client.mark()
        ack = client.command(512, 148, timeout=3.0)  # still answering
        assert ack.result == 0
        client.wait("AUTOPILOT_VERSION", after=mark, timeout=1.0)
        stats = stub.stats()
        assert stub._thread.is_alive() and stats["error"] is None
        assert stats["bad_frames"] >= 2000 and stats["rx_datagrams"] > 5000, stats


def test_a_truncated_frame_does_not_swallow_the_next_datagram():
    with connected(speed=5.0) as (client, stub):
        client.heartbeat()
        mav = client.mav
        for _ in range(3):
            partial = _frame(mav, mav.command_long_encode(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))[:8]
            client.send_bytes(partial)
            mark = client.mark()
            client.send_bytes(_frame(mav, mav.command_long_encode(1, 1, 512, 0, 242, 0, 0, 0, 0, 0, 0)))
            assert client.wait("COMMAND_ACK", lambda m: m.command == 512, after=mark, timeout=1.0).result == 0
        assert not stub.truth().armed  # the truncated arm command was dropped, not completed by the next bytes


def test_loss_drops_that_fraction_of_outgoing_datagrams():
    with connected(speed=5.0, loss=0.5, seed=1) as (client, stub):
        client.heartbeat()
        client.wait("ATTITUDE", timeout=3)
        t0, mark = stub.sim_time_s, client.mark()
        while stub.sim_time_s < t0 + 4.0:
            time.sleep(0.01)
        got = len(client.since(mark, "ATTITUDE"))
        s = stub.stats()
    assert 0.4 < s["tx_dropped"] / (s["tx_dropped"] + s["tx_datagrams"]) < 0.6, s
    assert 0.3 * 400 < got < 0.7 * 400  # ATTITUDE at 100 Hz for 4 s of vehicle time, half of it lost


def _until(condition, timeout_s: float = 10.0) -> None:
    """Wait until ``condition()`` holds, at most ``timeout_s`` (a bound: the assertion that follows checks)."""
    deadline = time.monotonic() + timeout_s
    while not condition() and time.monotonic() < deadline:
        time.sleep(0.005)


def _signed_client(stub_addr) -> RawClient:
    c = RawClient(stub_addr=stub_addr)
    s = c.mav.signing
    s.secret_key, s.link_id, s.sign_outgoing = KEY, 7, True
    s.timestamp = int((time.time() - 1420070400) * 100_000)
    return c


def test_signing_signs_output_and_drops_unsigned_bad_and_replayed_input():
    plain = RawClient()
    stub = start_stub(plain, speed=5.0, signing_key=KEY)
    signed = _signed_client(stub.address)
    try:
        plain.heartbeat()  # HEARTBEAT is accepted unsigned (link discovery), so the peer is learned
        plain.wait("HEARTBEAT", timeout=3)  # signed telemetry still parses without the key
        with pytest.raises(AssertionError):
            plain.command(512, 148, timeout=0.6)  # unsigned command: dropped, no ACK
        rejects = stub.stats()["signature_rejects"]
        assert rejects >= 1

        signed.heartbeat()
        assert signed.command(512, 242).result == 0  # correctly signed: handled

        frame = _frame(signed.mav, signed.mav.command_long_encode(1, 1, 31000, 0, 0, 0, 0, 0, 0, 0, 0))
        mark = signed.mark()
        signed.send_bytes(frame)
        signed.send_bytes(frame)  # replay of the same signed frame
        signed.wait("COMMAND_ACK", lambda m: m.command == 31000, after=mark)
        _until(lambda: stub.stats()["signature_rejects"] > rejects)  # the replay handled (after the first, in order)
        acks = [m for m in signed.since(mark, "COMMAND_ACK") if m.command == 31000]
        assert len(acks) == 1 and stub.stats()["signature_rejects"] > rejects

        wrong = bytearray(_frame(signed.mav, signed.mav.command_long_encode(1, 1, 31001, 0, 0, 0, 0, 0, 0, 0, 0)))
        wrong[-1] ^= 0x55  # bad signature
        mark = signed.mark()
        rejects = stub.stats()["signature_rejects"]
        signed.send_bytes(bytes(wrong))
        _until(lambda: stub.stats()["signature_rejects"] > rejects)
        assert stub.stats()["signature_rejects"] > rejects
        assert not [m for m in signed.since(mark, "COMMAND_ACK") if m.command == 31001]

        checker = mavlink2.MAVLink(None)
        checker.robust_parsing = True
        checker.signing.secret_key = KEY
        raw = frame_from_stub(plain)
        assert raw[0] == 0xFD and raw[2] & 0x01  # signed flag
        msgs = checker.parse_buffer(raw)
        assert msgs and all(m.get_type() != "BAD_DATA" for m in msgs)  # verifies with the key
    finally:
        plain.close()
        signed.close()
        stub.stop()


def frame_from_stub(client: RawClient) -> bytes:
    """One raw datagram from the stub, read on a fresh socket that the stub will reply to."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        s.settimeout(3.0)
        mav = mavlink2.MAVLink(None, 245, 190)
        s.sendto(mav.heartbeat_encode(6, 8, 0, 0, 0).pack(mav), client.stub_addr)
        return s.recvfrom(65535)[0]
