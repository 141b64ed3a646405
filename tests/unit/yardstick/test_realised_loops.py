import numpy as np
import pytest

from ddpi_mav.yardstick import realised_loops, stub_params
from ddpi_mav.quad.loop_settings import LoopSettings, SEED
from ddpi_mav.quad.reference import Spiral
from sitl_stub.params import VehicleParams


def _are_residual(A, B, Q, R, lam, P):
    return A.T @ P + P @ A - lam * P - P @ B @ np.linalg.solve(R, B.T @ P) + Q


def test_position_gains_of_the_seed_settings_in_m_s2():
    law = realised_loops.model_law(realised_loops.position_model(), SEED["position"])
    # ALGORITHM §6: u_p in m/s^2 keeps R = I meaningful, poles near -1.0 and -9.9 rad/s
    for axis in range(3):
        np.testing.assert_allclose(law.K[axis, 2 * axis : 2 * axis + 2], [9.945, 10.944], atol=5e-4)
    assert sorted(np.round(law.poles.real, 2))[:2] == [-9.94, -9.94]
    m = realised_loops.position_model()
    s = SEED["position"]
    assert np.abs(_are_residual(m.A, m.B, s.Q_matrix(), s.R_matrix(), s.discount, law.P)).max() < 1e-9


def test_attitude_loop_of_the_seed_vehicle_has_the_fast_and_slow_poles():
    seed_vehicle = VehicleParams(max_torque_nm=(0.2, 0.2, 1.0))  # b = l k_w / J_x = 0.2 / 5.1e-3 = 39.2
    law = realised_loops.model_law(realised_loops.attitude_model(seed_vehicle), SEED["attitude"])
    np.testing.assert_allclose(law.K[0, :2], [9.95, 10.03], atol=5e-3)
    m = realised_loops.attitude_model(seed_vehicle)
    roll = np.sort(np.linalg.eigvals(m.A[:2, :2] - m.B[:2, :1] @ law.K[:1, :2]).real)
    assert roll[0] == pytest.approx(-392.0, rel=2e-3) and roll[1] == pytest.approx(-1.0, rel=1e-2)


def test_stub_attitude_input_gain_and_damping():
    p = VehicleParams(drag_angular_nm_s_rad=0.01)
    m = realised_loops.attitude_model(p)
    np.testing.assert_allclose(m.B[[1, 3, 5], [0, 1, 2]], np.array(p.max_torque_nm) / np.array(p.inertia_kgm2))
    np.testing.assert_allclose(m.A[[1, 3, 5], [1, 3, 5]], -0.01 / np.array(p.inertia_kgm2))
    drag = realised_loops.position_model(VehicleParams(drag_linear_n_s_m=0.4))
    assert drag.A[1, 1] == pytest.approx(-0.2)


def test_spiral_exosystem_generates_the_reference():
    ref = Spiral(origin_ned_m=(0.0, 0.0, 0.0))
    A_d = realised_loops.spiral_exosystem(ref.rate_rad_s)
    t = np.linspace(0, 10, 7)
    r = ref(t)
    x_d = r.x_d()
    rate = np.stack([r.v_ned_m_s[:, 0], r.a_ned_m_s2[:, 0], r.v_ned_m_s[:, 1], r.a_ned_m_s2[:, 1],
                     r.v_ned_m_s[:, 2], r.a_ned_m_s2[:, 2]], -1)
    np.testing.assert_allclose(x_d @ A_d.T, rate, atol=1e-12)


def test_feedback_block_of_the_tracking_problem_is_the_error_law():
    s = LoopSettings((2500.0, 100.0) * 3, (1.0,) * 3, 0.01)
    m = realised_loops.position_model()
    K_aug = realised_loops.tracking_gains(m, realised_loops.spiral_exosystem(0.5), s)
    np.testing.assert_allclose(K_aug[:, :6], realised_loops.model_law(m, s).K, atol=1e-8)


def test_compare_and_stub_params(tmp_path):
    s = SEED["position"]
    K = realised_loops.model_law(realised_loops.position_model(), s).K
    out = realised_loops.compare("position", K * 1.01, VehicleParams(), s)
    assert out["relative_error"] == pytest.approx(0.01, rel=1e-9)
    toml = tmp_path / "stub.toml"
    toml.write_text("[vehicle]\nmass_kg = 3.0\n")
    assert stub_params.load_stub_params(toml).mass_kg == 3.0
    assert stub_params.load_stub_params(None) == VehicleParams()
