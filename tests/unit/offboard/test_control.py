import math

import numpy as np
import pytest

from ddpi_mav import frames
from ddpi_mav.offboard.control import CascadeController, VehicleState
from ddpi_mav.offboard.safety import Limits
from ddpi_mav.quad import behaviour as bh
from ddpi_mav.quad import reference as ref
from ddpi_mav.quad.cascade import accel_from_thrust_attitude


def state(t, p=(0, 0, -2), v=(0, 0, 0), euler=(0, 0, 0), omega=(0, 0, 0)):
    return VehicleState(t, np.array(p, float), np.array(v, float), np.array(euler, float), np.array(omega, float))


def test_hover_at_the_reference_gives_level_hover_thrust():
    ctl = CascadeController(bh.BehaviourPolicy(hover_thrust=0.42))
    out = ctl.step(state(1.0), ref.Hover(origin_ned_m=(0, 0, -2))(0.0), None)
    np.testing.assert_allclose(out.q_wxyz, [1, 0, 0, 0], atol=1e-12)
    assert out.thrust == pytest.approx(0.42) and out.torque is None and not out.saturated


def test_autopilot_mode_closed_loop_with_an_ideal_attitude_tracker():
    """True plant: pdd = g e3 - k thrust R(q_sent) e3 (attitude realised at once); converges to the spiral."""
    hover = 0.5
    ctl = CascadeController(bh.BehaviourPolicy(bh.PositionPD(feedforward=True), hover_thrust=hover),
                            Limits(tilt_max_rad=math.radians(35)))
    spiral = ref.Spiral(origin_ned_m=(0, 0, -2.5))
    p, v, dt = np.array([0.0, 0.0, -2.5]), np.zeros(3), 0.01
    for k in range(1500):
        out = ctl.step(state(k * dt, p, v), spiral(k * dt), None)
        a = accel_from_thrust_attitude(out.thrust, out.q_wxyz, hover)
        v = v + a * dt
        p = p + v * dt
        body_z = frames.rotation_from_quat(out.q_wxyz)[:, 2]
        assert math.degrees(math.acos(body_z[2])) <= 35.0 + 1e-9
    assert np.linalg.norm(p - spiral(1500 * dt).p_ned_m) < 0.02


def test_exploration_is_added_to_the_position_input_exactly():
    expl = bh.make_exploration(0.3, 0.0, 8, (1.0, 5.0), seed=2)
    policy = bh.BehaviourPolicy()
    ctl = CascadeController(policy, exploration=expl)
    r = ref.Spiral()(0.7)
    s = state(0.7, p=(0.1, 2.0, 0.2))
    out = ctl.step(s, r, 0.7)
    np.testing.assert_allclose(out.u_p_cmd_ned_m_s2 - policy.position_input(s.x_p(), r.x_d(), r.a_ned_m_s2),
                               expl.position(0.7), atol=1e-12)
    np.testing.assert_allclose(out.excitation_position, expl.position(0.7))


def test_attitude_reference_rate_is_the_backward_difference_on_vehicle_time():
    ctl = CascadeController(bh.BehaviourPolicy(), inner="torque")
    hover = ref.Hover(origin_ned_m=(0, 0, -2))(0.0)
    first = ctl.step(state(1.0, p=(0, 0, -2)), hover, None)
    np.testing.assert_allclose(first.euler_rate_d_rad_s, 0.0)
    second = ctl.step(state(1.02, p=(0.1, 0, -2)), hover, None)  # 20 ms later, 10 cm north of the reference
    expected = (second.euler_d_rad - first.euler_d_rad) / 0.02
    np.testing.assert_allclose(second.euler_rate_d_rad_s, expected, rtol=1e-9)
    assert second.euler_d_rad[1] > 0  # pitch up to accelerate south


def test_torque_mode_runs_the_attitude_pd_and_clips():
    limits = Limits(torque_max=(0.1, 0.1, 0.1))  # tighter than the default
    expl = bh.make_exploration(0.0, 0.02, 5, (1.0, 5.0), seed=4)
    policy = bh.BehaviourPolicy(attitude=bh.AttitudePD(kp=(1.0, 1.0, 1.0), kd=(0.0, 0.0, 0.0)))
    ctl = CascadeController(policy, limits, inner="torque", exploration=expl)
    hover = ref.Hover(origin_ned_m=(0, 0, -2))(0.0)
    out = ctl.step(state(0.5, euler=(0.03, 0.0, 0.0)), hover, 0.5)
    np.testing.assert_allclose(out.torque[0], -0.03 + expl.attitude(0.5)[0], atol=1e-12)
    tilted = ctl.step(state(0.51, euler=(0.5, 0.0, 0.0)), hover, 0.51)
    assert tilted.torque[0] == pytest.approx(-0.1) and tilted.saturated


def test_unknown_inner_mode_is_rejected():
    with pytest.raises(ValueError, match="inner mode"):
        CascadeController(bh.BehaviourPolicy(), inner="rates")


@pytest.mark.parametrize("mode", ["pva", "pv"])
def test_autopilot_policy_sends_the_reference_itself(mode):
    from ddpi_mav.offboard.control import setpoint_from
    from ddpi_mav.offboard.position_target import AutopilotPolicy, PositionTargetController

    spiral = ref.Spiral(origin_ned_m=(1, 2, -2.5), yaw_rad=0.3)
    point = spiral(4.0)
    out = PositionTargetController(AutopilotPolicy(mode)).step(state(9.0, p=(5, 5, -1)), point, 4.0)
    sp = setpoint_from(out, "position", 9.0, 123)
    assert sp.kind == "position" and sp.q_wxyz is None and sp.torque is None and sp.t_boot_s == 9.0
    np.testing.assert_allclose(sp.p_ned_m, point.p_ned_m)
    np.testing.assert_allclose(sp.v_ned_m_s, point.v_ned_m_s)
    assert sp.yaw_rad == pytest.approx(0.3)
    if mode == "pva":
        np.testing.assert_allclose(sp.a_ned_m_s2, point.a_ned_m_s2)
        assert np.linalg.norm(point.a_ned_m_s2) > 0.1  # the spiral's centripetal acceleration
    else:
        assert sp.a_ned_m_s2 is None


def test_autopilot_policy_refuses_exploration_and_unknown_modes():
    from ddpi_mav.errors import ConfigError
    from ddpi_mav.offboard.position_target import AutopilotPolicy, PositionTargetController

    with pytest.raises(ConfigError):
        AutopilotPolicy("a")
    with pytest.raises(ConfigError, match="exploration"):
        PositionTargetController(exploration=bh.make_exploration(0.02, 0.0, 5, (0.5, 10.0), 0))
