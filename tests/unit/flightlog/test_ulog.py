"""PX4 ULogs read into FlightLogs, checked against PX4's own MAVLink stream of the same flight.

The shared pair ``collect_ulog.ulg`` + ``collect_ulog.mcap`` is one PX4 SITL flight seen by the vehicle
(ULog) and by the companion (MCAP): PX4 computes ATTITUDE from the same ``vehicle_attitude`` estimate,
so where both logs hold a sample at the same millisecond, the angles must agree to float32 precision.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ddpi_mav.errors import LogFormatError
from ddpi_mav.flightlog import read_flight_log
from ddpi_mav.flightlog.sources import align_clocks, load_flight_log, log_format, merge_pair
from ddpi_mav.flightlog.ulog import read_ulog
from ddpi_mav.link.px4_modes import decode_custom_mode
from ddpi_mav.report.px4 import px4_metrics


@pytest.fixture(scope="module")
def ulog(px4_sitl_dir):
    return read_ulog(px4_sitl_dir / "collect_ulog.ulg")


@pytest.fixture(scope="module")
def mcap(px4_sitl_dir, tmp_path_factory):
    """The companion's log of the flight, its first 3 MB (12-40 s of vehicle time: the reader recovers a cut MCAP)."""
    head = tmp_path_factory.mktemp("mcap") / "head.mcap"
    head.write_bytes((px4_sitl_dir / "collect_ulog.mcap").read_bytes()[:3_000_000])
    log = read_flight_log(head)
    assert log.truncated
    return log


@pytest.fixture(scope="module")
def align(ulog, mcap):
    return align_clocks(ulog, mcap)


def _same_ms(a, b):
    """Indices (into a, into b) of samples with the same millisecond vehicle stamp."""
    ma, mb = np.round(a["t_boot_s"] * 1e3).astype(np.int64), np.round(b["t_boot_s"] * 1e3).astype(np.int64)
    i = np.clip(np.searchsorted(ma, mb), 0, len(ma) - 1)
    hit = ma[i] == mb
    return i[hit], np.flatnonzero(hit)


def test_topics_as_px4_logged_them(ulog):
    raw = ulog.topics["/px4/vehicle_attitude"]
    assert raw["q"].shape == (len(raw), 4) and len(raw) == 31187
    assert np.allclose(np.linalg.norm(raw["q"], axis=1), 1.0, atol=1e-5)
    for name in ("vehicle_local_position", "vehicle_angular_velocity", "vehicle_attitude_setpoint",
                 "vehicle_thrust_setpoint", "vehicle_torque_setpoint", "vehicle_rates_setpoint", "actuator_motors",
                 "vehicle_status"):
        assert len(ulog.topics[f"/px4/{name}"]) > 100, name
    assert ulog.topics["/px4/vehicle_thrust_setpoint"]["xyz"].shape[1] == 3
    assert not ulog.truncated and ulog.dropped_bytes == 0
    assert ulog.metadata["ulog"]["ver_sw_branch"] == "release/1.14"


def test_attitude_agrees_with_px4s_mavlink_attitude(ulog, mcap):
    a, b = ulog.topics["/vehicle/attitude"], mcap.topics["/vehicle/attitude"]
    i, k = _same_ms(a, b)
    assert k.size > 0.9 * len(b)
    for name in ("roll", "pitch", "yaw"):
        assert np.max(np.abs(a[name][i] - b[name][k])) < 1e-6, name
    # body rates: PX4's ATTITUDE takes the full-rate angular velocity, the ULog logged it at 100 Hz
    for name in ("rollspeed", "pitchspeed"):
        d = a[name][i] - b[name][k]
        assert np.sqrt(np.nanmean(d**2)) < 0.3 * np.sqrt(np.nanmean(b[name][k] ** 2)), name


def test_position_and_setpoint_agree_with_mavlink(ulog, mcap):
    a, b = ulog.topics["/vehicle/local_position"], mcap.topics["/vehicle/local_position"]
    i, k = _same_ms(a, b)
    assert k.size > 0.9 * len(b)
    for name in ("x", "y", "z", "vx", "vy", "vz"):
        assert np.max(np.abs(a[name][i] - b[name][k])) < 1e-5, name
    sp, echo = ulog.topics["/vehicle/attitude_target"], mcap.topics["/vehicle/attitude_target"]
    i, k = _same_ms(sp, echo)
    same = np.abs(sp["thrust"][i] - echo["thrust"][k]) < 1e-6
    assert k.size > 400 and same.mean() > 0.95  # the rest: two set-points within one millisecond


