"""The autopilot path on the shared real PX4 v1.14 SITL (SIH) logs: what the data determine before policy iteration.

SIH's truth: 4 x 5 N thrust on 1 kg (19.98 m/s^2 per unit thrust at full scale 20 N: hover 0.491), linear
drag 1 N/(m/s) (1 /s), attitude onset 70-95 ms after the set-point (PX4_MEASURED.md).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from ddpi_mav.flightlog import read_flight_log
from ddpi_mav.learn import PolynomialBasis, quadratic_matrix
from ddpi_mav.learn.laws import ControlLaws
from ddpi_mav.quad import commanded, commanded_data, dataset, loops, training
from ddpi_mav.quad.behaviour import LearnedPolicy
from sitl_stub.params import VehicleParams

sys.path.insert(0, str(Path(__file__).resolve().parents[3] / "tools"))
import px4_scenarios  # noqa: E402  (the stub's engine in-process, as tools/px4_calibrate.py flies it)


@pytest.fixture(scope="module")
def long_log_law(px4_sitl_dir):
    """collect_long.mcap's data and the position law train's defaults learn from it."""
    data = [dataset.flight_data(read_flight_log(px4_sitl_dir / "collect_long.mcap"))]
    return data, training.fit_position(data, loops.DEFAULTS["position"], lambda m: None)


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


def test_px4_long_log_trains_a_converged_stable_commanded_law_with_default_settings(long_log_law):
    """collect_long.mcap (120 s, exploration 0.35 m/s^2 per sine), default settings: exogenous-instrument IV (the
    default on the commanded formulation) converges to a value positive definite on the error block, where least
    squares and lagged-window IV left the stabilising solution, and the law is stable on the inner loop identified
    from the data with its dead time; the gains learned with the input shifted by the dead time (the earlier
    default, a limit cycle on the stub's PX4 profile, docs/autopilot_loop.md section 5) are not."""
    data, law = long_log_law
    assert law.converged and law.formulation == commanded.FORMULATION
    assert law.diagnostics["instruments"]["kind"] == "exogenous"
    assert max(law.diagnostics["closed_loop_radius"].values()) < 1.0
    K, K_inner = law.linear_gains()
    wn, zeta = 11.0, 0.6  # SIH's inner loop as measured (PX4_MEASURED.md), drag 1 /s
    A = np.array([[0, 1, 0, 0], [0, -1.0, 1, 0], [0, 0, 0, 1], [0, 0, -wn**2, -2 * zeta * wn]], float)
    for axis in commanded.HORIZONTAL:
        k_p, k_v = K[axis, 2 * axis], K[axis, 2 * axis + 1]
        assert np.isfinite(K).all() and 5.0 < k_p < 20.0 and 5.0 < k_v < 20.0  # model optimum 9.94 / 9.98
        err = [2 * axis, 2 * axis + 1]
        P = quadratic_matrix(PolynomialBasis.from_exponents(law.critic_exponents), law.critic_weights)[np.ix_(err, err)]
        assert np.linalg.eigvalsh(0.5 * (P + P.T)).min() > 0.0
        gain = np.array([k_p, k_v, K_inner[axis, 2 * axis], K_inner[axis, 2 * axis + 1]])
        assert np.linalg.eigvals(A - np.outer([0, 0, 0, wn**2], gain)).real.max() < 0.0
    pieces = commanded_data.commanded_pieces(data[0], 0.0, loops.DEFAULTS["position"].kinematic_hz)
    gain_fit = loops.estimate_thrust_gain([(c.piece.t_s, c.piece.v_ned_m_s(), c.piece.thrust_axis) for c in pieces])
    delay = law.diagnostics["dead_time_s"]
    north = commanded_data.inner_models(pieces, gain_fit, delay)[0]
    h = float(np.median(np.diff(pieces[0].piece.t_s)))  # 8 ms; the dead time is 8.5 of them: 9 as in train
    shifted_gains = (10.13, 9.23, 0.83, -0.022)  # north, learned with the input shifted by the dead time
    assert commanded.closed_loop_radius(north, h, int(round(delay / h)), gain_fit.drag_1_s[0], shifted_gains) > 1.0


def test_the_yardstick_of_the_px4_profile_on_the_long_log(long_log_law):
    """train --compare-stub's comparison (the stub's px4 profile) of collect_long's law, as train prints it."""
    data, law = long_log_law
    lines = []
    rep = training.LoopReport("position", law)
    result = training._compare(rep, VehicleParams.for_profile("px4"), loops.DEFAULTS["position"], lines.append, data)
    assert any("wn" in line and "zeta" in line and "dead time" in line for line in lines)
    for axis in ("north", "east"):  # measured 0.041 / 0.023 (docs/autopilot_loop.md section 3)
        assert result["axes"][axis]["relative_error"] < 0.05
        assert result["axes"][axis]["high_order"]["spectral_radius"] < 1.0
    assert rep.law.diagnostics["model_comparison"] is result
    lines.clear()  # the ideal stub has no inner-loop model: one line, the law kept
    assert "note" in training._compare(rep, VehicleParams(), loops.DEFAULTS["position"], lines.append, data)
    assert len(lines) == 1 and "no model-based yardstick" in lines[0] and "px4" in lines[0]


def test_the_real_px4_law_flown_on_the_px4_profile_beats_the_pd_by_4x_on_the_consistent_velocity(long_log_law):
    """collect_long's law flown in-process on the stub's PX4 profile (EKF2-like estimate errors), 15 s of the
    spiral: the law acts on the velocity made consistent with the position as in its training
    (ddpi_mav.quad.kinematic); on EKF2's raw velocity it held 0.49 m (docs/autopilot_loop.md section 5)."""
    _, law = long_log_law
    assert law.settings["kinematic_hz"] > 0
    laws = ControlLaws(position=law, attitude=None)
    flown = px4_scenarios.policy_flight("px4", lambda engine: LearnedPolicy(laws), duration_s=15.0)
    pd = px4_scenarios.pd_flight("px4", duration_s=15.0)
    assert flown["mode"] == "OFFBOARD" and flown["rms_m"] < pd["rms_m"] / 4.0
    assert max(flown["roll_error_rms_deg"], flown["pitch_error_rms_deg"]) < 3.0
    assert flown["true_rms_m"] < pd["true_rms_m"]  # the vehicle itself, not only its estimate
