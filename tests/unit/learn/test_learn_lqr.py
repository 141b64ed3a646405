import numpy as np
import pytest
from scipy.linalg import solve_continuous_are

from ddpi_mav.errors import ConfigError
from ddpi_mav.learn import discounted_lqr, lambda_bound, tracking_system

A = np.array([[0.0, 1.0], [-5.0, -0.5]])
B = np.array([[0.0], [1.0]])
AD = np.array([[0.0, 1.0], [-5.0, 0.0]])


def test_discounted_riccati_residual_and_gain():
    rng = np.random.default_rng(3)
    A_r, B_r = rng.normal(size=(3, 3)), rng.normal(size=(3, 2))
    Q, R, lam = np.diag([1.0, 2.0, 3.0]), np.array([[2.0, 0.5], [0.5, 1.0]]), 0.3
    K, P = discounted_lqr(A_r, B_r, Q, R, lam)
    residual = A_r.T @ P + P @ A_r - lam * P - P @ B_r @ np.linalg.solve(R, B_r.T) @ P + Q
    assert np.abs(residual).max() < 1e-9 * np.abs(P).max()
    np.testing.assert_allclose(K, np.linalg.solve(R, B_r.T @ P), rtol=1e-12)
    assert np.all(np.linalg.eigvals(A_r - 0.5 * lam * np.eye(3) - B_r @ K).real < 0)


def test_seed_linear_example_values_from_the_errata():
    A_aug, B_aug, Q_aug = tracking_system(A, B, AD, 100 * np.eye(2))
    np.testing.assert_array_equal(A_aug[1], [-5.0, -0.5, 0.0, -0.5])  # seed eq (2.32)
    K, P = discounted_lqr(A_aug, B_aug, Q_aug, np.eye(1), 0.01)
    independent = solve_continuous_are(A_aug - 0.005 * np.eye(4), B_aug, Q_aug, np.eye(1))
    np.testing.assert_allclose(P, independent, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(np.diag(P), [115.548, 10.1022, 62.3597, 12.4720], atol=6e-4)
    assert abs(P[0, 1] - 6.1285) < 6e-5


def test_lambda_bound_of_the_linear_example_is_20():
    assert lambda_bound(B, np.eye(1), 100 * np.eye(2)) == pytest.approx(20.0, rel=1e-9)


def test_shape_errors():
    with pytest.raises(ConfigError):
        discounted_lqr(np.eye(2), np.ones((3, 1)), np.eye(2), np.eye(1), 0.1)
