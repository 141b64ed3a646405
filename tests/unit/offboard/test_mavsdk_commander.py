"""MAVSDK set-point conversions, and the MAVSDK 4.1 behaviour the commander works around.

Runs the real MAVSDK library on a ``raw://`` connection (bytes in and out, no sockets): an
autopilot heartbeat goes in, MAVSDK's frames come out and are decoded with our codec.
"""

import asyncio
import json
import math
import time

import numpy as np
import pytest

from ddpi_mav import frames
from ddpi_mav.link.codec import MavlinkCodec
from ddpi_mav.offboard.commander import Commander
from ddpi_mav.offboard.mavsdk_commander import (
    MavsdkCommander, actuator_control_of, actuator_message_of, attitude_of, position_call,
)
from ddpi_mav.samples import SetpointSample


def test_attitude_of_gives_mavsdk_the_same_quaternion_in_degrees():
    q = frames.quat_from_euler(0.2, -0.1, 0.7)
    att = attitude_of(SetpointSample(1.0, 0, "attitude", tuple(q), 0.55))
    back = frames.quat_from_euler(*(math.radians(a) for a in (att.roll_deg, att.pitch_deg, att.yaw_deg)))
    np.testing.assert_allclose(back, q, atol=1e-12)
    assert att.thrust_value == 0.55


def test_actuator_conversions_carry_group_0_torques_then_thrust():
    sp = SetpointSample(2.5, 0, "actuator", None, 0.4, (0.1, -0.2, 0.3))
    assert actuator_control_of(sp).groups[0].controls == [0.1, -0.2, 0.3, 0.4, 0, 0, 0, 0]
    msg = actuator_message_of(sp, target_system=1)
    fields = json.loads(msg.fields_json)
    assert msg.message_name == "SET_ACTUATOR_CONTROL_TARGET" and fields["time_usec"] == 2_500_000
    assert fields["controls"][:4] == [0.1, -0.2, 0.3, 0.4] and fields["target_component"] == 1


def test_mavsdk_commander_satisfies_the_protocol():
    assert isinstance(MavsdkCommander(vehicle=None), Commander)


async def _offboard_frames(calls, name: str, interval_s: float = 0.01, spans: list | None = None) -> list:
    """Run ``calls(offboard, k)`` for each k on a real MAVSDK (raw://) seeing one autopilot heartbeat; the
    frames of message ``name`` it emitted, decoded. ``spans`` gets the wall seconds from the first call to the end."""
    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
    from mavsdk.asyncio.plugins.offboard import OffboardAsync

    loop = asyncio.get_running_loop()
    autopilot, decoder = MavlinkCodec(1, 1), MavlinkCodec()
    out: list[bytes] = []
    mavsdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    try:
        await mavsdk.add_any_connection("raw://")
        mavsdk._mavsdk.subscribe_raw_bytes_to_be_sent(lambda d: loop.call_soon_threadsafe(out.append, d))
        heartbeat = autopilot.encode(autopilot.mav.heartbeat_encode(2, 12, 1, 0, 3))
        mavsdk._mavsdk.pass_received_raw_bytes(heartbeat)
        system = await mavsdk.first_autopilot(timeout_s=3.0)
        assert system is not None
        offboard = OffboardAsync(system)
        t0 = time.monotonic()
        for call in calls:
            await call(offboard)
            await asyncio.sleep(interval_s)
        await asyncio.sleep(0.05)
        if spans is not None:
            spans.append(time.monotonic() - t0)
    finally:
        mavsdk.destroy()
    return [m for d in out for m in decoder.feed(d) if m.get_type() == name]


def test_mavsdk_41_set_actuator_control_alone_does_not_stream_at_the_call_rate():
    """Why the commander also sends through MavlinkDirect: 100 calls in 1 s give a handful of frames."""
    def call(k):
        sp = SetpointSample(0.0, 0, "actuator", None, 0.5, (0.0, 0.0, k * 1e-3))
        return lambda offboard: offboard.set_actuator_control(actuator_control_of(sp))

    spans: list[float] = []
    sent = asyncio.run(_offboard_frames([call(k) for k in range(100)], "SET_ACTUATOR_CONTROL_TARGET", spans=spans))
    # MAVSDK's 20 Hz repeat at most (over the calls' wall time: 1 s idle, longer when busy), not one per call
    assert 1 <= len(sent) <= 20 * spans[0] * 1.5 + 2, (len(sent), spans)


def test_mavsdk_position_setpoints_go_out_at_once_in_local_ned_with_the_right_mask():
    """pva -> set_position_velocity_acceleration_ned, pv -> set_position_velocity_ned: one frame per call."""
    def sample(k, accel):
        return SetpointSample(0.0, 0, "position", None, math.nan, None, (1.0 + k, -2.0, -2.5), (0.5, 0.25, -0.8),
                              (-0.1, 0.2, 0.05) if accel else None, 0.7)

    for accel in (True, False):
        calls = [lambda offboard, k=k: position_call(offboard, sample(k, accel)) for k in range(20)]
        sent = asyncio.run(_offboard_frames(calls, "SET_POSITION_TARGET_LOCAL_NED"))
        xs = sorted({round(m.x) for m in sent})
        assert xs == list(range(1, 21)), xs  # every call went out (repeats of the last one aside)
        m = sent[0]
        assert m.coordinate_frame == 1 and not m.type_mask & 0b111111  # LOCAL_NED, position and velocity used
        assert bool(m.type_mask & (0b111 << 6)) is not accel  # acceleration used only with pva
        assert not m.type_mask & (1 << 10) and m.yaw == pytest.approx(0.7, abs=1e-6)
        np.testing.assert_allclose([m.vx, m.vy, m.vz], [0.5, 0.25, -0.8], atol=1e-6)
        if accel:
            np.testing.assert_allclose([m.afx, m.afy, m.afz], [-0.1, 0.2, 0.05], atol=1e-6)
