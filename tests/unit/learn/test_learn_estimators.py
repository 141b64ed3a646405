"""The instrumental-variable estimator against the discounted ARE: exact on noise-free data, consistent
where least squares is biased by measurement noise on the logged states, refusals kept."""

import numpy as np
import pytest

import ddpi_mav.learn.trainer as trainer_module
from ddpi_mav.errors import ConfigError, DataError, InsufficientExcitationError
from ddpi_mav.examples.signals import measurement_noise
from ddpi_mav.learn import Trajectory
from ddpi_mav.learn.moments import compute_moments

from test_learn_excitation import circle_tracking, circle_trainer
from test_learn_trainer import augmented_are, learned, rel, seed_tracking_data, tracking_trainer

IV = dict(estimator="iv", window_s=0.02, stride_s=0.001)


@pytest.fixture(scope="module")
def clean():
    return seed_tracking_data(1000.0)


def noisy(data, seed):
    """Position-like 1e-3, velocity-like 1e-2 of the RMS on the logged x = e + x_d (x_d stays exact)."""
    x = data.X[:, :2] + data.X[:, 2:]
    X = data.X.copy()
    X[:, :2] += measurement_noise(x, (1e-3, 1e-2), seed)
    return Trajectory(data.t, X, data.u)


def test_iv_on_noise_free_data_matches_the_ARE(clean):
    trainer = tracking_trainer(**IV).fit(clean)
    K, P = learned(trainer)
    K_star, P_star = augmented_are()
    assert trainer.converged_ and trainer.n_iter_ <= 8
    assert rel(K, K_star) <= 1e-5
    assert rel(P[:2], P_star[:2]) <= 1e-5  # the error rows: all that the policy depends on
    d = trainer.diagnostics_
    # the noise offset is confounded with the oscillator energy xd1^2 + xd2^2/5 (constant on the reference)
    assert d["estimator"] == "iv" and "noise offset" in d["undetermined_terms"]
    assert set(d["undetermined_terms"]) <= {"V:x3^2", "V:x4^2", "noise offset"}  # x3, x4 = xd1, xd2
    assert d["instrument_rank"] >= d["unknowns"] and d["iv_lag_samples"] == [21]
    without = tracking_trainer(**IV, iv_offset=False).fit(clean)
    assert rel(learned(without)[1], P_star) <= 1e-4 and without.diagnostics_["undetermined_terms"] == []


@pytest.mark.parametrize("seed", [0, 1])
def test_iv_is_consistent_where_least_squares_is_biased(clean, seed):
    data = noisy(clean, seed)
    K_star, P_star = augmented_are()
    ols = rel(learned(tracking_trainer(max_iter=30).fit(data))[0], K_star)
    ols_long = rel(learned(tracking_trainer(max_iter=30, window_s=0.02, stride_s=0.001).fit(data))[0], K_star)
    iv = tracking_trainer(**IV).fit(data)
    K, P = learned(iv)
    assert ols > 0.3 and ols_long > 3 * rel(K, K_star)
    assert iv.converged_ and rel(K, K_star) < 2e-3 and rel(P[:2], P_star[:2]) < 3e-3
    assert iv.diagnostics_["noise_offset"] != 0.0


def test_iv_compressed_factor_does_not_grow_with_the_log(clean):
    sizes = []
    for n in (5001, 20001):
        part = Trajectory(clean.t[:n], clean.X[:n], clean.u[: n - 1])
        t = tracking_trainer(**IV)
        Q, R, _ = t._validate([part])
        mom = compute_moments([part], t.critic, t.actor, Q, R, 0.02, 0.001, None, "iv", None)
        sizes.append(mom.R.shape)
        assert mom.n_windows == n - 1 - 20 - 21 + 1
    assert sizes[0] == sizes[1] and sizes[0][1] == mom.layout.n_moments


def test_iv_refuses_no_exploration(zoh):
    _, _, W0, data = circle_tracking(zoh, noise_amplitude=0.0)
    with pytest.raises(InsufficientExcitationError, match="no exploration.*input 1"):
        circle_trainer(W0, estimator="iv", window_s=0.05, stride_s=0.01).fit(data)


def test_iv_rank_check_refuses_no_exploration_without_the_input_check(zoh, monkeypatch):
    monkeypatch.setattr(trainer_module, "MIN_EXCITATION", 0.0)
    _, _, W0, data = circle_tracking(zoh, noise_amplitude=0.0)
    with pytest.raises(InsufficientExcitationError, match=r"policy is not determined.*rank \d+ of 53.*condition number") as err:
        circle_trainer(W0, estimator="iv", window_s=0.05, stride_s=0.01).fit(data)
    assert "u1:e_pn" in str(err.value)


def test_iv_counts_only_windows_with_an_instrument_window(zoh):
    _, _, W0, data = circle_tracking(zoh, duration_s=0.6)  # 54 intervals: 54 OLS windows, 54 - 2 IV windows
    with pytest.raises(InsufficientExcitationError, match="52 windows for 53 unknowns.*1 noise offset.*instruments"):
        circle_trainer(W0, estimator="iv", iv_lag_s=0.01).fit(Trajectory(data.t[:55], data.X[:55], data.u[:54]))


def test_iv_feedback_still_exact_along_one_reference(zoh):
    A, B, W0, data = circle_tracking(zoh)
    trainer = circle_trainer(W0, estimator="iv", window_s=0.1, stride_s=0.01).fit(data)
    d = trainer.diagnostics_
    assert d["rank"] < d["unknowns"] and all("_d" in n or n == "noise offset" for n in d["undetermined_terms"])


@pytest.mark.parametrize("change, match", [(dict(estimator="tls"), "estimator must be one of ols, iv"),
                                           (dict(estimator="iv", iv_lag_s=-1.0), "iv_lag_s")])
def test_bad_estimator_settings_are_config_errors(clean, change, match):
    with pytest.raises(ConfigError, match=match):
        tracking_trainer(**change).fit(clean)



@pytest.mark.parametrize("seed", [None, 0])
def test_supplied_instrument_proxies_replace_the_lagged_window(clean, seed):
    """Proxies independent of the noise (here the noise-free states: an ideal first stage) are used over the
    same window (no lag): exact on noise-free data, within 2e-3 of the ARE on the noisy log."""
    data = clean if seed is None else noisy(clean, seed)
    K_star, P_star = augmented_are()
    trainer = tracking_trainer(**IV).fit(Trajectory(data.t, data.X, data.u, instrument_X=clean.X, instrument_u=clean.u))
    K, P = learned(trainer)
    assert trainer.converged_ and rel(K, K_star) < (1e-5 if seed is None else 2e-3)
    d = trainer.diagnostics_
    assert d["iv_lag_samples"] == [0] and d["windows"] == len(clean.t) - 20  # no window lost to a lag

def test_instrument_proxies_must_match_the_data():
    t = np.linspace(0.0, 1.0, 11)
    with pytest.raises(DataError, match="instrument_X / instrument_u must have the shapes"):
        Trajectory(t, np.zeros((11, 2)), np.zeros((10, 1)), instrument_X=np.zeros((11, 3)), instrument_u=np.zeros((10, 1)))
    with pytest.raises(DataError, match="given together"):
        Trajectory(t, np.zeros((11, 2)), np.zeros((10, 1)), instrument_X=np.zeros((11, 2)))
