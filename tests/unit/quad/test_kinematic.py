"""The flight's consistent-velocity filter against the continuous first-order complementary filter."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ddpi_mav.quad.kinematic import KinematicVelocity, kinematic_velocity_causal, tau_from_cutoff

DT = 0.01


def _track(t, p, v, cutoff_hz=0.5):
    return kinematic_velocity_causal(t, p, v, cutoff_hz)


def test_a_consistent_estimate_passes_unchanged():
    t = np.arange(0.0, 20.0, DT)
    v = np.stack([np.cos(0.5 * t), -np.sin(0.5 * t), 0.8 * np.ones_like(t)], axis=1)
    p = np.stack([2 * np.sin(0.5 * t), 2 * np.cos(0.5 * t), 0.8 * t], axis=1)  # p' = v exactly
    v_c = _track(t, p, v)
    # forward-Euler prediction of p_hat: the residual is the integration error, O(dt^2 * a / tau)
    assert np.abs(v_c - v).max() < 5e-3


def test_a_velocity_bias_is_removed_with_the_filter_time_constant():
    t = np.arange(0.0, 10.0, DT)
    v_true = np.zeros((len(t), 3))
    p = np.zeros((len(t), 3))
    bias = np.array([0.3, -0.2, 0.1])  # m/s, what EKF2's velocity carries and its position does not
    v_c = _track(t, p, v_true + bias)
    tau = tau_from_cutoff(0.5)
    expected = bias * np.exp(-t / tau)[:, None]  # continuous filter: v_c = b exp(-t / tau)
    assert np.abs(v_c - expected).max() < 0.02 * np.abs(bias).max()
    assert np.abs(v_c[t > 5 * tau]).max() < 0.01 * np.abs(bias).max()


@pytest.mark.parametrize("f_hz", [0.05, 0.5, 5.0])
def test_a_sinusoidal_velocity_error_is_attenuated_as_the_high_pass_predicts(f_hz):
    t = np.arange(0.0, 60.0, DT)
    w = 2 * math.pi * f_hz
    err = np.sin(w * t)[:, None] * np.ones(3)
    v_c = _track(t, np.zeros((len(t), 3)), err)
    tau = tau_from_cutoff(0.5)
    gain = w * tau / math.hypot(1.0, w * tau)  # |j w tau / (j w tau + 1)|
    late = t > 30.0
    measured = np.sqrt(2 * np.mean(v_c[late, 0] ** 2))
    assert measured == pytest.approx(gain, rel=0.03)


def test_repeats_give_the_same_answer_and_a_gap_restarts_from_the_estimate():
    f = KinematicVelocity(0.5)
    first = f.step(0.0, [0.0, 0.0, 0.0], [1.0, 0.0, 0.0])
    assert first.tolist() == [1.0, 0.0, 0.0]
    second = f.step(0.01, [0.0, 0.0, 0.0], [1.0, 0.0, 0.0])
    assert second[0] < 1.0  # p_hat ran ahead of p: the position pulls the velocity back
    assert f.step(0.01, [5.0, 5.0, 5.0], [9.0, 9.0, 9.0]).tolist() == second.tolist()
    assert f.step(2.0, [5.0, 0.0, 0.0], [0.2, 0.0, 0.0]).tolist() == [0.2, 0.0, 0.0]
    with pytest.raises(ValueError):
        KinematicVelocity(0.0)
