import numpy as np

from ddpi_mav import frames
from ddpi_mav.quad import cascade


def test_hover_is_level_at_hover_thrust():
    q, thrust = cascade.thrust_attitude_from_accel([0.0, 0.0, 0.0], 0.0, hover_thrust=0.5)
    np.testing.assert_allclose(q, [1, 0, 0, 0], atol=1e-12)
    assert abs(thrust - 0.5) < 1e-12


def test_round_trip_accel_thrust_attitude():
    rng = np.random.default_rng(2)
    u = rng.normal(scale=3.0, size=(100, 3))
    yaw = rng.uniform(-3, 3, size=100)
    q, thrust = cascade.thrust_attitude_from_accel(u, yaw, hover_thrust=0.45)
    np.testing.assert_allclose(cascade.accel_from_thrust_attitude(thrust, q, 0.45), u, atol=1e-9)
    np.testing.assert_allclose(frames.euler_from_quat(q)[:, 2], yaw, atol=1e-9)


def test_accelerating_north_pitches_nose_down():
    q, _ = cascade.thrust_attitude_from_accel([2.0, 0.0, 0.0], 0.0, hover_thrust=0.5)
    roll, pitch, yaw = frames.euler_from_quat(q)
    assert pitch < 0 and abs(roll) < 1e-12 and abs(yaw) < 1e-12


def test_quat_from_rotation_inverts_rotation_from_quat():
    rng = np.random.default_rng(3)
    q = frames.quat_normalize(rng.normal(size=(500, 4)))
    q = np.where(q[:, :1] < 0, -q, q)
    np.testing.assert_allclose(cascade.quat_from_rotation(frames.rotation_from_quat(q)), q, atol=1e-10)
