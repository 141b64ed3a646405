"""The autopilot path on the shared real PX4 v1.14 SITL (SIH) logs: what the data determine before policy iteration.

SIH's truth: 4 x 5 N thrust on 1 kg (19.98 m/s^2 per unit thrust at full scale 20 N: hover 0.491), linear
drag 1 N/(m/s) (1 /s), attitude onset 70-95 ms after the set-point (PX4_MEASURED.md).
"""

from __future__ import annotations

import numpy as np

from ddpi_mav.flightlog import read_flight_log
from ddpi_mav.learn import PolynomialBasis, quadratic_matrix
from ddpi_mav.quad import commanded, commanded_data, dataset, loops, training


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


def test_px4_long_log_trains_a_converged_commanded_law_with_default_settings(px4_sitl_dir):
    """collect_long.mcap (120 s, exploration 0.35 m/s^2 per sine): exogenous-instrument IV (the default on the
    commanded formulation) converges where least squares and lagged-window IV left the stabilising solution."""
    data = [dataset.flight_data(read_flight_log(px4_sitl_dir / "collect_long.mcap"))]
    settings = loops.DEFAULTS["position"]
    law = training.fit_position(data, settings, lambda m: None)
    assert law.converged and law.formulation == commanded.FORMULATION
    assert law.diagnostics["instruments"]["kind"] == "exogenous"
    K, K_inner = law.linear_gains()
    for axis in commanded.HORIZONTAL:
        k_p, k_v = K[axis, 2 * axis], K[axis, 2 * axis + 1]
        assert np.isfinite(K).all() and 5.0 < k_p < 20.0 and 5.0 < k_v < 20.0  # model optimum 9.94 / 9.98
        crit = law.critic_exponents
        P = quadratic_matrix(PolynomialBasis.from_exponents(crit), law.critic_weights)[np.ix_([2 * axis, 2 * axis + 1],
                                                                                              [2 * axis, 2 * axis + 1])]
        assert np.linalg.eigvalsh(0.5 * (P + P.T)).min() > 0.0
        # stabilising on SIH's inner loop as measured (PX4_MEASURED.md: ~11 rad/s, zeta ~0.6; drag 1 /s), without
        # its dead time (with 76 ms it is not: docs/autopilot_loop.md section 5)
        wn, zeta = 11.0, 0.6
        A = np.array([[0, 1, 0, 0], [0, -1.0, 1, 0], [0, 0, 0, 1], [0, 0, -wn**2, -2 * zeta * wn]], float)
        gain = np.array([k_p, k_v, K_inner[axis, 2 * axis], K_inner[axis, 2 * axis + 1]])
        assert np.linalg.eigvals(A - np.outer([0, 0, 0, wn**2], gain)).real.max() < 0.0
