"""FlightLogWriter -> file -> stock mcap reader and read_flight_log; truncation recovery."""

import json
import math
import time

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader

from ddpi_mav.errors import LogFormatError
from ddpi_mav.flightlog import FlightLogWriter, LogWriteError, read_flight_log
from ddpi_mav.link.codec import MavlinkCodec
from ddpi_mav.samples import SetpointSample

T0 = 1_700_000_000_000_000_000


def _messages(n=300):
    ap, gcs = MavlinkCodec(1, 1), MavlinkCodec()
    out = []
    for i in range(n):
        out.append(ap.encode(ap.mav.attitude_encode(i * 10, 0.01 * i, 0.0, 0.3, 0.1, 0.2, math.nan)))
        if i % 3 == 0:
            out.append(ap.encode(ap.mav.local_position_ned_encode(i * 10, i, 2.0, -3.0, 0.1, 0.2, 0.3)))
        if i % 100 == 0:
            out.append(ap.encode(ap.mav.heartbeat_encode(2, 12, 29, 50593792, 3)))
            out.append(ap.encode(ap.mav.statustext_encode(6, b"hello")))
        if i % 50 == 0:
            out.append(ap.encode(ap.mav.attitude_target_encode(i * 10, 7, [1, 0, 0, 0], 0, 0, 0, 0.5)))
    return [m for f in out for m in gcs.feed(f)]


def _write(path, n=300, **kw):
    msgs = _messages(n)
    with FlightLogWriter(path, {"connection": "udpin://x", "trajectory": {"kind": "spiral"}}, **kw) as log:
        for k, m in enumerate(msgs):
            log.write_mavlink(m, T0 + k * 1000, t_boot_s=42.0)
        log.write_setpoint(SetpointSample(1.5, T0 + 5, "attitude", (1.0, 0.0, 0.0, 0.0), 0.55), mode="OFFBOARD")
        log.write_setpoint(SetpointSample(1.6, T0 + 6, "actuator", None, 0.5, (0.1, -0.1, 0.0)))
        log.write_reference(1.5, np.zeros(3), [1.0, 2.0, 3.0], (0.0, 0.0, 0.1), log_time_ns=T0 + 7)
        log.write_event(1.7, "stop", stop_reason="DURATION_ELAPSED", log_time_ns=T0 + 8)
    return msgs


def test_stock_reader_sees_json_with_jsonschema(tmp_path):
    path = tmp_path / "f.mcap"
    msgs = _write(path)
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        topics = {c.topic: c for c in summary.channels.values()}
        assert {"/vehicle/attitude", "/vehicle/local_position", "/vehicle/heartbeat", "/vehicle/attitude_target",
                "/vehicle/statustext", "/ddpi/setpoint", "/ddpi/reference", "/ddpi/event"} <= set(topics)
        assert all(c.message_encoding == "json" for c in topics.values())
        assert all(s.encoding == "jsonschema" for s in summary.schemas.values())
        schema = json.loads(summary.schemas[topics["/vehicle/attitude"].schema_id].data)
        assert schema["properties"]["rollspeed"]["description"] == "float [rad/s]"
        decoded = [json.loads(m.data) for _, c, m in reader.iter_messages(topics=["/vehicle/attitude"])]
    assert len(decoded) == sum(m.get_type() == "ATTITUDE" for m in msgs)
    assert decoded[5]["time_boot_ms"] == 50 and decoded[5]["t_boot_s"] == 0.05
    assert decoded[5]["yawspeed"] is None  # NaN -> null: strict JSON


