"""The autopilot-path position loop: inner-loop state, dead time, kinematic velocity, and policy iteration
on a lagged plant checked against the discounted ARE of the same augmented plant."""

from __future__ import annotations

import collections

import numpy as np
import pytest

from ddpi_mav import frames
from ddpi_mav.learn import Trajectory, discounted_lqr
from ddpi_mav.learn.laws import ControlLaws
from ddpi_mav.dataset import trajectories
from ddpi_mav.quad import commanded_state, loop_settings
from ddpi_mav.training.autopilot_loop import fit as commanded_fit, inner_model, stability

WN, ZETA, DRAG = 11.0, 0.6, 1.0


def _lagged_flight(dead_steps: int, offset: float, seconds: float = 30.0, amp: float = 0.02, seed: int = 0):
    """One axis: p' = v, v' = a - d v + c, a'' = wn^2 (u(t - dead) - a) - 2 zeta wn a'; PD + sines, circle ref."""
    w, dt, h = 0.5, 0.01, 0.001
    om = np.random.default_rng(seed).uniform(0.5, 10.0, 20)
    x = np.array([0.3, 0.0, 0.0, 0.0])
    line = collections.deque([0.0] * (dead_steps + 1), maxlen=dead_steps + 1)
    n = int(seconds / dt)
    xs, us = np.zeros((n, 4)), np.zeros(n)
    for k in range(n):
        t = k * dt
        u = -4 * (x[0] - 2 * np.sin(w * t)) - 4 * (x[1] - 2 * w * np.cos(w * t)) + amp * np.sin(om * t).sum()
        xs[k], us[k] = x, u
        line.append(u)
        ua = line[0]

        def f(s):
            return np.array([s[1], s[2] - DRAG * s[1] + offset, s[3], WN**2 * (ua - s[2]) - 2 * ZETA * WN * s[3]])
        for _ in range(int(dt / h)):
            k1 = f(x)
            k2 = f(x + h / 2 * k1)
            k3 = f(x + h / 2 * k2)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + f(x + h * k3))
    t = np.arange(n) * dt
    X = np.zeros((n, commanded_state.WIDTH))
    X[:, 0], X[:, 1] = xs[:, 0] - 2 * np.sin(w * t), xs[:, 1] - 2 * w * np.cos(w * t)
    X[:, 6], X[:, 7] = xs[:, 2], xs[:, 3]
    X[:, 12], X[:, 13] = 2 * w * np.cos(w * t), -2 * w * w * np.sin(w * t)
    U = np.zeros((n, 3))
    U[:, 0] = us
    return t, X, U


def _model_gain(settings: loop_settings.LoopSettings) -> np.ndarray:
    A = np.array([[0, 1, 0, 0], [0, -DRAG, 1, 0], [0, 0, 0, 1], [0, 0, -WN**2, -2 * ZETA * WN]], float)
    B = np.array([[0.0], [0.0], [0.0], [WN**2]])
    K, _ = discounted_lqr(A, B, np.diag([100.0, 100.0, *settings.q_inner]), np.eye(1), settings.discount)
    return K[0]


def test_policy_iteration_on_the_lagged_plant_matches_the_discounted_are():
    """Dead time 30 ms (input shifted by it), drag, a constant offset: K on [e_p, e_v, a, adot] within 1e-3."""
    dead = 3
    t, X, U = _lagged_flight(dead, offset=0.3)
    U[:, 0] = np.concatenate([np.zeros(dead), U[:-dead, 0]])  # the input that acted on the inner loop
    settings = loop_settings.DEFAULTS["position"]
    law = commanded_fit.fit_axis([Trajectory(t, X, U)], settings, (np.full(3, 4.0), np.full(3, 4.0)), 0, lambda m: None)
    K, K_rest = law.linear_gains()
    learned = np.array([K[0, 0], K[0, 1], K_rest[0, 0], K_rest[0, 1]])
    expected = _model_gain(settings)
    assert law.converged and law.iterations <= 10
    np.testing.assert_allclose(learned, expected, rtol=1e-3, atol=1e-4)
    assert abs(law.diagnostics["constant_input_m_s2"]) > 0.1  # the offset is learned, not assumed away


