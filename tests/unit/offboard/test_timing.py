import math

import numpy as np
import pytest

from ddpi_mav.offboard.timing import LoopStats, TickSchedule, format_summary


def test_schedule_serves_each_tick_once_from_a_finer_telemetry_grid():
    """250 Hz telemetry (4 ms grid), 100 Hz ticks: one tick per 10 ms, none skipped."""
    sched = TickSchedule(t0_s=1.0, period_s=0.01)
    used = []
    for k in range(1000):
        t = 1.0 + 0.004 * k
        if sched.is_due(t):
            assert sched.consume(t) == 0
            used.append(t)
    assert len(used) == 400 and sched.overruns == 0
    np.testing.assert_allclose(np.diff(used).mean(), 0.01, rtol=1e-3)
    assert max(np.diff(used)) <= 0.012 + 1e-9


def test_schedule_skips_missed_ticks_instead_of_bursting():
    sched = TickSchedule(t0_s=0.0, period_s=0.01)
    assert sched.consume(0.0) == 0
    assert not sched.is_due(0.005)
    assert sched.consume(0.035) == 2  # ticks at 0.01 and 0.02 were missed; 0.03 served
    assert sched.due_s == pytest.approx(0.04) and sched.overruns == 2


def test_loop_stats_rates_and_percentiles():
    stats = LoopStats(period_s=0.01)
    rng = np.random.default_rng(0)
    t_host = 1_000_000_000
    for k in range(1001):
        t_host += int(1e7 + rng.normal(scale=2e5))  # 10 ms +- 0.2 ms
        stats.record(0.5 + 0.01 * k, t_host)
    s = stats.summary()
    assert s["setpoints"] == 1001
    assert s["rate_vehicle_hz"] == pytest.approx(100.0, rel=1e-9)
    assert s["rate_host_hz"] == pytest.approx(100.0, rel=1e-2)
    assert s["period_vehicle"]["p50_ms"] == pytest.approx(10.0)
    assert 0.3 < s["jitter_p99_ms"] < 0.8  # 2.6 sigma of 0.2 ms
    assert "1001 set-points" in format_summary(s)


def test_empty_stats_are_nan_not_errors():
    s = LoopStats(period_s=0.004).summary()
    assert s["setpoints"] == 0 and math.isnan(s["rate_vehicle_hz"]) and math.isnan(s["jitter_p99_ms"])


def test_echo_latency_matches_by_values_and_tolerates_float32_and_renormalisation():
    from ddpi_mav.offboard.timing import EchoLatency

    echo = EchoLatency(keep=3)
    q = np.array([0.99, 0.1, -0.05, 0.02]); q /= np.linalg.norm(q)
    echo.sent([*q, 0.51], t_state_s=10.000)
    echo.sent([*(q * 0 + [1, 0, 0, 0]), 0.50], t_state_s=10.010)
    as_float32 = np.float32([*q / np.linalg.norm(q), 0.51])
    assert echo.echoed(as_float32, t_applied_s=10.002) == pytest.approx(0.002)
    assert echo.echoed([0.3, 0.3, 0.3, 0.3, 0.3], 10.02) is None  # never sent
    for k in range(5):  # only the last `keep` are remembered
        echo.sent([k, 0, 0, 0.5], 11.0 + k)
    assert echo.echoed([0, 0, 0, 0.5], 12.0) is None
    assert echo.echoed([4, 0, 0, 0.5], 15.1) == pytest.approx(0.1)
    s = echo.summary()
    assert s["echoes_matched"] == 2 and s["max_ms"] == pytest.approx(100.0)
