"""The autopilot path on the shared real PX4 v1.14 SITL (SIH) logs: what the data determine before policy iteration.

SIH's truth: 4 x 5 N thrust on 1 kg (19.98 m/s^2 per unit thrust at full scale 20 N: hover 0.491), linear
drag 1 N/(m/s) (1 /s), attitude onset 70-95 ms after the set-point (PX4_MEASURED.md).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from ddpi_mav.dataset import flight_data
from ddpi_mav.flightlog import load_training_logs, read_flight_log
from ddpi_mav.learn import PolynomialBasis, quadratic_matrix
from ddpi_mav.learn.laws import ControlLaws
from ddpi_mav.quad import commanded_state, loop_settings, realised_input
from ddpi_mav.quad.behaviour import LearnedPolicy
from ddpi_mav.training import reports, stub_comparison
from ddpi_mav.training.autopilot_loop import inner_model, stability
from ddpi_mav.training.autopilot_loop.pieces import commanded_pieces
from ddpi_mav.training.position import fit_position
from sitl_stub.params import VehicleParams

sys.path.insert(0, str(Path(__file__).resolve().parents[3] / "tools"))
import px4_scenarios  # noqa: E402  (the stub's engine in-process, as tools/px4_calibrate.py flies it)


@pytest.fixture(scope="module")
def long_log_law(px4_sitl_dir):
    """collect_long.mcap's data and the position law train's defaults learn from it."""
    data = [flight_data.flight_data(read_flight_log(px4_sitl_dir / "collect_long.mcap"))]
    return data, fit_position(data, loop_settings.DEFAULTS["position"], lambda m: None)


def test_px4_log_gives_thrust_gain_drag_dead_time_and_the_commanded_formulation(px4_sitl_dir):
    data = flight_data.flight_data(read_flight_log(px4_sitl_dir / "collect_ulog.mcap"))  # two segments
    pieces = commanded_pieces(data, 0.0, loop_settings.DEFAULTS["position"].kinematic_hz)
    gain = realised_input.estimate_thrust_gain([(c.piece.t_s, c.piece.v_ned_m_s(), c.piece.thrust_axis) for c in pieces])
    assert abs(gain.accel_per_thrust_m_s2 - 19.98) < 0.2  # a drag-free fit gave 18.32
    assert 0.85 < gain.drag_1_s[0] < 1.1
    delay, fit = inner_model.estimate_delay(pieces, gain)
    assert 0.05 <= delay <= 0.1 and fit["residual_at_best"] < fit["residual_at_zero"]
    lag, at_lag, at_zero = inner_model.inner_lag(pieces, gain)
    assert lag > inner_model.INNER_LAG_LIMIT_S and at_lag < at_zero  # PX4's attitude loop is part of the plant


def test_px4_long_log_trains_a_converged_stable_commanded_law_with_default_settings(long_log_law):
    """collect_long.mcap (120 s, exploration 0.35 m/s^2 per sine), default settings: exogenous-instrument IV (the
    default on the commanded formulation) converges to a value positive definite on the error block, where least
    squares and lagged-window IV left the stabilising solution, and the law is stable on the inner loop identified
    from the data (ARX(6, 6)); the stub-trained double-integrator law, which limit-cycled on this PX4, is not."""
    data, law = long_log_law
    assert law.converged and law.formulation == commanded_state.FORMULATION
    assert law.settings["consistent_data"] == "off"  # exploration 1.14 m/s^2 RMS > the inconsistency 0.34
    assert law.diagnostics["instruments"]["kind"] == "exogenous"
    assert max(law.diagnostics["closed_loop_radius"].values()) < 1.0
    K, K_inner = law.linear_gains()
    wn, zeta = 11.0, 0.6  # SIH's inner loop as measured (PX4_MEASURED.md), drag 1 /s
    A = np.array([[0, 1, 0, 0], [0, -1.0, 1, 0], [0, 0, 0, 1], [0, 0, -wn**2, -2 * zeta * wn]], float)
    for axis in commanded_state.HORIZONTAL:
        k_p, k_v = K[axis, 2 * axis], K[axis, 2 * axis + 1]
        assert np.isfinite(K).all() and 5.0 < k_p < 20.0 and 5.0 < k_v < 20.0  # model optimum 9.94 / 9.98
        err = [2 * axis, 2 * axis + 1]
        P = quadratic_matrix(PolynomialBasis.from_exponents(law.critic_exponents), law.critic_weights)[np.ix_(err, err)]
        assert np.linalg.eigvalsh(0.5 * (P + P.T)).min() > 0.0
        gain = np.array([k_p, k_v, K_inner[axis, 2 * axis], K_inner[axis, 2 * axis + 1]])
        assert np.linalg.eigvals(A - np.outer([0, 0, 0, wn**2], gain)).real.max() < 0.0
    pieces = commanded_pieces(data[0], 0.0, loop_settings.DEFAULTS["position"].kinematic_hz)
    gain_fit = realised_input.estimate_thrust_gain([(c.piece.t_s, c.piece.v_ned_m_s(), c.piece.thrust_axis) for c in pieces])
    h = float(np.median(np.diff(pieces[0].piece.t_s)))  # 8 ms
    drag = gain_fit.drag_1_s[0]
    for model in inner_model.inner_models(pieces, gain_fit):
        assert model.order == inner_model.STABILITY_ORDER
        # the stub-trained double-integrator law limit-cycled on this PX4 SIH (PX4_MEASURED.md): unstable here
        assert stability.closed_loop_radius(model, h, drag, (9.94, 10.94, 0.0, 0.0)) > 1.0
        assert stability.closed_loop_radius(model, h, drag, (4.0, 4.0, 0.0, 0.0)) < 1.0  # the PD it was collected with


def test_the_yardstick_of_the_px4_profile_on_the_long_log(long_log_law):
    """train --compare-stub's comparison (the stub's px4 profile) of collect_long's law, as train prints it."""
    data, law = long_log_law
    lines = []
    rep = reports.LoopReport("position", law)
    result = stub_comparison.compare_with_stub(rep, VehicleParams.for_profile("px4"), loop_settings.DEFAULTS["position"], lines.append, data)
    assert any("wn" in line and "zeta" in line and "dead time" in line for line in lines)
    for axis in ("north", "east"):  # measured 0.041 / 0.023 (docs/autopilot_loop.md section 3)
        assert result["axes"][axis]["relative_error"] < 0.05
        assert result["axes"][axis]["high_order"]["spectral_radius"] < 1.0
    assert rep.law.diagnostics["model_comparison"] is result
    lines.clear()  # the ideal stub has no inner-loop model: one line, the law kept
    assert "note" in stub_comparison.compare_with_stub(rep, VehicleParams(), loop_settings.DEFAULTS["position"], lines.append, data)
    assert len(lines) == 1 and "no model-based yardstick" in lines[0] and "px4" in lines[0]