def test_the_dead_time_is_the_shift_that_explains_the_realised_acceleration():
    t, X, U = _lagged_flight(5, offset=0.0, seconds=20.0, amp=0.3)
    residuals = [inner_model.delay_fit_residual(t, X[:, 6], np.concatenate([np.zeros(s), U[:-s or None, 0]])[:-1])
                 for s in range(0, 9)]
    assert int(np.argmin(residuals)) in (5, 6)  # 50 ms (the ZOH adds up to one step)


def test_inner_state_rate_is_the_derivative_of_the_realised_acceleration():
    t = np.linspace(0.0, 2.0, 2001)
    euler = np.stack([0.2 * np.sin(3 * t), 0.15 * np.cos(2 * t), 0.3 * t], -1)
    omega = frames.body_rates_from_euler_rates(euler, np.gradient(euler, t, axis=0))
    inner = commanded_state.inner_state(np.full_like(t, 0.5), euler, omega, 19.6)
    for a, adot in ((0, 1), (2, 3)):
        np.testing.assert_allclose(inner[5:-5, adot], np.gradient(inner[:, a], t)[5:-5], atol=2e-3)


def test_kinematic_velocity_removes_a_slow_velocity_bias():
    t = np.arange(0.0, 30.0, 0.008)
    p = np.stack([2 * np.sin(0.5 * t), 2 * np.cos(0.5 * t), -0.8 * t], -1)
    v_true = np.stack([np.cos(0.5 * t), -np.sin(0.5 * t), -0.8 + 0 * t], -1)
    v_est = v_true + 0.2 * np.sin(0.1 * t)[:, None]
    v = trajectories.kinematic_velocity(t, p, v_est, 0.5)
    core = slice(500, -500)
    assert np.abs(v[core] - v_true[core]).max() < 5e-3 < np.abs(v_est[core] - v_true[core]).max()


def test_a_commanded_law_round_trips_and_old_files_read_as_realised(tmp_path):
    t, X, U = _lagged_flight(0, offset=0.0, seconds=15.0)
    law = commanded_fit.fit_axis([Trajectory(t, X, U)], loop_settings.DEFAULTS["position"], (np.full(3, 4.0), np.full(3, 4.0)),
                                 0, lambda m: None)
    path = ControlLaws(position=law).save(tmp_path / "laws.json")
    back = ControlLaws.load(path).position
    assert back.formulation == "commanded" and len(back.state_names) == 18
    np.testing.assert_allclose(back.act(X[:5]), law.act(X[:5]))
    doc = ControlLaws(position=law).to_dict()
    doc["position"].pop("formulation")
    with pytest.raises(Exception, match="18|shapes"):
        ControlLaws.from_dict(doc)  # an 18-state law without its formulation is not a realised law


def test_axes_laws_merge_into_one_basis_with_one_constant():
    exps = np.array([[0, 0], [1, 0], [0, 0], [0, 1]])
    W = np.array([[1.0, 0.0], [2.0, 0.0], [0.0, 3.0], [0.0, 4.0]])
    unique, merged = commanded_fit._merge(exps, W)
    assert unique.shape == (3, 2)
    X = np.array([[0.5, -2.0], [1.5, 3.0]])
    feats = lambda e: np.prod(X[:, None, :] ** e[None], axis=-1)  # noqa: E731
    np.testing.assert_allclose(feats(unique) @ merged, feats(exps) @ W)


def _zoh_arx(h: float, delay_steps: int = 0, order: int = 2) -> inner_model.InnerModel:
    """The exact zero-order-hold discretisation of wn^2 / (s^2 + 2 zeta wn s + wn^2) as an ARX(order, order)
    (coefficients beyond the second zero)."""
    from scipy.signal import cont2discrete

    num, den, _ = cont2discrete(([WN**2], [1.0, 2 * ZETA * WN, WN**2]), h, method="zoh")
    b, a = np.ravel(num)[-2:], np.ravel(den)
    pad = [0.0] * (order - 2)
    return inner_model.InnerModel(order, delay_steps, np.array([-a[1], -a[2], *pad, b[0], b[1], *pad, 0.0]), 0.0)


