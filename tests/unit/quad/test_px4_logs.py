"""The autopilot path on the shared real PX4 v1.14 SITL (SIH) logs: what the data determine before policy iteration.

SIH's truth: 4 x 5 N thrust on 1 kg (19.98 m/s^2 per unit thrust at full scale 20 N: hover 0.491), linear
drag 1 N/(m/s) (1 /s), attitude onset 70-95 ms after the set-point (PX4_MEASURED.md).
"""

from __future__ import annotations

from ddpi_mav.flightlog import read_flight_log
from ddpi_mav.quad import commanded, commanded_data, dataset, loops


def test_px4_log_gives_thrust_gain_drag_dead_time_and_the_commanded_formulation(px4_sitl_dir):
    data = dataset.flight_data(read_flight_log(px4_sitl_dir / "collect_ulog.mcap"))  # two segments
    pieces = commanded_data.commanded_pieces(data, 0.0, loops.DEFAULTS["position"].kinematic_hz)
    gain = loops.estimate_thrust_gain([(c.piece.t_s, c.piece.v_ned_m_s(), c.piece.thrust_axis) for c in pieces])
    assert abs(gain.accel_per_thrust_m_s2 - 19.98) < 0.2  # a drag-free fit gave 18.32
    assert 0.85 < gain.drag_1_s[0] < 1.1
    delay, fit = commanded_data.estimate_delay(pieces, gain)
    assert 0.05 <= delay <= 0.1 and fit["residual_at_best"] < fit["residual_at_zero"]
    lag, at_lag, at_zero = commanded_data.inner_lag(pieces, gain)
    assert lag > commanded.INNER_LAG_LIMIT_S and at_lag < at_zero  # PX4's attitude loop is part of the plant