def test_modes_from_vehicle_status(ulog, mcap):
    hb = ulog.topics["/vehicle/heartbeat"]
    modes = [decode_custom_mode(int(m)) for m in hb["custom_mode"]]
    armed = hb["base_mode"] >= 128
    seq = [m for j, m in enumerate(modes) if armed[j] and (j == 0 or m != modes[j - 1] or not armed[j - 1])]
    assert seq == ["HOLD", "OFFBOARD", "LAND"]
    assert set(hb["autopilot"]) == {12.0} and set(hb["type"]) == {2.0}
    t_off = hb["t_boot_s"][modes.index("OFFBOARD")]
    ev = mcap.topics["/ddpi/event"]
    t_event = float(ev["t_boot_s"][list(ev["event"]).index("offboard")])
    # the companion logs "offboard" once a 1 Hz HEARTBEAT confirms the mode PX4 switched to
    assert 0.0 < t_event - t_off < 1.2


def test_clock_offset_verified_and_recovered(ulog, mcap, align):
    assert align.matches and align.offset_s == 0.0 and abs(align.estimate_s) < 5e-4
    assert align.same_ms > 5000 and align.same_ms_max_rad < 1e-6
    att = mcap.topics["/vehicle/attitude"]
    shifted = dataclasses.replace(att, fields={**att.fields, "t_boot_s": att["t_boot_s"] + 0.037})
    moved = align_clocks(ulog, dataclasses.replace(mcap, topics={**mcap.topics, "/vehicle/attitude": shifted}))
    assert moved.offset_s == pytest.approx(0.037, abs=5e-4) and moved.matches
    tilted = dataclasses.replace(att, fields={**att.fields, "roll": att["roll"] + 0.05})
    other = align_clocks(ulog, dataclasses.replace(mcap, topics={**mcap.topics, "/vehicle/attitude": tilted}))
    assert not other.matches  # a different flight: refused as a pair


def test_merged_pair(ulog, mcap, align):
    merged, notes = merge_pair(mcap, ulog, align)
    assert not any("groundtruth" in name for name in merged.topics)
    for name in ("/ddpi/reference", "/ddpi/setpoint", "/ddpi/excitation", "/ddpi/event"):
        assert merged.topics[name] is mcap.topics[name]
    assert merged.topics["/vehicle/attitude_target"] is mcap.topics["/vehicle/attitude_target"]  # 99 Hz vs 20 Hz
    assert merged.topics["/vehicle/heartbeat"].schema_name == "mavlink.HEARTBEAT" and "nav_state" in merged.topics["/vehicle/heartbeat"]
    assert "/px4/vehicle_thrust_setpoint" in merged.topics and merged.metadata["ddpi"] == mcap.metadata["ddpi"]
    # the ULog's rows now carry host log times consistent with the MCAP's: mapped back, the same vehicle time
    att, hb = merged.topics["/vehicle/attitude"], merged.topics["/vehicle/heartbeat"]
    back = np.interp(hb.log_time_ns.astype(float), att.log_time_ns.astype(float), att["t_boot_s"])
    inside = (hb["t_boot_s"] > att["t_boot_s"][0]) & (hb["t_boot_s"] < att["t_boot_s"][-1])
    assert np.max(np.abs(back[inside] - hb["t_boot_s"][inside])) < 0.02
    assert "clock offset +0.000 ms" in notes[0]


def test_estimate_vs_ground_truth_matches_an_independent_reader(ulog):
    """PX4_MEASURED.md (an independent reader, tracking phase): position error mean -0.47 north, std 0.15 /
    0.29 / 0.20 m; roll error mean 1.6 deg std 1.1, pitch mean 1.1 std 0.5. Here over all OFFBOARD time."""
    px4 = px4_metrics(ulog)
    truth = px4["estimate_vs_truth"]
    assert truth["position_m"]["mean"]["north"] == pytest.approx(-0.47, abs=0.05)
    assert truth["position_m"]["std"]["east"] == pytest.approx(0.29, abs=0.04)
    assert truth["attitude_deg"]["mean"]["roll"] == pytest.approx(1.6, abs=0.4)
    assert truth["attitude_deg"]["std"]["pitch"] == pytest.approx(0.5, abs=0.15)
    assert px4["modes_s"]["OFFBOARD"] == pytest.approx(67.0, abs=1.0)
    assert 0.5 < px4["attitude_setpoint"]["rms"]["roll_deg"] < 5.0


def test_content_not_suffix_decides(tmp_path, px4_sitl_dir):
    odd = tmp_path / "looks_like.mcap"
    odd.write_bytes((px4_sitl_dir / "collect_ulog.ulg").read_bytes()[:400_000])
    assert log_format(odd) == "ulog"
    log = load_flight_log(odd)
    assert log.truncated and log.dropped_bytes > 0 and "/vehicle/local_position" in log.topics
    junk = tmp_path / "junk.ulg"
    junk.write_bytes(b"PK\x03\x04" + bytes(1000))
    with pytest.raises(LogFormatError, match="not an MCAP file or a ULog"):
        load_flight_log(junk)