def _continuous_max_real(gains, delay_s: float) -> float:
    """Largest real part of the continuous closed loop, the delay as a 3rd-order Pade approximant (independent answer)."""
    from math import factorial

    from scipy.interpolate import pade
    from scipy.signal import tf2ss

    p, q = pade([(-delay_s) ** k / factorial(k) for k in range(7)], 3)
    Ad, Bd, Cd, Dd = tf2ss(p.coeffs / q.coeffs[0], q.coeffs / q.coeffs[0])
    A = np.array([[0, 1, 0, 0], [0, -DRAG, 1, 0], [0, 0, 0, 1], [0, 0, -WN**2, -2 * ZETA * WN]], float)
    B = np.array([[0.0], [0.0], [0.0], [WN**2]])
    K = np.atleast_2d(np.asarray(gains, float))
    return float(np.linalg.eigvals(np.block([[A - B @ Dd @ K, B @ Cd], [-Bd @ K, Ad]])).real.max())


@pytest.mark.parametrize("gains", [(9.94, 9.98, 1.12, 0.066), (4.0, 4.0, 0.0, 0.0), (10.13, 9.23, 0.83, -0.022),
                                   (10.0, 10.0, -1.3, -0.1)])
@pytest.mark.parametrize("delay_s", [0.0, 0.04, 0.08])
def test_the_closed_loop_radius_agrees_with_the_continuous_plant(gains, delay_s):
    h = 0.004
    radius = stability.closed_loop_radius(_zoh_arx(h, int(round(delay_s / h))), h, DRAG, gains)
    # the state of a higher-order model holds more past values: the same plant gives the same radius
    assert stability.closed_loop_radius(_zoh_arx(h, int(round(delay_s / h)), 6), h, DRAG, gains) == pytest.approx(radius, abs=1e-9)
    rate = _continuous_max_real(gains, delay_s) if delay_s > 0 else float(np.linalg.eigvals(
        np.array([[0, 1, 0, 0], [0, -DRAG, 1, 0], [0, 0, 0, 1], [0, 0, -WN**2, -2 * ZETA * WN]])
        - np.outer([0, 0, 0, WN**2], gains)).real.max())
    assert (radius < 1.0) == (rate < 0.0)
    # the discrete adot (a difference quotient) and the Pade delay differ by up to ~0.08 1/s in the decay rate
    assert np.log(radius) / h == pytest.approx(rate, abs=0.1 + 0.1 * abs(rate))


def test_the_inner_model_fit_recovers_an_exact_plant_and_its_dead_time():
    """Noise-free data of the ZOH plant driven by a random input 40 ms late: the fit of order 2 finds 10 samples
    of 4 ms and the coefficients; its response is the continuous plant's (ZOH) at the sample instants."""
    h, delay = 0.004, 10
    exact = _zoh_arx(h, delay)
    u = np.random.default_rng(0).normal(size=3000)
    a = np.zeros(3001)
    th = exact.theta
    for k in range(2, 3001):
        a[k] = th[0] * a[k - 1] + th[1] * a[k - 2] + sum(th[2 + j] * u[k - 1 - delay - j] for j in range(2) if k - 1 - delay - j >= 0)
    model = inner_model.fit_inner_model([(a, u)], order=2)
    assert model.delay_steps == delay and model.residual < 1e-9
    np.testing.assert_allclose(model.theta[:4], th[:4], rtol=1e-6, atol=1e-9)
    w = np.array([1.0, 5.0, 11.0, 20.0])
    expected = WN**2 / ((1j * w) ** 2 + 2 * ZETA * WN * 1j * w + WN**2) * np.exp(-1j * w * h * (delay + 0.5))
    np.testing.assert_allclose(model.response(w, h), expected, rtol=2e-2)  # ZOH: half a sample of extra lag


def _simulated_axis(wn: float, delay: int, seed: int, h: float = 0.008, n: int = 4000, noise: float = 0.0):
    """(a, u) of wn^2 / (s^2 + 2 zeta wn s + wn^2) (ZOH), ``delay`` samples late, driven by a random input; white
    measurement noise of ``noise`` (m/s^2) on ``a``."""
    from scipy.signal import cont2discrete, lfilter

    num, den, _ = cont2discrete(([wn**2], [1.0, 2 * ZETA * wn, wn**2]), h, method="zoh")
    rng = np.random.default_rng(seed)
    u = rng.normal(size=n)
    a = lfilter(np.concatenate([np.zeros(1 + delay), np.ravel(num)[-2:]]), np.ravel(den), np.concatenate([u, u[-1:]]))
    return a + noise * rng.normal(size=n + 1), u


