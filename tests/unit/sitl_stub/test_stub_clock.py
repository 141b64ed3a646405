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


def test_falling_behind_slips_instead_of_bursting():
    p = Pacer(dt_s=0.002, speed=1.0, max_burst=50)
    p.start(0.0, 0)
    assert p.due(1.0, 0) == 50 and p.slips == 1  # 500 steps late: run 50, re-anchor
    assert p.due(1.0, 50) == 0 and p.due(1.004, 50) == 2
    with pytest.raises(ValueError):
        Pacer(0.002, 0.0)
