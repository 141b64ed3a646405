"""MAVSDK set-point conversions, and the MAVSDK 4.1 behaviour the commander works around.

Runs the real MAVSDK library on a ``raw://`` connection (bytes in and out, no sockets): an
autopilot heartbeat goes in, MAVSDK's frames come out and are decoded with our codec.
"""

import asyncio
import json
import math

import numpy as np

from ddpi_mav import frames
from ddpi_mav.link.codec import MavlinkCodec
from ddpi_mav.offboard.commander import Commander
from ddpi_mav.offboard.mavsdk_commander import (
    MavsdkCommander, actuator_control_of, actuator_message_of, attitude_of,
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


def test_mavsdk_41_set_actuator_control_alone_does_not_stream_at_the_call_rate():
    """Why the commander also sends through MavlinkDirect: 100 calls in 1 s give a handful of frames."""
    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
    from mavsdk.asyncio.plugins.offboard import OffboardAsync

    async def scenario():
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
            for k in range(100):
                sp = SetpointSample(0.0, 0, "actuator", None, 0.5, (0.0, 0.0, k * 1e-3))
                await offboard.set_actuator_control(actuator_control_of(sp))
                await asyncio.sleep(0.01)
            await asyncio.sleep(0.05)
        finally:
            mavsdk.destroy()
        return [m for d in out for m in decoder.feed(d) if m.get_type() == "SET_ACTUATOR_CONTROL_TARGET"]

    sent = asyncio.run(scenario())
    assert 1 <= len(sent) <= 30  # MAVSDK's 20 Hz repeat at most, not one per call
