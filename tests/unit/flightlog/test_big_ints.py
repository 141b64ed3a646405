"""Integers beyond 2**53 survive readers that parse JSON numbers as doubles (JavaScript, Foxglove).

Such values are logged as exact decimal strings; the project's reader returns exact integers
from those and from logs written before, where they were JSON numbers.
"""

from __future__ import annotations

import json

import numpy as np
from jsonschema import Draft202012Validator
from mcap.reader import make_reader
from mcap.writer import Writer

from ddpi_mav.flightlog import FlightLogWriter, read_flight_log
from ddpi_mav.link.codec import MavlinkCodec
from ddpi_mav.samples import SetpointSample

BIG = 2**60 + 1  # a double holds 2**60, not 2**60 + 1
assert float(BIG) != BIG


def _as_javascript(raw: bytes) -> dict:
    """What ``JSON.parse`` gives: every JSON number a double."""
    return json.loads(raw, parse_int=float)


def _write(path):
    ap, gcs = MavlinkCodec(1, 1), MavlinkCodec()
    (timesync,) = gcs.feed(ap.encode(ap.mav.timesync_encode(2_000_000, BIG)))  # tc1 vehicle ns, ts1 host ns
    (version,) = gcs.feed(ap.encode(ap.mav.autopilot_version_encode(
        0, 0, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 2**64 - 1)))  # uid: a uint64 beyond 2**63
    with FlightLogWriter(path) as log:
        log.write_mavlink(timesync, BIG + 10)
        log.write_mavlink(version, BIG + 11)
        log.write_setpoint(SetpointSample(1.5, BIG, "attitude", (1.0, 0.0, 0.0, 0.0), 0.5))
        log.write("/ddpi/reference", {"t_boot_s": 1.5, "t_send_ns": BIG, "p_ned_m": [0, 0, 0]}, BIG)
        log.write_event(1.6, "stop", stop_reason="USER_ABORT", t_detected_ns=BIG, log_time_ns=BIG + 20)


def _raw(path):
    with open(path, "rb") as f:
        return {c.topic: (json.loads(s.data), m.data) for s, c, m in make_reader(f).iter_messages()}


def test_a_double_precision_reader_gets_every_big_integer_exactly(tmp_path):
    path = tmp_path / "f.mcap"
    _write(path)
    raw = _raw(path)
    for topic, field, value in (("/ddpi/setpoint", "t_send_ns", BIG), ("/ddpi/reference", "t_send_ns", BIG),
                                ("/ddpi/event", "t_detected_ns", BIG), ("/vehicle/timesync", "ts1", BIG),
                                ("/vehicle/autopilot_version", "uid", 2**64 - 1)):
        schema, data = raw[topic]
        as_js = _as_javascript(data)[field]
        assert int(as_js) == value, f"{topic}.{field}: a double reader gets {as_js!r}"
        assert not list(Draft202012Validator(schema).iter_errors(json.loads(data))), topic
    assert _as_javascript(raw["/vehicle/timesync"][1])["tc1"] == 2_000_000  # small integers stay numbers


def test_the_reader_returns_exact_integers(tmp_path):
    path = tmp_path / "f.mcap"
    _write(path)
    log = read_flight_log(path)
    sp = log.topic("/ddpi/setpoint")
    assert sp["t_send_ns"].dtype == np.int64 and int(sp["t_send_ns"][0]) == BIG
    assert int(log.topic("/ddpi/reference")["t_send_ns"][0]) == BIG
    assert int(log.topic("/vehicle/timesync")["ts1"][0]) == BIG
    assert log.topic("/vehicle/timesync")["tc1"][0] == 2_000_000.0
    uid = log.topic("/vehicle/autopilot_version")["uid"]
    assert uid.dtype == np.uint64 and int(uid[0]) == 2**64 - 1
    assert int(log.topic("/ddpi/event")["t_detected_ns"][0]) == BIG


def test_logs_with_big_json_numbers_still_read_exactly(tmp_path):
    """Logs written before the change hold the big integers as JSON numbers."""
    path = tmp_path / "old.mcap"
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        schema = {"title": "ddpi.Setpoint", "type": "object", "properties": {"t_send_ns": {"type": "integer"}}}
        channel = w.register_channel("/ddpi/setpoint", "json", w.register_schema("ddpi.Setpoint", "jsonschema",
                                                                                  json.dumps(schema).encode()))
        for k in range(2):
            w.add_message(channel, BIG + k, f'{{"t_boot_s": 1.0, "t_send_ns": {BIG + k}}}'.encode(), BIG + k)
        w.finish()
    t = read_flight_log(path).topic("/ddpi/setpoint")["t_send_ns"]
    assert t.dtype == np.int64 and [int(v) for v in t] == [BIG, BIG + 1]
