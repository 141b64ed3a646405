"""The trainer against independent answers: scipy's ARE for the discounted LQ problem, and a
least-squares problem assembled directly from the samples."""

import numpy as np
import pytest
from scipy.linalg import solve_continuous_are

from ddpi_mav.examples.plants import LinearExample
from ddpi_mav.examples.signals import SumOfSines, sample_times
from ddpi_mav.examples.simulate import zoh_linear
from ddpi_mav.learn import PolicyIterationTrainer, PolynomialBasis, Trajectory, linear_gain, quadratic_matrix

LAM = 0.01
KP, KD = 10.0, 5.0


def seed_tracking_data(rate_hz, jitter=0.0, duration_s=20.0, seed=0):
    ex = LinearExample()
    t = sample_times(duration_s, rate_hz, jitter, seed)
    xd = ex.reference(t)
    noise = SumOfSines.random(20, 1.0, 20.0, 1, seed + 1)(t)[:, 0]
    x, u = zoh_linear(ex.A, ex.B, ex.x0, t, lambda k, _t, x: np.array([-KP * (x[0] - xd[k, 0]) - KD * (x[1] - xd[k, 1]) + noise[k]]))
    return Trajectory(t, np.hstack([x - xd, xd]), u)


def augmented_are():
    """Independent model-based answer for X = [e; x_d]: e' = A e + (A - Ad) x_d + B u, x_d' = Ad x_d."""
    A = np.array([[0.0, 1.0], [-5.0, -0.5]])
    Ad = np.array([[0.0, 1.0], [-5.0, 0.0]])
    A_aug = np.block([[A, A - Ad], [np.zeros((2, 2)), Ad]])
    B_aug = np.array([[0.0], [1.0], [0.0], [0.0]])
    Q_aug = np.diag([100.0, 100.0, 0.0, 0.0])
    P = solve_continuous_are(A_aug - LAM / 2 * np.eye(4), B_aug, Q_aug, np.eye(1))
    return B_aug.T @ P, P


def tracking_trainer(**kw):
    W0 = np.array([[-KP], [-KD], [0.0], [0.0]])
    return PolicyIterationTrainer(np.diag([100.0, 100.0, 0.0, 0.0]), np.eye(1), LAM, PolynomialBasis(4, (2,)),
                                  PolynomialBasis(4, (1,)), W0, **kw)


def rel(a, b):
    return np.linalg.norm(a - b) / np.linalg.norm(b)


def learned(trainer):
    return linear_gain(trainer.actor, trainer.actor_weights_), quadratic_matrix(trainer.critic, trainer.critic_weights_)


@pytest.fixture(scope="module")
def data_1khz():
    return seed_tracking_data(1000.0)


def test_linear_example_1khz_matches_the_ARE(data_1khz):
    trainer = tracking_trainer().fit(data_1khz)
    K, P = learned(trainer)
    K_star, P_star = augmented_are()
    assert trainer.converged_ and trainer.n_iter_ <= 8
    assert rel(K, K_star) <= 1e-5
    assert rel(P, P_star) <= 1e-4  # the whole augmented P, reference block included
    assert rel(P[:2, :2], P_star[:2, :2]) <= 1e-5
    assert trainer.diagnostics_["rank"] == trainer.diagnostics_["unknowns"] == 14
    assert trainer.diagnostics_["undetermined_terms"] == []


def test_linear_example_100hz_with_30_percent_jitter():
    data = seed_tracking_data(100.0, jitter=0.3)
    h = np.diff(data.t)
    assert h.max() / h.min() > 1.7  # the jitter is really there
    trainer = tracking_trainer().fit(data)
    K, P = learned(trainer)
    K_star, P_star = augmented_are()
    assert trainer.converged_ and trainer.n_iter_ <= 8
    assert rel(K, K_star) <= 2e-4
    assert rel(P, P_star) <= 5e-3