def test_alike_axes_share_one_inner_model_and_unlike_ones_keep_their_own():
    """Roll and pitch loops alike (same plant, independent inputs and noise): one model fitted to both axes' data, whose
    response is the plant's; a pitch loop half as fast: each axis keeps its own model and dead time. (Least squares:
    noise of 1 % of the acceleration's RMS here; at 10 % the response is 16 % low at 10 rad/s, section 9's bias.)"""
    h = 0.008
    north, east = _simulated_axis(WN, 5, 1, noise=0.002), _simulated_axis(WN, 5, 2, noise=0.002)
    shared = inner_model.fit_axis_models([[north], [east]], h)
    assert shared[0] is shared[1] and shared[0].order == inner_model.STABILITY_ORDER
    w = np.array([2.0, 6.0, 10.0])
    plant = WN**2 / ((1j * w) ** 2 + 2 * ZETA * WN * 1j * w + WN**2) * np.exp(-1j * w * h * 5.5)
    np.testing.assert_allclose(shared[0].response(w, h), plant, rtol=5e-2)
    slow = _simulated_axis(WN / 2, 8, 3, noise=0.002)
    own = inner_model.fit_axis_models([[north], [slow]], h)
    assert own[0] is not own[1]
    assert (own[0].delay_steps, own[1].delay_steps) == (5, 8)


def test_north_and_east_learned_as_one_law_match_the_are_and_act_on_their_own_variables():
    """Two flights of the same lagged plant, one on north's variables and one on east's: east's data mapped onto
    north's places and learned with north's give one law within 1e-3 of the discounted ARE, and that law mapped back
    acts on east's variables and input exactly as north's acts on north's."""
    t, X_n, U_n = _lagged_flight(0, offset=0.0, seconds=15.0)
    t, X_e, U_e = _lagged_flight(0, offset=0.0, seconds=15.0, seed=1)
    east = Trajectory(t, X_e[:, commanded_fit.SWAP_NE], U_e[:, [1, 0, 2]])  # the second flight on east's variables
    settings = loop_settings.DEFAULTS["position"]
    gains = (np.full(3, 4.0), np.full(3, 4.0))
    mapped = commanded_fit._east_as_north(east)
    np.testing.assert_array_equal(mapped.X, X_e)
    np.testing.assert_array_equal(mapped.u, U_e[:-1] if mapped.u.shape[0] < U_e.shape[0] else U_e)
    law = commanded_fit.fit_axis([Trajectory(t, X_n, U_n), mapped], settings, gains, 0,
                                 lambda m: None)
    K, K_rest = law.linear_gains()
    np.testing.assert_allclose([K[0, 0], K[0, 1], K_rest[0, 0], K_rest[0, 1]], _model_gain(settings), rtol=1e-3, atol=1e-4)
    as_east = commanded_fit._north_as_east(law)
    X = np.random.default_rng(2).normal(size=(6, commanded_state.WIDTH))
    np.testing.assert_allclose(as_east.act(X)[:, 1], law.act(X[:, commanded_fit.SWAP_NE])[:, 0])
    assert np.all(as_east.act(X)[:, [0, 2]] == 0.0)
    np.testing.assert_allclose(as_east.value(X), law.value(X[:, commanded_fit.SWAP_NE]))


def test_north_and_east_are_pooled_only_when_alike_costs_equal_and_data_highpassed():
    on = loop_settings.settings_with(loop_settings.DEFAULTS["position"], consistent_data="on")
    assert commanded_fit.pool_reason(on, shared_inner_model=True) is None
    assert "inner loops" in commanded_fit.pool_reason(on, shared_inner_model=False)
    assert "--pool-horizontal off" in commanded_fit.pool_reason(loop_settings.settings_with(on, pool_horizontal="off"), True)
    assert "costs" in commanded_fit.pool_reason(loop_settings.settings_with(on, Q_e=(100.0, 100.0, 50.0, 100.0, 100.0, 100.0)), True)
    assert "constant" in commanded_fit.pool_reason(loop_settings.settings_with(on, consistent_data="off"), True)
    assert "constant" in commanded_fit.pool_reason(loop_settings.settings_with(on, highpass_rad_s=0.0), True)
    with pytest.raises(Exception, match="pool_horizontal"):
        commanded_fit.pool_reason(loop_settings.settings_with(on, pool_horizontal="maybe"), True)
