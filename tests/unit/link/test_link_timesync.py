"""TIMESYNC answers against a port of PX4's time-offset filter and jump detection (pure).

``Px4Timesync`` follows PX4-Autopilot ``src/lib/timesync/Timesync.cpp`` (v1.14): offset sample
``(ts1 + now - 2 tc1) / 2`` (us), RTT limit 10 ms, a double exponential filter whose gains go from
0.05 to 0.003 over 500 samples, and after convergence a reset ("Time jump detected") when more than
10 consecutive samples deviate by more than 100 ms. It is fed by a lockstep-like vehicle clock that
runs 1-3 % slower than the host and stalls for a moment now and then (as PX4 SITL under load),
requesting TIMESYNC every 0.1 s of vehicle time, telemetry at 100 Hz of vehicle time.
"""

import math
import random

from ddpi_mav.link.clock import CompanionClock, VehicleClock

ALPHA0, ALPHA1, CONVERGENCE = 0.05, 0.003, 500


class Px4Timesync:
    """Port of PX4's Timesync::update (integers in us/ns as PX4 does)."""

    def __init__(self) -> None:
        self.jumps = 0
        self.reset()

    def reset(self) -> None:
        self.sequence, self.offset, self.skew, self.high_deviation = 0, 0.0, 0.0, 0

    def update(self, now_us: int, tc1_ns: int, ts1_ns: int) -> None:
        offset_us = (ts1_ns // 1000 + now_us - (tc1_ns // 1000) * 2) // 2
        if now_us - ts1_ns // 1000 >= 10_000:
            return  # RTT too high: sample not used
        deviation = abs(int(self.offset) - offset_us)
        if self.sequence >= CONVERGENCE and deviation > 100_000:
            self.high_deviation += 1
            if self.high_deviation > 10:
                self.jumps += 1  # PX4_ERR("Time jump detected. Resetting time synchroniser.")
                self.reset()
            return
        if self.sequence < CONVERGENCE:
            progress = self.sequence / CONVERGENCE
            p = 1.0 - math.exp(0.5 * (1.0 - 1.0 / (1.0 - progress)))
            alpha = p * ALPHA1 + (1.0 - p) * ALPHA0
        else:
            alpha = ALPHA1
        previous = self.offset
        if self.sequence == 0:
            self.offset = offset_us
        else:
            self.offset = alpha * offset_us + (1.0 - alpha) * (self.offset + self.skew)
            self.skew = alpha * (self.offset - previous) + (1.0 - alpha) * self.skew
        self.sequence += 1
        self.high_deviation = 0


def _fly(answer, seconds=240.0, seed=3):
    """Simulate host/vehicle clocks; ``answer(host_ns, ts1_ns, vehicle_clock) -> tc1_ns``. PX4's jumps."""
    rng, px4, clock = random.Random(seed), Px4Timesync(), VehicleClock()
    host0 = 1_750_000_000 * 10**9
    t, v, rate, stall_until = 0.0, 0.0, 0.98, -1.0
    next_sync, next_telemetry, dt = 0.0, 0.0, 0.002
    while t < seconds:
        if rng.random() < 0.004:
            rate = rng.uniform(0.97, 0.99)
        if rng.random() < 0.0004:
            stall_until = t + rng.uniform(0.5, 2.0)   # the simulator falls behind for a moment
        t += dt
        v += dt * (0.2 if t < stall_until else rate)
        host_ns = host0 + int(t * 1e9)
        if v >= next_telemetry:
            next_telemetry += 0.01
            clock.add_message(host_ns + 200_000, v)
        if v >= next_sync:
            next_sync += 0.1
            ts1 = int(v * 1e9)
            tc1 = answer(host_ns + 300_000, ts1, clock)
            px4.update(int(v * 1e6) + 600, tc1, ts1)
    return px4


def test_host_time_answers_make_px4_detect_time_jumps():
    """The model reproduces PX4's complaint when the answer is the host clock (the old behaviour)."""
    px4 = _fly(lambda host_ns, ts1, clock: host_ns)
    assert px4.jumps >= 1


def test_companion_clock_answers_never_trip_px4s_jump_detection():
    companion = CompanionClock()

    def answer(host_ns, ts1, clock):
        clock.add_message(host_ns, ts1 * 1e-9)   # as Vehicle does with the request's ts1
        return companion.now_ns(clock.estimate(host_ns), host_ns)
    px4 = _fly(answer)
    assert px4.jumps == 0 and px4.sequence > CONVERGENCE


def test_companion_clock_is_monotonic_and_continues_after_a_vehicle_reboot():
    c = CompanionClock()
    values = [c.now_ns(10.0, 0), c.now_ns(10.5, 1), c.now_ns(10.4, 2), c.now_ns(0.1, 3), c.now_ns(0.2, 4)]
    assert all(b > a for a, b in zip(values, values[1:]))
    assert values[3] - values[1] < 1e6 and abs(values[4] - values[3] - 0.1e9) < 1e6
