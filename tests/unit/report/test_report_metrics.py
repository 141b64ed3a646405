"""report.metrics on real MCAP files (FlightLogWriter -> read_flight_log) with a known error model."""

import math

import numpy as np
import pytest

from ddpi_mav.flightlog import read_flight_log
from ddpi_mav.report.metrics import error_stats, flight_metrics, interp_at, loop_timing, tracking_series

from report_flights import FakeFlight, expected_position_stats, write_flight


@pytest.fixture(scope="module")
def flight_log(tmp_path_factory):
    flight = FakeFlight()
    return flight, read_flight_log(write_flight(tmp_path_factory.mktemp("m") / "fly.mcap", flight))


def test_interp_at_is_linear_and_refuses_gaps_and_extrapolation():
    t = np.array([0.0, 0.1, 0.2, 0.6, 0.7])
    v = np.stack([2 * t + 1, -t], axis=1)
    q = np.array([-0.01, 0.0, 0.05, 0.15, 0.4, 0.65, 0.7, 0.71])
    out = interp_at(q, t, v, max_gap_s=0.2)
    finite = ~np.isnan(out[:, 0])
    assert finite.tolist() == [False, True, True, True, False, True, True, False]
    np.testing.assert_allclose(out[finite], np.stack([2 * q + 1, -q], axis=1)[finite], rtol=0, atol=1e-12)


def test_interp_at_drops_non_finite_samples_and_unsorted_input():
    t = np.array([0.2, 0.0, 0.1, 0.15])
    v = np.array([[2.0], [0.0], [1.0], [np.nan]])
    np.testing.assert_allclose(interp_at(np.array([0.05, 0.15]), t, v), [[0.5], [1.5]])


def test_error_stats_against_direct_computation():
    t = np.linspace(0.0, 10.0, 1001)
    e = np.stack([np.sin(t), 0.5 * np.ones_like(t), np.where(t < 5, 100.0, 0.0)], axis=1)
    st = error_stats(t, e, 5.0, ("a", "b", "c"))
    keep = t >= 5.0
    assert st.samples == keep.sum()
    np.testing.assert_allclose(st.rms, np.sqrt(np.mean(e[keep] ** 2, axis=0)))
    assert st.max_abs[2] == 0.0  # the 100 m before the settle time is excluded
    assert st.rms_norm == pytest.approx(np.sqrt(np.mean(np.sum(e[keep] ** 2, axis=1))))
    assert st.max_norm == pytest.approx(np.max(np.linalg.norm(e[keep], axis=1)))


def test_position_metrics_match_the_known_error(flight_log):
    flight, log = flight_log
    m = flight_metrics(log, settle_s=5.0)
    rms_axes, rms_norm, max_norm = expected_position_stats(flight, 5.0)
    np.testing.assert_allclose(m.position_m.rms, rms_axes, rtol=2e-3)
    assert m.position_m.rms_norm == pytest.approx(rms_norm, rel=2e-3)
    assert m.position_m.max_norm == pytest.approx(max_norm, rel=2e-3)
    assert m.tracking_s == pytest.approx(flight.duration_s, abs=0.02)
    assert m.stop_reason == "DURATION_ELAPSED" and m.inner == "torque" and m.command == "fly"
    assert m.notes == ()


def test_settle_time_changes_the_window(flight_log):
    flight, log = flight_log
    early = flight_metrics(log, settle_s=0.0).position_m
    assert early.max_norm == pytest.approx(np.linalg.norm(flight.e_pos(0.0)), rel=2e-3)  # 0.3 m at t=0
    assert early.rms_norm > 3 * flight_metrics(log, settle_s=5.0).position_m.rms_norm


def test_attitude_error_is_wrapped_across_pi(flight_log):
    flight, log = flight_log
    series = tracking_series(log)
    assert np.nanmax(np.abs(series.euler_ref_rad[:, 2])) > 3.1  # the reference yaw does cross +-pi
    t = series.t_s
    ok = np.all(np.isfinite(series.e_att_rad), axis=1)
    np.testing.assert_allclose(series.e_att_rad[ok], flight.e_att(t[ok]), atol=2e-4)
    att = flight_metrics(log).attitude_rad
    assert att.rms[2] == pytest.approx(0.01, rel=1e-3)  # constant 0.01 rad yaw error, not ~2 pi


def test_tracking_uses_only_the_track_phase(flight_log):
    flight, log = flight_log
    series = tracking_series(log)
    assert series.basis == "track phase"
    assert series.t_boot_s[0] == pytest.approx(flight.t_track0_s, abs=1e-6)
    ref = log.topic("/ddpi/reference")
    assert len(series.t_s) == int(np.sum(ref["phase"] == "track")) < len(ref)


def test_loop_timing_from_setpoints_counts_skipped_ticks(flight_log):
    _, log = flight_log
    sp = log.topic("/ddpi/setpoint")
    timing = loop_timing(sp, 100.0)
    assert timing["setpoints"] == len(sp)
    assert timing["rate_vehicle_hz"] == pytest.approx(100.0, rel=1e-6)
    assert timing["period_vehicle"]["p99_ms"] == pytest.approx(10.0, abs=1e-6)
    assert timing["overruns"] == 0


def test_telemetry_gap_is_skipped_and_counted_as_missing_ticks(tmp_path):
    flight = FakeFlight(gap_s=(6.0, 7.0))
    log = read_flight_log(write_flight(tmp_path / "gap.mcap", flight))
    series = tracking_series(log)
    inside = (series.t_s > 6.0) & (series.t_s < 7.0)
    assert not inside.any()  # no reference rows were logged in the gap either
    timing = loop_timing(log.topic("/ddpi/setpoint"), 100.0)
    assert timing["overruns"] == pytest.approx(100, abs=1)  # one second of missing 100 Hz ticks
    m = flight_metrics(log)
    assert math.isfinite(m.position_m.rms_norm) and m.position_m.samples < 700


def test_log_without_reference_has_no_tracking_and_says_why(tmp_path):
    log = read_flight_log(write_flight(tmp_path / "rec.mcap", with_reference=False))
    assert tracking_series(log) is None
    m = flight_metrics(log)
    assert m.position_m is None and m.attitude_rad is None and m.timing is None
    assert any("no /ddpi/reference" in n for n in m.notes)
    assert m.to_dict()["position_m"] is None
