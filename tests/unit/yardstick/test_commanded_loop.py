"""The commanded formulation's model-based yardstick: the ARE optimum checked against independent answers."""

import math

import numpy as np
import pytest
from scipy.linalg import expm, solve_continuous_lyapunov

from ddpi_mav.errors import ConfigError
from ddpi_mav.quad import loop_settings
from ddpi_mav.yardstick import commanded_loop, px4_inner_loop
from sitl_stub.params import VehicleParams

SETTINGS = loop_settings.DEFAULTS["position"]
WN, ZETA, DRAG, W_REF = 11.1, 0.54, 1.0, 0.5


def _cost(K: np.ndarray, x0: np.ndarray) -> float:
    """Discounted cost of u = -K X on the 7-state axis from x0 by the Lyapunov equation (no Riccati involved)."""
    A, B = commanded_loop.axis_system(WN, ZETA, DRAG, W_REF, 0.3)
    Q = np.diag([*SETTINGS.Q_e[:2], *SETTINGS.q_inner, 0.0, 0.0, 0.0])
    Acl = A - B @ K[None, :] - 0.5 * SETTINGS.discount * np.eye(7)
    return float(x0 @ solve_continuous_lyapunov(Acl.T, -(Q + np.outer(K, K))) @ x0)


def test_the_are_optimum_is_the_minimum_of_the_cost_by_lyapunov():
    opt = commanded_loop.axis_optimum(WN, ZETA, DRAG, SETTINGS, 0, W_REF, offset=0.3)
    K = np.array(opt["K"] + opt["feedforward"] + [-opt["constant_m_s2"]])
    x0 = np.array([1.0, 0.5, 0.2, -1.0, 1.0, 0.0, 1.0])
    best = _cost(K, x0)
    P = np.array(opt["P_error"])
    assert _cost(K, np.r_[x0[:4], 0, 0, 0]) == pytest.approx(x0[:4] @ P @ x0[:4], rel=1e-8)
    rng = np.random.default_rng(1)
    for _ in range(20):  # every perturbation of the optimum costs more
        assert _cost(K + 0.01 * rng.standard_normal(7) * np.abs(K).clip(0.05), x0) > best
    # the constant input opposes the offset: u = -c at rest on the reference
    assert opt["constant_m_s2"] < 0.0


def test_the_high_order_cost_agrees_with_a_simulation():
    loop = px4_inner_loop.linear_attitude_loop(px4_inner_loop.px4_loop_parameters(VehicleParams.for_profile("px4"), "roll"))
    K = commanded_loop.axis_optimum(WN, ZETA, DRAG, SETTINGS, 0, None)["K"]
    M, S, F = commanded_loop.closed_loop_high_order(loop, DRAG, K)
    Q = np.diag([*SETTINGS.Q_e[:2], *SETTINGS.q_inner])
    xi = np.zeros(M.shape[0])
    xi[0] = 1.0
    cost = commanded_loop.discounted_cost(M, S, F, Q, 1.0, SETTINGS.discount, loop.h_s, xi.copy())
    total, gamma = 0.0, math.exp(-SETTINGS.discount * loop.h_s)
    for k in range(20000):  # 80 s
        x, u = S @ xi, F @ xi
        total += gamma**k * loop.h_s * (x @ Q @ x + u * u)
        xi = M @ xi
    assert cost == pytest.approx(total, rel=1e-3)
    assert np.abs(np.linalg.eigvals(M)).max() < 1.0  # K* is stable through the 10-state loop and its dead time


def test_the_projection_recovers_a_second_order_loop_and_the_reference_rate():
    w = px4_inner_loop.fit_lines_rad_s()
    true = px4_inner_loop.SecondOrder(9.0, 0.7, 0.03, 0.0)
    fit = px4_inner_loop.fit_second_order(w, true.response(w))
    np.testing.assert_allclose([fit.wn_rad_s, fit.zeta, fit.dead_time_s], [9.0, 0.7, 0.03], rtol=1e-6)
    t = np.arange(0.0, 20.0, 0.01)
    rate, note = commanded_loop.reference_rate(1.5 * np.cos(0.5 * t), -0.75 * np.sin(0.5 * t), t)
    assert rate == pytest.approx(0.5, rel=1e-4)
    rate, note = commanded_loop.reference_rate(t, np.ones_like(t), t)  # a ramp is no oscillator
    assert rate is None and "feed-forward not compared" in note


def test_a_vehicle_without_the_px4_profile_has_no_inner_loop_model():
    with pytest.raises(ConfigError, match="profile 'ideal'.*px4"):
        px4_inner_loop.px4_loop_parameters(VehicleParams(), "roll")
