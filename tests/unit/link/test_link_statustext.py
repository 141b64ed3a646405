"""STATUSTEXT chunks as the stub (like PX4) sends them, framed and parsed by real pymavlink codecs."""

from ddpi_mav.link.codec import MavlinkCodec
from ddpi_mav.link.statustext import StatusTextJoiner
from sitl_stub import statustext as stub_text

LONG = "Switching to Offboard is currently not available: no offboard signal"


def _frames(text: str, text_id: int) -> list:
    vehicle, gcs = MavlinkCodec(1, 1), MavlinkCodec()
    out = []
    for c in stub_text.split(6, text, text_id):
        raw = vehicle.encode(vehicle.mav.statustext_encode(c.severity, c.text, c.id, c.chunk_seq))
        out += gcs.feed(raw, datagram=True)
    return out


def test_a_long_text_arrives_whole_once_its_last_chunk_is_in():
    msgs = _frames(LONG, 7)
    assert len(msgs) == 2
    joiner = StatusTextJoiner()
    assert [joiner.feed(m, (1, 1)) for m in msgs] == [None, LONG]


def test_interleaved_texts_and_senders_are_kept_apart_and_short_texts_pass_through():
    a, b = _frames(LONG, 3), _frames(LONG.upper(), 3)
    joiner = StatusTextJoiner()
    assert joiner.feed(a[0], (1, 1)) is None and joiner.feed(b[0], (2, 1)) is None
    assert joiner.feed(b[1], (2, 1)) == LONG.upper() and joiner.feed(a[1], (1, 1)) == LONG
    (short,) = _frames("Armed by external command", 0)
    assert joiner.feed(short) == "Armed by external command"
