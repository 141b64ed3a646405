"""The fast per-class JSON encoder agrees with the pymavlink message for every common message type."""

import json
import math
import random

import pytest

from ddpi_mav.flightlog.schema import mavlink_schema, message_encoder
from ddpi_mav.link.codec import MavlinkCodec, dialect
from ddpi_mav.link.message_fields import message_fields


def _random_message(cls, rng):
    args = []
    for f in message_fields(cls):
        def one():
            if f.c_type == "char":
                return bytes(rng.choice(b'abc"\\\\ xyz') for _ in range(rng.randint(0, f.array_length)))
            if f.c_type in ("float", "double"):
                return rng.choice([0.0, 1.0, -2.5e-7, 3.14159, 1e30, float("nan")])
            bits = int("".join(c for c in f.c_type if c.isdigit()))
            lo = -(2 ** (bits - 1)) if f.c_type.startswith("int") else 0
            return rng.randint(lo, lo + 2 ** bits - 1)
        if f.c_type == "char":
            args.append(one())
        elif f.array_length:
            args.append([one() for _ in range(f.array_length)])
        else:
            args.append(one())
    return cls(*args)


CLASSES = sorted(dialect.mavlink_map.values(), key=lambda c: c.id)


@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.msgname)
def test_encoder_round_trips_through_the_wire(cls):
    rng = random.Random(cls.id)
    ap, gcs = MavlinkCodec(1, 1), MavlinkCodec()
    msgs = gcs.feed(ap.encode(_random_message(cls, rng)))
    assert len(msgs) == 1
    msg = msgs[0]
    encode = message_encoder(cls)
    for t_boot in (None, 12.345):
        doc = json.loads(encode(msg, t_boot), parse_constant=lambda c: pytest.fail(f"non-strict JSON {c}"))
        assert doc["t_boot_s"] == t_boot
        props = mavlink_schema(cls)["properties"]
        assert set(doc) == set(props)
        for name in cls.fieldnames:
            _same(getattr(msg, name), doc[name], name)


def _same(value, logged, name):
    if isinstance(value, list):
        assert isinstance(logged, list) and len(logged) == len(value), name
        for a, b in zip(value, logged):
            _same(a, b, name)
    elif isinstance(value, float):
        if math.isnan(value):
            assert logged is None, name
        else:
            assert logged == pytest.approx(value, rel=1e-7), name
    elif isinstance(value, (bytes, bytearray)):
        assert logged == value.decode("utf-8", errors="backslashreplace"), name
    elif isinstance(value, int) and abs(value) > 2**53 - 1:  # beyond a double's exact integers: the string
        assert logged == str(value), name
    else:
        assert logged == value, name
