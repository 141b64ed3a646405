"""The stub's codec: per-datagram parser reset, counting of bad input, signing keys."""

import hashlib

from pymavlink.dialects.v20 import common as mavlink2

from sitl_stub.codec import Codec, read_signing_key, signing_timestamp


def _frame(msg_fn):
    mav = mavlink2.MAVLink(None, 245, 190)
    return msg_fn(mav).pack(mav)


def test_truncated_datagram_does_not_eat_the_next_and_is_counted():
    codec = Codec()
    hb = _frame(lambda m: m.heartbeat_encode(6, 8, 0, 0, 0))
    assert codec.decode(hb[:7]) == []
    assert [m.get_type() for m in codec.decode(hb)] == ["HEARTBEAT"]
    bad = bytearray(hb)
    bad[-1] ^= 1
    assert codec.decode(bytes(bad)) == [] and codec.stats.bad_frames == 1
    two = hb + _frame(lambda m: m.ping_encode(1, 2, 0, 0))
    assert [m.get_type() for m in codec.decode(two)] == ["HEARTBEAT", "PING"]  # several frames per datagram
    assert codec.decode(b"\x00" * 50) == [] and codec.stats.bad_frames == 2


def test_signed_output_and_unsigned_input_policy():
    key = bytes(range(32))
    codec = Codec()
    codec.enable_signing(key, signing_timestamp(1.8e9))
    out = codec.encode(codec.mav.heartbeat_encode(2, 12, 29, 0, 3, 3))
    assert out[2] & 1 and len(out) == 12 + 9 + 13  # header, payload, CRC, signature
    assert [m.get_type() for m in codec.decode(_frame(lambda m: m.heartbeat_encode(6, 8, 0, 0, 0)))] == ["HEARTBEAT"]
    assert codec.decode(_frame(lambda m: m.command_long_encode(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))) == []
    assert codec.stats.signature_rejects == 1


def test_signing_key_file_formats(tmp_path):
    raw = tmp_path / "raw.key"
    raw.write_bytes(bytes(range(32)))
    hexed = tmp_path / "hex.key"
    hexed.write_text(bytes(range(32)).hex() + "\n")
    phrase = tmp_path / "phrase.key"
    phrase.write_text("correct horse\n")
    assert read_signing_key(raw) == read_signing_key(hexed) == bytes(range(32))
    assert read_signing_key(phrase) == hashlib.sha256(b"correct horse").digest()
