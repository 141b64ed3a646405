"""Foxglove-native topics: schemas as published, frames right, every message valid in a real log."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from ddpi_mav.flightlog import FlightLogWriter, read_flight_log
from ddpi_mav.flightlog import foxglove as fx
from ddpi_mav.flightlog.mirror import FoxgloveMirror
from ddpi_mav.frames import quat_from_euler
from ddpi_mav.link.codec import MavlinkCodec
from ddpi_mav.samples import SetpointSample
from foxglove_check import check_foxglove_log, foxglove_messages, in_world, published_schema

T0 = 1_700_000_000_000_000_000
FOXGLOVE_SCHEMAS = ("foxglove.PoseInFrame", "foxglove.PosesInFrame", "foxglove.FrameTransforms",
                    "foxglove.LocationFix", "foxglove.Log")


def _structure(schema):
    """A schema without its prose (descriptions, comments): names, types, bounds, enums."""
    if isinstance(schema, dict):
        return {k: _structure(v) for k, v in schema.items() if k not in ("description", "$comment")}
    if isinstance(schema, list):
        return [_structure(v) for v in schema]
    return schema


@pytest.mark.parametrize("name", FOXGLOVE_SCHEMAS)
def test_logged_schemas_are_the_published_ones(name):
    assert _structure(fx.SCHEMAS[name]) == _structure(published_schema(name))


def test_frames_put_ned_data_upright_in_the_world():
    """A vehicle at NED (1, 2, -3) yawed 90 deg (nose east): its nose 1 m ahead is east of it, 3 m up."""
    q = quat_from_euler(0.0, 0.0, math.pi / 2)
    tf = fx.frame_transforms(T0, (1.0, 2.0, -3.0), q)["transforms"]
    np.testing.assert_allclose(in_world(tf, "ned", (1.0, 0.0, 0.0)), [0.0, 1.0, 0.0], atol=1e-12)  # north
    np.testing.assert_allclose(in_world(tf, "ned", (0.0, 0.0, 1.0)), [0.0, 0.0, -1.0], atol=1e-12)  # down
    np.testing.assert_allclose(in_world(tf, "base_link_frd"), [2.0, 1.0, 3.0], atol=1e-12)  # ENU
    np.testing.assert_allclose(in_world(tf, "base_link_frd", (1.0, 0.0, 0.0)), [3.0, 1.0, 3.0], atol=1e-12)
    np.testing.assert_allclose(in_world(tf, "base_link", (0.0, 0.0, 1.0)), [2.0, 1.0, 4.0], atol=1e-12)  # FLU up
    np.testing.assert_allclose(in_world(tf, "base_link", (0.0, 1.0, 0.0)), [2.0, 2.0, 3.0], atol=1e-12)  # left: north


def _flight_messages():
    """A short synthetic flight as the autopilot sends it, decoded by the real codec."""
    ap, gcs = MavlinkCodec(1, 1), MavlinkCodec()
    frames = [ap.encode(ap.mav.heartbeat_encode(2, 12, 29, 65536 * 3, 3))]
    for i in range(200):
        t_ms, yaw = 1000 + 10 * i, 0.01 * i
        frames.append(ap.encode(ap.mav.attitude_encode(t_ms, 0.02, -0.01, yaw, 0.0, 0.0, 0.1)))
        if i == 100:  # an estimator without a position: nothing for Foxglove (it wants numbers)
            frames.append(ap.encode(ap.mav.local_position_ned_encode(t_ms, math.nan, 0.0, -2.5, 0, 0, 0)))
        frames.append(ap.encode(ap.mav.local_position_ned_encode(t_ms, 0.01 * i, 0.0, -2.5, 1.0, 0.0, 0.0)))
        if i % 5 == 0:
            frames.append(ap.encode(ap.mav.global_position_int_encode(t_ms, 473977420, 85455940, 490000 + 2500,
                                                                      2500, 100, 0, 0, 0)))
    frames.append(ap.encode(ap.mav.heartbeat_encode(2, 12, 29 | 128, 6 << 16, 4)))
    long = b"Preflight Fail: offboard not available: no offboard signal at all"  # 65 bytes: two chunks
    frames.append(ap.encode(ap.mav.statustext_encode(4, long[:50], 7, 0)))
    frames.append(ap.encode(ap.mav.statustext_encode(4, long[50:], 7, 1)))
    frames.append(ap.encode(ap.mav.statustext_encode(6, b"Takeoff detected")))
    return [m for f in frames for m in gcs.feed(f)]


def _write_flight(path, inner="autopilot"):
    with FlightLogWriter(path, {"command": "test"}) as log:
        for k, msg in enumerate(_flight_messages()):
            t_ns = T0 + 1_000_000 * k
            log.write_mavlink(msg, t_ns)
            if msg.get_type() == "LOCAL_POSITION_NED":
                t = msg.time_boot_ms * 1e-3
                q = tuple(quat_from_euler(0.0, 0.05, 0.0)) if inner == "autopilot" else None
                torque = None if q else (0.1, 0.0, 0.0)
                log.write_setpoint(SetpointSample(t, t_ns + 1, "attitude" if q else "actuator", q, 0.6, torque))
                log.write(  # as the streamer logs it
                    "/ddpi/reference", {"t_boot_s": t, "t_send_ns": t_ns + 1, "phase": "track",
                                        "p_ned_m": [msg.x + 0.1, 0.0, -2.5], "v_ned_m_s": [1.0, 0, 0],
                                        "a_ned_m_s2": [0, 0, 0], "yaw_d_rad": 0.0, "euler_d_rad": [0.0, 0.05, 0.0]},
                    t_ns + 1)
        log.write_event(3.0, "stop", stop_reason="GEOFENCE", log_time_ns=T0 + 10**9, detail="outside the box")


@pytest.mark.parametrize("inner", ["autopilot", "torque"])
def test_every_foxglove_message_of_a_log_is_valid(tmp_path, inner):
    path = tmp_path / "f.mcap"
    _write_flight(path, inner)
    counts = check_foxglove_log(path)
    assert set(counts) == set(FOXGLOVE_SCHEMAS)
    msgs = foxglove_messages(path)
    topics = {topic for entries in msgs.values() for topic, _, _ in entries}
    assert topics == {"/foxglove/tf", "/foxglove/pose", "/foxglove/path", "/foxglove/reference/pose",
                      "/foxglove/reference/path", "/foxglove/setpoint/attitude", "/foxglove/location",
                      "/foxglove/log"}
    # 200 positions over 2 s of vehicle time at the 25 Hz cap
    assert counts["foxglove.FrameTransforms"] == 50
    last_tf = msgs["foxglove.FrameTransforms"][-1][2]["transforms"]
    np.testing.assert_allclose(in_world(last_tf, "base_link"), [0.0, 1.96, 2.5], atol=1e-6)  # every 4th: north 1.96 m, 2.5 m up
    fix = msgs["foxglove.LocationFix"][0][2]
    assert (fix["latitude"], fix["longitude"], fix["altitude"]) == pytest.approx((47.397742, 8.545594, 492.5))
    logs = [m for _, _, m in msgs["foxglove.Log"]]
    texts = [(m["name"], m["level"], m["message"]) for m in logs]
    assert ("vehicle", 3, "Preflight Fail: offboard not available: no offboard signal at all") in texts
    assert ("vehicle", 2, "Takeoff detected") in texts
    assert ("vehicle", 2, "mode OFFBOARD, armed") in texts
    assert texts[-1] == ("ddpi", 3, "stop: GEOFENCE (outside the box)")
    setpoint = msgs["foxglove.PoseInFrame"]
    att = [m for topic, _, m in setpoint if topic == "/foxglove/setpoint/attitude"]
    assert att and all(m["pose"]["orientation"]["y"] == pytest.approx(math.sin(0.025)) for m in att)
    paths = [m for topic, _, m in msgs["foxglove.PosesInFrame"] if topic == "/foxglove/reference/path"]
    assert len(paths[-1]["poses"]) == 20  # the whole 2 s at a point per 0.1 s, written on close


def test_tracking_error_topic(tmp_path):
    path = tmp_path / "f.mcap"
    _write_flight(path)
    err = read_flight_log(path).topic("/ddpi/tracking_error")
    np.testing.assert_allclose(err["p_err_ned_m"][:, 0], -0.1, atol=1e-6)
    np.testing.assert_allclose(err["p_err_m"], 0.1, atol=1e-6)
    np.testing.assert_allclose(err["att_err_rad"][:, :2], [[0.02, -0.06]] * len(err), atol=1e-6)


def test_no_foxglove_topics_when_asked(tmp_path):
    path = tmp_path / "f.mcap"
    with FlightLogWriter(path, foxglove=False) as log:
        for k, msg in enumerate(_flight_messages()):
            log.write_mavlink(msg, T0 + k)
    assert foxglove_messages(path) == {}
    with open(path, "rb") as f:
        assert all(not c.topic.startswith("/foxglove") for c in make_reader(f).get_summary().channels.values())


def test_paths_stay_small_on_long_flights():
    """The re-sent paths cost at most ~20 full paths over 20 min (re-sent every second: ~1200 of them)."""
    mirror, sent = FoxgloveMirror(), 0
    for i in range(60_000):  # 20 min at 50 Hz of reference
        for topic, _, msg, _, _ in mirror.fields("/ddpi/reference", {"t_boot_s": 0.02 * i, "p_ned_m": [i, 0, 0]}, i):
            if topic == "/foxglove/reference/path":
                sent += len(msg["poses"])
    final = len(mirror.finish()[0][2]["poses"])
    assert final <= 1000 and sent < 20 * 1000
    print(f"\n20 min: {final} path points kept, {sent} sent in all")


def _panel_ids(node):
    return [node] if isinstance(node, str) else [i for k in ("first", "second") for i in _panel_ids(node[k])]


def test_layout_panels_show_topics_and_fields_a_log_has(tmp_path):
    """docs/foxglove_layout.json: 3D, map, two plots and the log, each on topics (and fields) a log carries."""
    layout = json.loads((Path(__file__).resolve().parents[3] / "docs" / "foxglove_layout.json").read_text())
    ids = _panel_ids(layout["layout"])
    assert sorted(ids) == sorted(layout["configById"])
    assert sorted(i.split("!")[0] for i in ids) == ["3D", "Map", "Plot", "Plot", "RosOut"]
    path = tmp_path / "f.mcap"
    _write_flight(path)
    log = read_flight_log(path)
    used = set()
    for pid, config in layout["configById"].items():
        used |= set(config.get("topics", {})) | {config.get("followTopic"), config.get("topicToRender")}
        for p in config.get("paths", []):
            topic, field = re.fullmatch(r"(/[\w/]+)\.(\w+)(?:\[\d\])?", p["value"]).groups()
            assert field in log.topic(topic), p["value"]
    assert used - {None} <= set(log.topics)
    frames = {k.removeprefix("frame:") for k in layout["configById"]["3D!ddpi3d"]["transforms"]}
    assert frames == {"world", "ned", "base_link_frd", "base_link"}
