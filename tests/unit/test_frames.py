import numpy as np
import pytest

from ddpi_mav import frames


def test_euler_quat_round_trip():
    rng = np.random.default_rng(0)
    e = rng.uniform([-3, -1.5, -3], [3, 1.5, 3], size=(200, 3))
    q = frames.quat_from_euler(e[:, 0], e[:, 1], e[:, 2])
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(frames.euler_from_quat(q), e, atol=1e-9)


def test_rotation_matches_zyx_composition():
    r, p, y = 0.3, -0.2, 1.1
    rx = np.array([[1, 0, 0], [0, np.cos(r), -np.sin(r)], [0, np.sin(r), np.cos(r)]])
    ry = np.array([[np.cos(p), 0, np.sin(p)], [0, 1, 0], [-np.sin(p), 0, np.cos(p)]])
    rz = np.array([[np.cos(y), -np.sin(y), 0], [np.sin(y), np.cos(y), 0], [0, 0, 1]])
    np.testing.assert_allclose(frames.rotation_from_euler(r, p, y), rz @ ry @ rx, atol=1e-12)


def test_positive_pitch_tilts_thrust_north():
    # Thrust acts along -z body (up). Nose up (pitch > 0) must push the vehicle backwards, i.e. south.
    thrust_ned = frames.rotation_from_euler(0.0, 0.2, 0.0) @ np.array([0, 0, -1.0])
    assert thrust_ned[0] < 0
    # Positive roll (right wing down) pushes the vehicle east.
    thrust_ned = frames.rotation_from_euler(0.2, 0.0, 0.0) @ np.array([0, 0, -1.0])
    assert thrust_ned[1] > 0


def test_quat_multiply_composes_rotations():
    a = frames.quat_from_euler(0.1, 0.2, 0.3)
    b = frames.quat_from_euler(-0.4, 0.1, 0.5)
    np.testing.assert_allclose(
        frames.rotation_from_quat(frames.quat_multiply(a, b)),
        frames.rotation_from_quat(a) @ frames.rotation_from_quat(b),
        atol=1e-12,
    )


def test_euler_rate_conversions_are_inverse():
    rng = np.random.default_rng(1)
    e = rng.uniform([-1, -1, -3], [1, 1, 3], size=(50, 3))
    w = rng.normal(size=(50, 3))
    back = frames.body_rates_from_euler_rates(e, frames.euler_rates_from_body_rates(e, w))
    np.testing.assert_allclose(back, w, atol=1e-10)


def test_zero_quaternion_is_rejected():
    with pytest.raises(ValueError):
        frames.euler_from_quat([0, 0, 0, 0])
