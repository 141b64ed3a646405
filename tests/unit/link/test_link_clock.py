"""VehicleClock against a simulated vehicle clock with known offset and rate."""

import numpy as np
import pytest

from ddpi_mav.link.clock import VehicleClock

T0 = 1_700_000_000_000_000_000  # host epoch ns


def _simulate(rate, offset_s, seconds=6.0, period_s=0.005, seed=0, quantize_ms=True):
    """Feed message samples with random positive latency; return (clock, online errors in vehicle s)."""
    rng = np.random.default_rng(seed)
    clock = VehicleClock()
    checks = []
    t = 0.0
    while t < seconds:
        t += period_s
        t_send = t
        boot = offset_s + rate * t_send
        if quantize_ms:
            boot = np.floor(boot * 1000) / 1000
        latency = 0.0002 + rng.exponential(0.0005)
        clock.add_message(T0 + int((t_send + latency) * 1e9), float(boot))
        query = t_send + latency + rng.uniform(0, period_s)
        checks.append(clock.estimate(T0 + int(query * 1e9)) - (offset_s + rate * query))
    return clock, np.array(checks)


@pytest.mark.parametrize("rate", [1.0, 5.0, 10.0])
def test_follows_offset_and_rate(rate):
    clock, errors = _simulate(rate, offset_s=123.4)
    assert clock.rate == pytest.approx(rate, rel=2e-3)
    errors = np.abs(errors[-400:])
    # the anchor's latency (0.2 ms + exponential 0.5 ms, wall) and the 1 ms quantisation, in vehicle time
    assert np.median(errors) < 0.001 * rate + 0.001
    assert np.percentile(errors, 95) < 0.002 * rate + 0.0015


def test_early_estimate_is_close_after_few_samples():
    _clock, errors = _simulate(8.0, offset_s=5.0, seconds=0.1)
    assert abs(errors[-1]) < 0.01


def test_extrapolation_is_capped_when_the_vehicle_clock_stops():
    clock = VehicleClock(max_extrapolation_s=0.5)
    for i in range(100):
        clock.add_message(T0 + i * 10_000_000, 10.0 + i * 0.01)
    far = clock.estimate(T0 + 100 * 10_000_000 + 60_000_000_000)
    assert far == pytest.approx(10.99 + 0.5, abs=0.01)


def test_a_slipping_clock_is_followed_from_the_newest_sample():
    """A simulator that falls behind (its clock jumps back against the wall) is not over-estimated."""
    clock = VehicleClock()
    t, y = 0.0, 0.0
    for i in range(2000):
        t += 0.001
        y += 0.010 if i % 400 else -0.200  # x10, with a 200 ms slip every 0.4 s
        clock.add_message(T0 + int(t * 1e9), y)
    assert clock.estimate(T0 + int((t + 0.002) * 1e9)) == pytest.approx(y + 0.02, abs=0.003)


def test_reboot_resets():
    clock = VehicleClock()
    for i in range(50):
        clock.add_message(T0 + i * 10_000_000, 100.0 + i * 0.01)
    clock.add_message(T0 + 600_000_000, 0.5)
    assert clock.resets == 1
    assert clock.estimate(T0 + 600_000_000) == pytest.approx(0.5, abs=1e-3)


def test_timesync_samples_alone():
    clock = VehicleClock()
    rate, offset = 4.0, 50.0
    for i in range(20):
        t_send = i * 0.1
        t_recv = t_send + 0.001
        mid = (t_send + t_recv) / 2
        clock.add_timesync(T0 + int(t_send * 1e9), T0 + int(t_recv * 1e9), offset + rate * mid)
    assert clock.rate == pytest.approx(rate, rel=1e-4)
    assert clock.estimate(T0 + int(1.95e9)) == pytest.approx(offset + rate * 1.95, abs=1e-4)


def test_no_estimate_before_samples():
    assert VehicleClock().estimate(T0) is None


def test_slow_timesync_round_trips_are_ignored():
    clock = VehicleClock(max_timesync_rtt_s=0.01)
    clock.add_timesync(T0, T0 + 50_000_000, 100.0)
    assert not clock.ready and clock.timesync_rejected == 1
    clock.add_timesync(T0, T0 + 2_000_000, 100.0)
    assert clock.estimate(T0 + 1_000_000) == pytest.approx(100.0)
