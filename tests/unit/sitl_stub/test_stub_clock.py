"""Pacing of simulated time against wall time."""

import pytest

from sitl_stub.clock import Pacer


def test_steps_become_due_at_speed_times_wall_time():
    p = Pacer(dt_s=0.002, speed=10.0)
    p.start(100.0, 0)
    assert p.due(100.0, 0) == 0
    assert p.due(100.0002, 0) == 1  # 0.2 ms of wall = one 2 ms step at x10
    assert p.due(100.001, 1) == 4
    assert p.wall_of(5) == pytest.approx(100.001)


def test_hiccups_are_caught_up_in_bursts_but_a_long_lag_slips():
    p = Pacer(dt_s=0.002, speed=10.0, max_burst=50, max_lag_wall_s=0.05)
    p.start(0.0, 0)
    assert p.due(0.02, 0) == 50 and p.due(0.02, 50) == 50 and p.slips == 0  # 20 ms hiccup: 100 steps, 2 bursts
    assert p.due(1.0, 100) == 50 and p.slips == 1  # 0.98 s late: run one burst, then re-anchor
    assert p.due(1.0, 150) == 0 and p.due(1.0004, 150) == 2
    with pytest.raises(ValueError):
        Pacer(0.002, 0.0)
