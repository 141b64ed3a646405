"""The realised position input and the thrust gain (ddpi_mav.quad.realised_input) against exact integrals."""

import numpy as np
import pytest

from ddpi_mav import frames
from ddpi_mav.errors import DataError
from ddpi_mav.quad import realised_input
from ddpi_mav.quad.cascade import GRAVITY_M_S2, accel_from_thrust_attitude

G = GRAVITY_M_S2


def _fine_mean(t, t_from, thrust, b3, i, n=4001):
    """Independent midpoint quadrature of thrust(t) * b3(t) over [t_i, t_i+1]."""
    s = np.linspace(t[i], t[i + 1], n)
    mid = 0.5 * (s[1:] + s[:-1])
    frac = (mid - t[i]) / (t[i + 1] - t[i])
    bb = b3[i] + frac[:, None] * (b3[i + 1] - b3[i])
    thr = thrust[np.searchsorted(t_from, mid, side="right") - 1]
    return (thr[:, None] * bb).mean(axis=0)


def test_thrust_axis_means_integrate_jumps_inside_intervals_exactly():
    rng = np.random.default_rng(0)
    t = np.cumsum(rng.uniform(0.003, 0.005, 40))
    b3 = rng.normal(size=(40, 3))
    t_from = np.concatenate([[t[0] - 0.01], np.sort(rng.uniform(t[0], t[-1], 12)), t[5:7]])
    t_from.sort()
    thrust = rng.uniform(0.3, 0.7, t_from.size)
    got = realised_input.thrust_axis_means(t, b3, t_from, thrust)
    want = np.array([_fine_mean(t, t_from, thrust, b3, i) for i in range(39)])
    np.testing.assert_allclose(got, want, atol=2e-4)  # quadrature resolution of a jump: 1/4000
    # a constant thrust and constant attitude give exactly thrust * b3
    const = realised_input.thrust_axis_means(t, np.tile([0.0, 0.0, 1.0], (40, 1)), [t[0]], [0.5])
    np.testing.assert_allclose(const, np.tile([0.0, 0.0, 0.5], (39, 1)), atol=1e-15)


def test_hold_means_of_a_piecewise_constant_signal():
    t = np.array([0.0, 1.0, 2.0, 3.0])
    t_from = np.array([0.0, 0.5, 2.0])
    values = np.array([[1.0], [3.0], [5.0]])
    np.testing.assert_allclose(realised_input.hold_means(t, t_from, values)[:, 0], [2.0, 3.0, 5.0])


def _exact_flight(k_true, n=300, seed=1):
    """Velocities of pdd = g e3 - k T b3 integrated exactly for piecewise-constant T and linear b3."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.004
    euler = np.stack([0.05 * np.sin(3 * t), 0.04 * np.cos(2 * t), 0.1 * t], -1)
    b3 = frames.rotation_from_euler(euler[:, 0], euler[:, 1], euler[:, 2])[:, :, 2]
    t_from = np.concatenate([[-0.01], np.arange(0.0013, t[-1], 0.01)])
    thrust = 0.5 + 0.05 * rng.normal(size=t_from.size)
    tb = realised_input.thrust_axis_means(t, b3, t_from, thrust)
    dv = (G * realised_input.E3 - k_true * tb) * np.diff(t)[:, None]
    v = np.concatenate([np.zeros((1, 3)), np.cumsum(dv, axis=0)])
    return t, v, tb


def test_thrust_gain_is_recovered_from_velocities():
    t, v, tb = _exact_flight(19.6, n=3000)
    gain = realised_input.estimate_thrust_gain([(t, v, tb)])
    assert gain.accel_per_thrust_m_s2 == pytest.approx(19.6, rel=1e-9)
    assert gain.hover_thrust == pytest.approx(G / 19.6, rel=1e-9)
    assert gain.residual_rms_m_s2 < 1e-6 and gain.intervals == 24
    np.testing.assert_allclose(gain.drag_1_s, 0.0, atol=1e-6)
    np.testing.assert_allclose(gain.offset_m_s2, 0.0, atol=1e-6)
    with pytest.raises(DataError, match="no thrust"):
        realised_input.estimate_thrust_gain([(t, v, np.zeros_like(tb))])


def test_thrust_gain_fit_does_not_assume_drag_free_flight():
    """dv/dt = g e3 - k T b3 - D v + c, integrated finely: k, the drag and the offset come back."""
    rng = np.random.default_rng(3)
    h, n = 0.001, 20000
    t = np.arange(n) * h
    euler = np.stack([0.2 * np.sin(1.3 * t), 0.2 * np.cos(0.7 * t), 0.0 * t], -1)
    b3 = frames.rotation_from_euler(euler[:, 0], euler[:, 1], euler[:, 2])[:, :, 2]
    thrust = 0.5 + 0.05 * np.sin(2.1 * t) + 0.01 * rng.normal(size=n)
    k, drag, c = 19.98, np.array([1.0, 1.0, 1.0]), np.array([0.2, -0.1, 0.0])
    tb = realised_input.thrust_axis_means(t, b3, t, thrust)
    v = np.zeros((n, 3))
    for i in range(n - 1):  # exact step of the linear ODE with the interval's mean input
        f = G * realised_input.E3 - k * tb[i] + c
        v[i + 1] = f / drag + (v[i] - f / drag) * np.exp(-drag * h)
    gain = realised_input.estimate_thrust_gain([(t[::4], v[::4], tb[:n - 4].reshape(-1, 4, 3).mean(axis=1))])
    assert gain.accel_per_thrust_m_s2 == pytest.approx(k, rel=2e-3)
    np.testing.assert_allclose(gain.drag_1_s, (1.0, 1.0), atol=5e-3)
    np.testing.assert_allclose(gain.offset_m_s2, c, atol=2e-2)


def test_realised_accel_matches_the_cascade_mapping():
    q = frames.quat_from_euler(0.1, -0.2, 0.3)
    b3 = frames.rotation_from_quat(q)[:, 2]
    u = realised_input.realised_accel(0.6 * b3, G / 0.5)
    np.testing.assert_allclose(u, accel_from_thrust_attitude(0.6, q, 0.5), atol=1e-12)