def test_a_nominal_dt_instead_of_the_logged_stamps_would_be_wrong():
    data = seed_tracking_data(100.0, jitter=0.3)
    nominal = Trajectory(np.arange(data.n_samples) * 0.01, data.X, data.u)
    K_star, _ = augmented_are()
    good = rel(learned(tracking_trainer().fit(data))[0], K_star)
    bad = rel(learned(tracking_trainer(max_iter=20).fit(nominal))[0], K_star)
    assert bad > 100 * good


@pytest.fixture(scope="module")
def random_plant(zoh):
    rng = np.random.default_rng(11)
    A = rng.normal(size=(3, 3))
    B = rng.normal(size=(3, 2))
    K_b = solve_continuous_are(A, B, np.eye(3), np.eye(2))  # a stabilising behaviour gain
    K_b = B.T @ K_b
    t = np.arange(0, 10.0001, 1e-3)
    noise = SumOfSines.random(15, 0.5, 15.0, 2, seed=4)(t)
    x, u = zoh(A, B, lambda k, x: -K_b @ x + noise[k], np.array([1.0, -1.0, 0.5]), t)
    return A, B, K_b, t, x, u


def test_any_stabilisable_plant_given_through_Trajectory(random_plant):
    A, B, K_b, t, x, u = random_plant
    Q, R, lam = np.diag([3.0, 1.0, 2.0]), np.array([[1.0, 0.3], [0.3, 2.0]]), 0.1
    trainer = PolicyIterationTrainer(Q, R, lam, PolynomialBasis(3, (2,)), PolynomialBasis(3, (1,)), -K_b.T)
    trainer.fit(Trajectory(t, x, u))
    P_star = solve_continuous_are(A - lam / 2 * np.eye(3), B, Q, R)
    K_star = np.linalg.solve(R, B.T @ P_star)
    K, P = learned(trainer)
    assert trainer.converged_
    assert rel(K, K_star) < 1e-5 and rel(P, P_star) < 1e-5
    X = np.random.default_rng(0).normal(size=(5, 3))
    np.testing.assert_allclose(trainer.policy(X), -X @ K.T, rtol=1e-12)
    np.testing.assert_allclose(trainer.value(X), np.einsum("ni,ij,nj->n", X, P, X), rtol=1e-12)


