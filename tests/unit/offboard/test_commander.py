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