@pytest.fixture(scope="module")
def consistent_laws(px4_sitl_dir):
    """Default-settings position laws of the 60 s logs: collect_ulog from the MCAP alone and from the ULog + MCAP pair,
    collect.mcap."""
    mcap, ulog = str(px4_sitl_dir / "collect_ulog.mcap"), str(px4_sitl_dir / "collect_ulog.ulg")
    runs = (("mcap", [mcap]), ("pair", [ulog, mcap]), ("collect", [str(px4_sitl_dir / "collect.mcap")]))
    return {name: fit_position([flight_data.flight_data(log) for log in load_training_logs(paths, lambda m: None)],
                                        loop_settings.DEFAULTS["position"], lambda m: None) for name, paths in runs}


def _horizontal(law) -> np.ndarray:
    K, K_inner = law.linear_gains()
    return np.array([[K[a, 2 * a], K[a, 2 * a + 1], K_inner[a, 2 * a], K_inner[a, 2 * a + 1]] for a in commanded_state.HORIZONTAL])


@pytest.mark.parametrize("name", ["mcap", "collect"])
def test_px4_60s_logs_train_with_consistent_data_by_default(consistent_laws, name):
    """collect_ulog.mcap and collect.mcap (60 s, collect's default exploration 0.068 m/s^2 RMS per axis against an
    estimate inconsistency of 0.32-0.34 m/s^2): default settings make the errors consistent with the realised
    acceleration and high-pass the horizontal data at 1 rad/s (docs/autopilot_loop.md section 6), and the law is
    converged, the value positive definite and the law stable on the inner loop identified
    from the data, the gains near the model optimum [9.94, 9.98, 1.12, 0.066]."""
    law = consistent_laws[name]
    assert law.converged and law.formulation == commanded_state.FORMULATION and law.settings["consistent_data"] == "on"
    assert max(law.diagnostics["closed_loop_radius"].values()) < 1.0
    for gains in _horizontal(law):
        assert np.all(np.abs(gains[:2] - [9.94, 9.98]) < 1.5) and 0.5 < gains[2] < 2.0 and 0.0 < gains[3] < 0.15
    assert np.all(np.abs(law.feedback_gain()[2, 4:6] - [9.9, 10.1]) < 1.0)  # down: errors integrated from its input


def test_px4_ulog_and_mcap_pair_trains_as_the_mcap_alone(consistent_laws):
    """Issue 12: the ULog paired with the MCAP of the same flight gives a converged, stable law within 2 % (norm of the
    horizontal gains) of the MCAP's (measured 1.0 %)."""
    pair, alone = consistent_laws["pair"], consistent_laws["mcap"]
    assert pair.converged and max(pair.diagnostics["closed_loop_radius"].values()) < 1.0
    a, b = _horizontal(pair), _horizontal(alone)
    assert np.linalg.norm(a - b) < 0.02 * np.linalg.norm(b)


def test_laws_from_the_real_px4_logs_flown_on_the_px4_profile_beat_the_pd_by_4x(long_log_law, consistent_laws):
    """collect_long's law and collect_ulog's (consistent data) flown in-process on the stub's PX4 profile (EKF2-like
    estimate errors), the spiral (10 s; 5 s after the settle): each acts on the velocity made consistent with the position
    (ddpi_mav.quad.kinematic); on EKF2's raw velocity collect_long's held 0.49 m (docs/autopilot_loop.md section 5)."""
    pd = px4_scenarios.pd_flight("px4", duration_s=10.0)
    for law in (long_log_law[1], consistent_laws["mcap"]):
        assert LearnedPolicy(ControlLaws(position=law)).velocity_filter is not None
        laws = ControlLaws(position=law, attitude=None)
        flown = px4_scenarios.policy_flight("px4", lambda engine: LearnedPolicy(laws), duration_s=10.0)
        assert flown["mode"] == "OFFBOARD" and flown["rms_m"] < pd["rms_m"] / 4.0, (flown, pd)
        assert max(flown["roll_error_rms_deg"], flown["pitch_error_rms_deg"]) < 3.0
        assert flown["true_rms_m"] < pd["true_rms_m"]  # the vehicle itself, not only its estimate
