"""MavlinkCodec: real pymavlink framing in and out, bad input counted, signing."""

import pytest

from ddpi_mav.link.codec import MavlinkCodec


def _pair():
    return MavlinkCodec(1, 1), MavlinkCodec()


def _attitude(ap, ms=1000):
    return ap.encode(ap.mav.attitude_encode(ms, 0.1, -0.2, 0.3, 0.01, 0.02, 0.03))


def test_round_trip_keeps_fields_ids_and_sequence():
    ap, gcs = _pair()
    frames = [_attitude(ap, ms) for ms in (10, 20, 30)]
    msgs = [m for f in frames for m in gcs.feed(f)]
    assert [m.time_boot_ms for m in msgs] == [10, 20, 30]
    assert [m.get_header().seq for m in msgs] == [0, 1, 2]
    assert {(m.get_srcSystem(), m.get_srcComponent()) for m in msgs} == {(1, 1)}
    assert msgs[0].pitch == pytest.approx(-0.2)
    assert frames[0][0] == 0xFD  # MAVLink 2 out


def test_mavlink1_frames_are_accepted():
    ap, gcs = _pair()
    frame = ap.encode(ap.mav.heartbeat_encode(2, 12, 29, 50593792, 3), force_mavlink1=True)
    assert frame[0] == 0xFE
    (msg,) = gcs.feed(frame)
    assert msg.get_type() == "HEARTBEAT" and msg.custom_mode == 50593792
    (msg,) = gcs.feed(frame, datagram=True)
    assert msg.get_type() == "HEARTBEAT" and msg.get_header().seq == 0


def test_bad_crc_and_garbage_are_counted_not_raised():
    ap, gcs = _pair()
    frame = bytearray(_attitude(ap))
    frame[-1] ^= 0xFF
    assert gcs.feed(bytes(frame)) == []
    assert gcs.feed(b"\x00\x01garbage\x02") == []
    assert gcs.bad_frames == 2
    assert len(gcs.feed(_attitude(ap))) == 1
    assert "CRC" in gcs.last_bad_reason or gcs.last_bad_reason


def test_truncated_datagram_does_not_cost_the_next_frame():
    ap = MavlinkCodec(1, 1)
    good = [_attitude(ap, 10), _attitude(ap, 20)]
    truncated = _attitude(ap, 5)[:8]
    stream, datagram = MavlinkCodec(), MavlinkCodec()
    got_stream = [m for d in [truncated, *good] for m in stream.feed(d)]
    got_dgram = [m for d in [truncated, *good] for m in datagram.feed(d, datagram=True)]
    assert [m.time_boot_ms for m in got_dgram] == [10, 20]
    assert datagram.bad_frames == 1
    assert len(got_stream) < 2  # the splice costs a good frame in stream mode


def test_several_frames_in_one_datagram():
    ap, gcs = _pair()
    assert len(gcs.feed(b"".join(_attitude(ap, ms) for ms in range(5)), datagram=True)) == 5


def test_signing_accepts_signed_rejects_unsigned_and_replays():
    key = bytes(range(32))
    ap = MavlinkCodec(1, 1, signing_key=key)
    gcs = MavlinkCodec(signing_key=key)
    signed = _attitude(ap)
    assert signed[2] & 0x01  # incompat flag: signed
    assert len(gcs.feed(signed)) == 1
    assert gcs.feed(signed) == []  # replay
    plain = MavlinkCodec(1, 1)
    assert gcs.feed(_attitude(plain)) == []  # unsigned ATTITUDE rejected
    assert len(gcs.feed(plain.encode(plain.mav.heartbeat_encode(2, 12, 1, 0, 3)))) == 1  # whitelisted
    assert gcs.bad_frames == 2
    assert gcs.signing_stats()["good"] == 1


def test_wrong_key_rejected():
    ap = MavlinkCodec(1, 1, signing_key=b"a" * 32)
    gcs = MavlinkCodec(signing_key=b"b" * 32)
    assert gcs.feed(_attitude(ap)) == [] and gcs.bad_frames == 1


@pytest.mark.parametrize("datagram", [False, True])
def test_heartbeat_signed_with_a_wrong_key_is_rejected_although_heartbeat_is_whitelisted(datagram):
    ap = MavlinkCodec(1, 1, signing_key=b"a" * 32)
    gcs = MavlinkCodec(signing_key=b"b" * 32)
    forged = ap.encode(ap.mav.heartbeat_encode(2, 12, 29, 393216, 4))
    assert gcs.feed(forged, datagram=datagram) == [] and gcs.bad_frames == 1


def test_parse_work_per_datagram_is_bounded():
    """A datagram of back-to-back false frame starts costs at most MAX_FALSE_STARTS (+1) bad frames."""
    from ddpi_mav.link.codec import MAX_FALSE_STARTS

    ap, gcs = _pair()
    junk = b"\xfd\x00\x00" + bytes(9)          # claims an empty MAVLink 2 frame with a wrong CRC
    data = junk * 170 + _attitude(ap)            # 2,040 + 40 bytes: 170 false starts before a good frame
    gcs.feed(data, datagram=True)
    assert gcs.bad_frames <= MAX_FALSE_STARTS + 1


def test_frames_of_unknown_ids_come_back_with_their_header():
    """PX4's development-dialect messages the dialect cannot decode still give sender and sequence."""
    ap, gcs = _pair()
    first, unknown, last = _attitude(ap, 1), bytearray(_attitude(ap, 2)), _attitude(ap, 3)
    unknown[7:10] = (380).to_bytes(3, "little")   # an id no installed dialect knows (TIME_ESTIMATE_TO_TARGET)
    frames = gcs.feed_frames(first + bytes(unknown) + last)
    assert [(f.msg is None, f.sysid, f.compid, f.seq, f.msgid) for f in frames] == [
        (False, 1, 1, 0, 30), (True, 1, 1, 1, 380), (False, 1, 1, 2, 30)]
    assert gcs.unknown_frames == 1 and gcs.bad_frames == 0
