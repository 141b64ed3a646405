"""MavlinkCodec.feed_stream: a byte stream (TCP, serial) cut at arbitrary points, noise, signing."""

import random

from ddpi_mav.link.codec import MavlinkCodec


def _stream(n=40, signed_key=None):
    ap = MavlinkCodec(1, 1, signing_key=signed_key)
    frames = [ap.encode(ap.mav.attitude_encode(ms, 0.1, -0.2, 0.3, 0.01, 0.02, 0.03)) for ms in range(n)]
    frames += [ap.encode(ap.mav.heartbeat_encode(2, 12, 29, 50593792, 3), force_mavlink1=True)]
    return frames


def _times(frames):
    return [f.msg.time_boot_ms for f in frames if f.msg is not None and f.msg.get_type() == "ATTITUDE"]


def test_frames_split_across_reads_and_several_per_read_all_come_out_once():
    data = b"".join(_stream())
    rng = random.Random(1)
    gcs, got, pos = MavlinkCodec(), [], 0
    while pos < len(data):
        step = rng.choice([1, 2, 7, 30, 100, 400])
        got += gcs.feed_stream(data[pos:pos + step])
        pos += step
    assert _times(got) == list(range(40))
    assert got[-1].msg.get_type() == "HEARTBEAT"
    assert gcs.bad_frames == 0 and gcs.frames_received == 41


def test_noise_and_a_corrupted_frame_cost_only_that_frame():
    frames = _stream(10)
    broken = bytearray(frames[3])
    broken[12] ^= 0x55                      # payload byte: CRC fails
    data = b"\x00\xfd\x13garbage" + b"".join(frames[:3]) + bytes(broken) + b"".join(frames[4:])
    gcs = MavlinkCodec()
    got = gcs.feed_stream(data[:50]) + gcs.feed_stream(data[50:])
    assert _times(got) == [0, 1, 2, 4, 5, 6, 7, 8, 9]
    assert 1 <= gcs.bad_frames <= 4


def test_reset_stream_forgets_a_partial_frame():
    frames = _stream(2)
    gcs = MavlinkCodec()
    assert gcs.feed_stream(frames[0][:10]) == []
    gcs.reset_stream()
    assert _times(gcs.feed_stream(frames[1])) == [1]


def test_signed_stream_verifies_and_a_wrong_key_is_rejected_frame_by_frame():
    key = bytes(range(32))
    data = b"".join(_stream(5, signed_key=key))
    good = MavlinkCodec(signing_key=key)
    assert _times(good.feed_stream(data)) == list(range(5))
    wrong = MavlinkCodec(signing_key=bytes(32))
    assert _times(wrong.feed_stream(data)) == []
    assert wrong.bad_frames == 5            # one per signed frame, no resync inside them
