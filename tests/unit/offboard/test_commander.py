"""The wire form of set-points, through the real pymavlink codec (encode -> bytes -> decode)."""

import numpy as np
import pytest

from ddpi_mav import frames
from ddpi_mav.link.codec import MavlinkCodec
from ddpi_mav.offboard.commander import Commander, MavlinkCommander, encode_setpoint
from ddpi_mav.samples import SetpointSample


def round_trip(setpoint):
    sender, receiver = MavlinkCodec(), MavlinkCodec(src_system=1, src_component=1)
    data = sender.encode(encode_setpoint(sender.mav, setpoint, target_system=1))
    (msg,) = receiver.feed(data)
    return msg


def test_attitude_setpoint_is_set_attitude_target_ignoring_rates():
    q = frames.quat_from_euler(0.1, -0.2, 0.3)
    msg = round_trip(SetpointSample(12.345, 0, "attitude", tuple(q), 0.61))
    assert msg.get_type() == "SET_ATTITUDE_TARGET"
    assert msg.type_mask == 7 and msg.target_system == 1 and msg.target_component == 1
    np.testing.assert_allclose(msg.q, q, atol=1e-7)
    assert msg.thrust == pytest.approx(0.61) and msg.time_boot_ms == 12345


def test_actuator_setpoint_is_group_0_torques_then_thrust():
    msg = round_trip(SetpointSample(2.0, 0, "actuator", None, 0.48, (0.1, -0.2, 0.05)))
    assert msg.get_type() == "SET_ACTUATOR_CONTROL_TARGET"
    assert msg.group_mlx == 0 and msg.time_usec == 2_000_000
    np.testing.assert_allclose(msg.controls, [0.1, -0.2, 0.05, 0.48, 0, 0, 0, 0], atol=1e-7)


def test_mavlink_commander_satisfies_the_protocol():
    assert isinstance(MavlinkCommander(vehicle=None), Commander)


def test_position_setpoint_is_local_ned_position_velocity_acceleration_and_yaw():
    sp = SetpointSample(3.5, 0, "position", None, float("nan"), None, (1.0, -2.0, -2.5), (0.5, 0.25, -0.8),
                        (-0.1, 0.2, 0.0), 0.7)
    msg = round_trip(sp)
    assert msg.get_type() == "SET_POSITION_TARGET_LOCAL_NED" and msg.coordinate_frame == 1  # MAV_FRAME_LOCAL_NED
    assert msg.type_mask == 1 << 11 and msg.time_boot_ms == 3500  # only the yaw rate ignored
    np.testing.assert_allclose([msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz, msg.afx, msg.afy, msg.afz, msg.yaw],
                               [1.0, -2.0, -2.5, 0.5, 0.25, -0.8, -0.1, 0.2, 0.0, 0.7], atol=1e-6)


def test_position_setpoint_flags_what_it_does_not_carry():
    pv = round_trip(SetpointSample(1.0, 0, "position", None, float("nan"), None, (1.0, 2.0, -3.0), (0.0, 0.0, 0.0),
                                   None, 0.0))
    assert pv.type_mask == (0b111 << 6) | (1 << 11)  # acceleration and yaw rate ignored
    assert all(np.isnan([pv.afx, pv.afy, pv.afz]))
    idle = round_trip(SetpointSample(0.0, 0, "position", None, float("nan"), v_ned_m_s=(0.0, 0.0, 0.0)))
    assert idle.type_mask == 0b111 | (0b111 << 6) | (1 << 10) | (1 << 11)  # velocity only


def test_unknown_setpoint_kind_is_refused():
    with pytest.raises(ValueError, match="kind"):
        SetpointSample(0.0, 0, "velocity", None, 0.0)