def test_several_segments_never_share_a_window(random_plant):
    A, B, K_b, t, x, u = random_plant
    Q, R = np.eye(3), np.eye(2)
    make = lambda: PolicyIterationTrainer(Q, R, 0.1, PolynomialBasis(3, (2,)), PolynomialBasis(3, (1,)), -K_b.T, window_s=0.01)
    segments = [Trajectory(t[a:b], x[a:b], u[a : b - 1]) for a, b in ((0, 3001), (3500, 6001), (6500, 10001))]
    split = make().fit(segments)
    assert split.diagnostics_["windows"] == sum((s.n_samples - 1) // 10 for s in segments)
    assert split.diagnostics_["trajectories"] == 3
    # glue the segments into one log with the gaps closed: windows across the seams see jumps
    glued = Trajectory(np.concatenate([s.t - s.t[0] + 4 * i for i, s in enumerate(segments)]),
                       np.vstack([s.X for s in segments]), np.vstack([np.vstack([s.u_hold, s.u_hold[-1:]]) for s in segments]))
    P_star = solve_continuous_are(A - 0.05 * np.eye(3), B, Q, R)
    K_star = B.T @ P_star
    assert rel(learned(split)[0], K_star) < 1e-5
    assert rel(learned(make().fit(glued))[0], K_star) > 10 * rel(learned(split)[0], K_star)


def test_callable_initial_policy_equals_the_weight_array(data_1khz):
    by_weights = tracking_trainer().fit(data_1khz)
    W0 = np.array([[-KP], [-KD], [0.0], [0.0]])
    by_callable = PolicyIterationTrainer(np.diag([100.0, 100.0, 0.0, 0.0]), np.eye(1), LAM, PolynomialBasis(4, (2,)),
                                         PolynomialBasis(4, (1,)), lambda X: X @ W0).fit(data_1khz)
    np.testing.assert_allclose(by_callable.actor_weights_, by_weights.actor_weights_, rtol=1e-9)
    assert np.isinf(by_callable.history_[0]["weight_change"])


def test_first_iteration_equals_a_directly_assembled_least_squares_problem():
    """Assemble Lambda and Upsilon of ALGORITHM (*) from the samples, window by window, and solve."""
    data = seed_tracking_data(200.0, duration_s=5.0)
    trainer = tracking_trainer(max_iter=1).fit(data)
    critic, actor = PolynomialBasis(4, (2,)), PolynomialBasis(4, (1,))
    W0 = np.array([[-KP], [-KD], [0.0], [0.0]])
    Q = np.diag([100.0, 100.0, 0.0, 0.0])
    rows, rhs = [], []
    for k in range(data.n_samples - 1):
        t0, t1 = data.t[k], data.t[k + 1]
        X0, X1, uk = data.X[k], data.X[k + 1], data.u[k]
        trap = lambda f: 0.5 * (t1 - t0) * (f(X0) + f(X1))
        crit = critic(X1) - critic(X0) - LAM * trap(critic)
        act = -2.0 * trap(lambda X: (X @ W0 - uk) * actor(X))
        rows.append(np.concatenate([crit, act]))
        rhs.append(-trap(lambda X: X @ Q @ X + (X @ W0) @ (X @ W0)))
    L = np.array(rows)
    s = np.linalg.norm(L, axis=0)
    theta = np.linalg.lstsq(L / s, np.array(rhs), rcond=None)[0] / s
    np.testing.assert_allclose(trainer.critic_weights_, theta[:10], rtol=1e-8)
    np.testing.assert_allclose(trainer.actor_weights_[:, 0], theta[10:], rtol=1e-8)


def test_history_callback_and_diagnostics(data_1khz):
    calls = []
    trainer = tracking_trainer(on_iteration=lambda i, c, r: calls.append((i, c, r))).fit(data_1khz)
    assert [c[0] for c in calls] == list(range(1, trainer.n_iter_ + 1))
    assert [c[1] for c in calls] == [h["weight_change"] for h in trainer.history_]
    assert trainer.history_[-1]["weight_change"] < 1e-8
    assert all(h["residual"] < 1e-6 for h in trainer.history_)
    d = trainer.diagnostics_
    assert d["windows"] == data_1khz.n_samples - 1 and d["unknowns"] == 14
    assert 1 < d["condition"] < 1e10
    assert d["stop_reason"] == "tol"


@pytest.mark.parametrize("window_s, stride_s, windows", [(0.01, None, 2000), (0.01, 0.005, 3999), (0.0104, 0.02, 1000)])
def test_window_and_stride_are_whole_sample_intervals(data_1khz, window_s, stride_s, windows):
    trainer = tracking_trainer(window_s=window_s, stride_s=stride_s).fit(data_1khz)
    assert trainer.diagnostics_["windows"] == windows
    K_star, _ = augmented_are()
    assert rel(learned(trainer)[0], K_star) < 1e-5


def test_plateau_rule_stops_when_the_change_stops_shrinking(data_1khz):
    trainer = tracking_trainer(tol=1e-20, patience=2).fit(data_1khz)  # below rounding
    assert trainer.stop_reason_ == "plateau" and trainer.converged_
    assert trainer.n_iter_ < 50


def test_max_iter_leaves_converged_false(data_1khz):
    trainer = tracking_trainer(max_iter=2).fit(data_1khz)
    assert trainer.n_iter_ == 2 and not trainer.converged_ and trainer.stop_reason_ == "max_iter"


def test_not_fitted():
    with pytest.raises(RuntimeError, match="fit"):
        tracking_trainer().policy(np.zeros((1, 4)))
