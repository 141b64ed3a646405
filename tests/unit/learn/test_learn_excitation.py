"""Identifiability: undetermined reference terms are expected (minimum norm, reported); data that do
not determine the policy raise InsufficientExcitationError."""

import numpy as np
import pytest
from scipy.linalg import solve_continuous_are

import ddpi_mav.learn.trainer as trainer_module
from ddpi_mav.errors import ConfigError, DataError, DdpiError, InsufficientExcitationError
from ddpi_mav.examples.signals import SumOfSines
from ddpi_mav.learn import PolicyIterationTrainer, PolynomialBasis, Trajectory, linear_gain

OMEGA = 0.5


def circle_tracking(zoh, noise_amplitude=0.3, duration_s=30.0, rate_hz=100.0, channels=(0, 1)):
    """Two axes of a double integrator with drag tracking one circle: X = [e_pn, e_vn, e_pe, e_ve, pn_d, vn_d, pe_d, ve_d]."""
    A = np.kron(np.eye(2), [[0.0, 1.0], [0.0, -0.1]])
    B = np.kron(np.eye(2), [[0.0], [1.0]])
    t = np.arange(int(duration_s * rate_hz) + 1) / rate_hz
    xd = np.stack([2 * np.sin(OMEGA * t), 2 * OMEGA * np.cos(OMEGA * t), 2 * np.cos(OMEGA * t), -2 * OMEGA * np.sin(OMEGA * t)], 1)
    noise = SumOfSines.random(20, noise_amplitude, 20.0, 2, seed=3)(t)
    noise[:, [c for c in (0, 1) if c not in channels]] = 0.0
    W0 = np.zeros((8, 2))
    W0[0, 0] = W0[2, 1] = -2.0
    W0[1, 0] = W0[3, 1] = -3.0
    x, u = zoh(A, B, lambda k, x: np.concatenate([x - xd[k], xd[k]]) @ W0 + noise[k], xd[0] + 0.2, t)
    return A, B, W0, Trajectory(t, np.hstack([x - xd, xd]), u)


NAMES = ["e_pn", "e_vn", "e_pe", "e_ve", "pn_d", "vn_d", "pe_d", "ve_d"]


def circle_trainer(W0, **kw):
    Q = np.diag([100.0] * 4 + [0.0] * 4)
    return PolicyIterationTrainer(Q, np.eye(2), 0.01, PolynomialBasis(8, (2,)), PolynomialBasis(8, (1,)), W0,
                                  var_names=NAMES, **kw)


def test_reference_terms_of_one_reference_are_undetermined_but_the_feedback_is_exact(zoh):
    A, B, W0, data = circle_tracking(zoh)
    trainer = circle_trainer(W0).fit(data)
    d = trainer.diagnostics_
    assert d["rank"] < d["unknowns"] == 36 + 16
    # only terms with a reference variable (v_d = w p_d etc. hold exactly on one circle), no pure feedback term
    assert d["undetermined_terms"] and all("_d" in name for name in d["undetermined_terms"])
    actor_terms = [name.split(":")[1] for name in d["undetermined_terms"] if name.startswith("u")]
    assert actor_terms and not any(term.startswith("e_") for term in actor_terms)
    Ad = np.array([[0, 1, 0, 0], [-OMEGA**2, 0, 0, 0], [0, 0, 0, 1], [0, 0, -OMEGA**2, 0]], float)
    A_aug = np.block([[A, A - Ad], [np.zeros((4, 4)), Ad]])
    B_aug = np.vstack([B, np.zeros((4, 2))])
    P = solve_continuous_are(A_aug - 0.005 * np.eye(8), B_aug, np.diag([100.0] * 4 + [0.0] * 4), np.eye(2))
    K_star = B_aug.T @ P
    K = linear_gain(trainer.actor, trainer.actor_weights_)
    assert np.linalg.norm(K[:, :4] - K_star[:, :4]) / np.linalg.norm(K_star[:, :4]) < 1e-4
    # the feed-forward along the reference flown is determined too, whatever the split of its weights
    # (to the trapezoid's O(h^2) at 100 Hz: 8e-4 measured here, 8e-6 at 1 kHz)
    X_ref = np.hstack([np.zeros((data.n_samples, 4)), data.X[:, 4:]])
    np.testing.assert_allclose(trainer.policy(X_ref), -X_ref @ K_star.T, atol=2e-3 * np.abs(X_ref @ K_star.T).max())


def test_no_exploration_raises(zoh):
    _, _, W0, data = circle_tracking(zoh, noise_amplitude=0.0)
    with pytest.raises(InsufficientExcitationError, match="no exploration.*input 1") as err:
        circle_trainer(W0).fit(data)
    assert isinstance(err.value, ValueError) and isinstance(err.value, DdpiError)


