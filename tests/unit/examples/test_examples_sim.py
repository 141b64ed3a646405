"""The examples' data generation checked against scipy's integrators, and the nonlinear acceptance run."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from ddpi_mav.errors import InsufficientExcitationError
from ddpi_mav.examples.plants import LinearExample, NonlinearExample
from ddpi_mav.examples.runner import run_linear, run_nonlinear
from ddpi_mav.examples.signals import SumOfSines, sample_times
from ddpi_mav.examples.simulate import closed_loop, expm_batch, zoh_linear, zoh_nonlinear


def test_sample_times_uniform_and_jittered():
    np.testing.assert_array_equal(sample_times(1.0, 10.0), np.arange(11) / 10.0)
    t = sample_times(20.0, 100.0, jitter=0.3, seed=4)
    h = np.diff(t)
    assert len(t) == 2001 and np.all(h >= 0.7e-2 - 1e-15) and np.all(h <= 1.3e-2 + 1e-15)
    assert h.min() < 0.72e-2 and h.max() > 1.28e-2
    with pytest.raises(ValueError):
        sample_times(1.0, 10.0, jitter=1.0)


def test_sum_of_sines_is_reproducible_and_bounded():
    s = SumOfSines.random(100, 0.01, 100.0, m=3, seed=7)
    t = np.linspace(0, 10, 1001)
    v = s(t)
    assert v.shape == (1001, 3) and np.abs(v).max() <= 1.0
    assert np.abs(s.omega_rad_s).max() <= 100.0
    np.testing.assert_array_equal(v, SumOfSines.random(100, 0.01, 100.0, m=3, seed=7)(t))


def test_expm_batch_matches_scipy():
    rng = np.random.default_rng(0)
    M = rng.normal(size=(30, 4, 4)) * rng.uniform(1e-3, 5.0, size=(30, 1, 1))
    for a, b in zip(expm_batch(M), M):
        assert np.linalg.norm(a - expm(b)) <= 1e-12 * np.linalg.norm(expm(b))


def _piecewise_ivp(rhs, x0, t, u, **kw):
    """Reference: solve_ivp on each hold interval separately (no discontinuity inside a step)."""
    x = [np.asarray(x0, float)]
    for k in range(len(t) - 1):
        sol = solve_ivp(lambda _t, s: rhs(s, u[k]), (t[k], t[k + 1]), x[-1], rtol=1e-12, atol=1e-13, **kw)
        x.append(sol.y[:, -1])
    return np.array(x)


def test_zoh_linear_is_exact_on_jittered_samples():
    ex = LinearExample()
    t = sample_times(2.0, 50.0, jitter=0.3, seed=1)
    x, u = zoh_linear(ex.A, ex.B, ex.x0, t, lambda k, tk, x: np.array([np.sin(3 * tk) - x[0]]))
    ref = _piecewise_ivp(lambda s, uk: ex.A @ s + ex.B[:, 0] * uk[0], ex.x0, t, u, method="DOP853")
    np.testing.assert_allclose(x, ref, atol=1e-10)
    np.testing.assert_allclose(u[:, 0], np.sin(3 * t[:-1]) - x[:-1, 0])


def test_zoh_nonlinear_rk4_matches_scipy():
    ex = NonlinearExample()
    t = sample_times(3.0, 100.0, jitter=0.3, seed=2)
    x, u = zoh_nonlinear(ex.rhs, ex.x0, t, lambda k, tk, x: np.array([np.cos(5 * tk) - 2 * x[0]]))
    ref = _piecewise_ivp(lambda s, uk: ex.f(s) + ex.g(s) * uk[0], ex.x0, t, u, method="DOP853")
    np.testing.assert_allclose(x, ref, atol=1e-10)


def test_closed_loop_of_a_linear_policy_matches_expm():
    ex = LinearExample()
    K = np.array([[6.0, 10.0, 0.0, -0.5]])
    t = np.linspace(0, 3, 31)
    x = closed_loop(lambda s: ex.A @ s, lambda s: ex.B[:, 0], lambda X: -X @ K.T,
                    lambda tt: np.zeros((len(tt), 2)), ex.x0, t)
    A_cl = ex.A - ex.B @ K[:, :2]
    np.testing.assert_allclose(x, np.array([expm(A_cl * tk) @ ex.x0 for tk in t]), atol=1e-8)


def test_linear_runner_reports_small_errors():
    r = run_linear(rate_hz=200.0, duration_s=10.0)
    assert r["converged"] and r["iterations"] <= 8
    assert r["errors"]["K"] < 1e-4 and r["errors"]["P_feedback"] < 1e-4
    assert r["lambda_bound"] == pytest.approx(20.0)
    assert r["tracking"]["e1_bound_learned"] == pytest.approx(r["tracking"]["e1_bound_model"], rel=1e-2)


def test_nonlinear_example_tracks_within_2cm_after_4s():
    r = run_nonlinear()
    assert r["converged"]
    tr = r["tracking"]
    assert tr["max_e_after_settle_learned"] <= 0.02
    assert tr["max_e_after_settle_learned"] < tr["max_e_after_settle_pd"] / 3
    d = r["diagnostics"]
    assert d["rank"] < d["unknowns"] and d["undetermined_terms"]  # one reference: some terms not identifiable


def test_nonlinear_example_without_exploration_is_refused():
    with pytest.raises(InsufficientExcitationError, match="exploration"):
        run_nonlinear(duration_s=5.0, exploration=0.0)