def test_read_flight_log_columns(tmp_path):
    path = tmp_path / "f.mcap"
    _write(path)
    log = read_flight_log(path)
    assert not log.truncated and log.dropped_bytes == 0
    att = log.topic("/vehicle/attitude")
    assert len(att) == 300 and att["roll"].dtype == np.float64
    np.testing.assert_allclose(att["t_boot_s"], np.arange(300) * 0.01)
    np.testing.assert_array_equal(att.publish_time_ns, np.arange(300) * 10_000_000)
    assert np.isnan(att["yawspeed"]).all()
    assert log.topic("/vehicle/attitude_target")["q"].shape == (6, 4)
    hb = log.topic("/vehicle/heartbeat")
    assert (hb["t_boot_s"] == 42.0).all()  # no own timestamp: the estimate given by the caller
    assert log.topic("/vehicle/statustext")["text"][0] == "hello"
    sp = log.topic("/ddpi/setpoint")
    assert sp["t_send_ns"].dtype == np.int64 and sp["t_send_ns"][0] == T0 + 5
    assert list(sp["kind"]) == ["attitude", "actuator"]
    np.testing.assert_allclose(sp["q_wxyz"][0], [1, 0, 0, 0])
    assert np.isnan(sp["q_wxyz"][1]).all() and np.isnan(sp["torque"][0]).all()
    np.testing.assert_allclose(sp["torque"][1], [0.1, -0.1, 0.0])
    ref = log.topic("/ddpi/reference")
    assert ref["v_ned_m_s"].shape == (1, 3) and np.isnan(ref["euler_d_rad"]).all()
    assert log.topic("/ddpi/event")["stop_reason"][0] == "DURATION_ELAPSED"
    assert log.metadata["ddpi"]["connection"] == "udpin://x"
    assert json.loads(log.metadata["ddpi"]["trajectory"]) == {"kind": "spiral"}
    assert len(log.digest) == 64
    with pytest.raises(LogFormatError, match="no topic /vehicle/nothing"):
        log.topic("/vehicle/nothing")


@pytest.mark.parametrize("fraction", [0.3, 0.55, 0.8, 0.97])
def test_truncated_file_recovers_complete_chunks(tmp_path, fraction):
    path = tmp_path / "f.mcap"
    _write(path, n=3000, chunk_size=16 * 1024)
    full = read_flight_log(path)
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * fraction)])
    log = read_flight_log(cut)
    assert log.truncated and log.dropped_bytes > 0
    # everything before the cut point is recovered, up to about one chunk
    expected = full.message_count * fraction
    assert log.message_count >= expected - 400
    att = log.topic("/vehicle/attitude")
    np.testing.assert_allclose(att["t_boot_s"], np.arange(len(att)) * 0.01)


def test_partial_last_chunk_is_salvaged(tmp_path):
    path = tmp_path / "f.mcap"
    _write(path, n=3000, chunk_size=1 << 30, compression="none", flush_interval_s=1e9)  # one big chunk
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    log = read_flight_log(cut)
    assert log.truncated and log.salvaged_messages > 1000 and log.message_count == log.salvaged_messages
    assert log.dropped_messages_estimate > 1000


def test_time_based_flush_bounds_the_loss(tmp_path):
    """While a writer is open, what was written more than flush_interval_s ago is on disk and readable."""
    path = tmp_path / "live.mcap"
    ap, gcs = MavlinkCodec(1, 1), MavlinkCodec()
    log = FlightLogWriter(path, flush_interval_s=0.05)
    for i in range(50):
        (m,) = gcs.feed(ap.encode(ap.mav.attitude_encode(i, 0, 0, 0, 0, 0, 0)))
        log.write_mavlink(m, time.time_ns())
    time.sleep(0.08)
    log.flush_if_due()
    with open(path, "rb") as f:
        stock = [r for r in _records_until_eof(f)]
    assert sum(type(r).__name__ == "Message" for r in stock) == 50
    assert read_flight_log(path).message_count == 50
    log.close()


def _records_until_eof(f):
    try:
        yield from StreamReader(f).records
    except Exception:  # noqa: BLE001 - a live/truncated file ends without a footer
        return


def test_errors(tmp_path):
    with pytest.raises(LogWriteError, match="cannot create flight log"):
        FlightLogWriter(tmp_path / "missing" / "f.mcap")
    (tmp_path / "text.mcap").write_text("not mcap")
    with pytest.raises(LogFormatError, match="not an MCAP file"):
        read_flight_log(tmp_path / "text.mcap")
    with pytest.raises(LogFormatError, match="cannot read"):
        read_flight_log(tmp_path / "absent.mcap")