def test_exploration_on_one_input_only_names_the_other(zoh):
    _, _, W0, data = circle_tracking(zoh, channels=(0,))
    with pytest.raises(InsufficientExcitationError, match="input 2"):
        circle_trainer(W0).fit(data)


def test_rank_check_refuses_no_exploration_even_without_the_input_check(zoh, monkeypatch):
    monkeypatch.setattr(trainer_module, "MIN_EXCITATION", 0.0)
    _, _, W0, data = circle_tracking(zoh, noise_amplitude=0.0)
    with pytest.raises(InsufficientExcitationError, match=r"policy is not determined.*rank \d+ of 52.*condition number") as err:
        circle_trainer(W0).fit(data)
    assert "u1:e_pn" in str(err.value)


def test_fewer_windows_than_unknowns(zoh):
    _, _, W0, data = circle_tracking(zoh, duration_s=0.4)
    with pytest.raises(InsufficientExcitationError, match="40 windows for 52 unknowns"):
        circle_trainer(W0).fit(data)


def _regulation(zoh, extra_state):
    rng = np.random.default_rng(5)
    A, B = rng.normal(size=(3, 3)), rng.normal(size=(3, 1))
    K_b = B.T @ solve_continuous_are(A, B, np.eye(3), np.eye(1))
    t = np.arange(8001) * 1e-3
    noise = SumOfSines.random(10, 0.5, 10.0, 1, seed=2)(t)
    x, u = zoh(A, B, lambda k, x: -K_b @ x + noise[k], np.array([1.0, 0.0, -1.0]), t)
    X = np.hstack([x, extra_state(x)])
    W0 = np.vstack([-K_b.T, np.zeros((1, 1))])
    trainer = PolicyIterationTrainer(np.diag([1.0, 1.0, 1.0, 0.0]), np.eye(1), 0.1, PolynomialBasis(4, (2,)),
                                     PolynomialBasis(4, (1,)), W0).fit(Trajectory(t, X, u))
    K_star = B.T @ solve_continuous_are(A - 0.05 * np.eye(3), B, np.eye(3), np.eye(1))
    return trainer, K_star, X


def test_a_variable_identically_zero_on_the_data_gets_zero_weights(zoh):
    trainer, K_star, X = _regulation(zoh, lambda x: np.zeros((len(x), 1)))
    d = trainer.diagnostics_
    assert d["rank"] == d["unknowns"] - 5
    assert set(d["undetermined_terms"]) == {"V:x1*x4", "V:x2*x4", "V:x3*x4", "V:x4^2", "u1:x4"}
    assert trainer.actor_weights_[3, 0] == 0.0
    K = linear_gain(trainer.actor, trainer.actor_weights_)
    assert np.linalg.norm(K[:, :3] - K_star) / np.linalg.norm(K_star) < 1e-5


def test_a_duplicated_variable_is_harmless_for_the_policy_on_the_data(zoh):
    trainer, K_star, X = _regulation(zoh, lambda x: x[:, :1])
    assert "u1:x1" in trainer.diagnostics_["undetermined_terms"] and "u1:x4" in trainer.diagnostics_["undetermined_terms"]
    np.testing.assert_allclose(trainer.policy(X), -X[:, :3] @ K_star.T, atol=1e-5 * np.abs(X[:, :3] @ K_star.T).max())


@pytest.mark.parametrize("change, match", [
    (dict(R=-np.eye(2)), "positive definite"),
    (dict(initial_policy=np.zeros((7, 2))), "initial_policy"),
    (dict(critic=PolynomialBasis(6, (2,))), "critic basis"),
    (dict(discount=-0.1), "discount"),
    (dict(window_s=0.0), "window_s"),
    (dict(Q=np.ones((8, 7))), "Q must"),
])
def test_bad_parameters_are_config_errors(zoh, change, match):
    _, _, W0, data = circle_tracking(zoh, duration_s=3.0)
    kw = dict(Q=np.diag([100.0] * 4 + [0.0] * 4), R=np.eye(2), discount=0.01, critic=PolynomialBasis(8, (2,)),
              actor=PolynomialBasis(8, (1,)), initial_policy=W0)
    kw.update(change)
    with pytest.raises(ConfigError, match=match):
        PolicyIterationTrainer(**kw).fit(data)


def test_inconsistent_trajectories_are_data_errors(zoh):
    _, _, W0, data = circle_tracking(zoh, duration_s=3.0)
    other = Trajectory(data.t, data.X[:, :6], data.u)
    with pytest.raises(DataError, match="trajectory 1"):
        circle_trainer(W0).fit([data, other])
    with pytest.raises(DataError):
        circle_trainer(W0).fit([])
