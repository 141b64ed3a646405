"""MAVSDK 4.x's action plugin (the real ctypes library) against the stub (issue 13 point 20): goto_location
(DO_REPOSITION), set_current_speed (DO_CHANGE_SPEED), the RTL_RETURN_ALT parameter, do_orbit, and a return that
climbs to the set altitude, stops at home without overshooting and lands there, as PX4 v1.14 does."""

from __future__ import annotations

import asyncio
import math
import socket

import pytest

pytest.importorskip("mavsdk.asyncio")
from mavsdk.asyncio import ComponentType, Configuration, Mavsdk  # noqa: E402
from mavsdk.asyncio.plugins.action import ActionAsync, OrbitYawBehavior  # noqa: E402

from sitl_stub.server import StubConfig, StubServer  # noqa: E402

pytestmark = pytest.mark.timeout(300)  # a hang bound: the limits below are in vehicle time
SPEED = 5.0
HOME = (47.397742, 8.545594, 488.0)
EARTH_RADIUS_M = 6371000.0  # a few cm of difference from the stub's radius over 15 m do not matter here
LEG_EAST_M = 15.0


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


async def _until(stub: StubServer, pred, timeout_s: float, every=None) -> None:
    """Poll the stub's true state until ``pred(truth)``, within ``timeout_s`` of wall time at SPEED, counted in the
    stub's vehicle time (a busy machine runs it slower than SPEED); ``every(truth)`` sees each sample."""
    t_limit = stub.truth().t_boot_s + timeout_s * SPEED
    while True:
        tr = stub.truth()
        if every is not None:
            every(tr)
        if pred(tr):
            return
        assert tr.t_boot_s < t_limit, f"timed out in {tr.mode} at {tr.p_ned_m}"
        await asyncio.sleep(0.01)


async def _scenario(port: int, stub: StubServer) -> dict:
    out: dict = {}
    async with Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION)) as mavsdk:
        await mavsdk.add_any_connection(f"udpin://127.0.0.1:{port}")
        system = await mavsdk.first_autopilot(10.0)
        action = ActionAsync(system)
        await action.set_return_to_launch_altitude(6.0)
        out["rtl_alt_m"] = await action.get_return_to_launch_altitude()
        await action.arm()
        await action.takeoff()
        await _until(stub, lambda t: t.mode == "HOLD" and abs(t.p_ned_m[2] + 2.5) < 0.1, 10.0)
        await action.set_current_speed(3.0)
        east_deg = math.degrees(LEG_EAST_M / (EARTH_RADIUS_M * math.cos(math.radians(HOME[0]))))
        speeds: list[float] = []
        await action.goto_location(HOME[0], HOME[1] + east_deg, HOME[2] + 2.5, 90.0)
        await _until(stub, lambda t: abs(t.p_ned_m[1] - LEG_EAST_M) < 0.2 and math.hypot(*t.v_ned_m_s[:2]) < 0.05,
                     15.0, every=lambda t: speeds.append(math.hypot(*t.v_ned_m_s[:2])))
        tr = stub.truth()
        out["goto"] = (tr.mode, tr.p_ned_m, max(speeds), tr.q_wxyz)
        orbit_east_deg = math.degrees((LEG_EAST_M - 5.0) / (EARTH_RADIUS_M * math.cos(math.radians(HOME[0]))))
        await action.do_orbit(5.0, 2.0, OrbitYawBehavior.HOLD_FRONT_TO_CIRCLE_CENTER, HOME[0],
                              HOME[1] + orbit_east_deg, HOME[2] + 3.0)  # through where it is, 0.5 m higher
        circle: list = []
        t_start = stub.sim_time_s
        await _until(stub, lambda t: t.t_boot_s > t_start + 6.0, 15.0, every=circle.append)
        out["orbit"] = [t for t in circle if t.t_boot_s >= t_start + 3.0]  # settled on the circle
        await action.goto_location(HOME[0], HOME[1] + east_deg, HOME[2] + 2.5, 90.0)
        await _until(stub, lambda t: abs(t.p_ned_m[1] - LEG_EAST_M) < 0.2 and math.hypot(*t.v_ned_m_s[:2]) < 0.05
                     and abs(t.p_ned_m[0]) < 0.2, 15.0)
        track: list = []
        await action.return_to_launch()
        await _until(stub, lambda t: not t.armed, 30.0, every=lambda t: track.append(t))
        out["rtl_track"] = track
    return out


def test_goto_speed_return_altitude_and_a_return_that_stops_at_home():
    port = _free_udp_port()
    stub = StubServer(StubConfig(bind=("127.0.0.1", 0), gcs=("127.0.0.1", port), speed=SPEED)).start()
    try:
        out = asyncio.run(asyncio.wait_for(_scenario(port, stub), 240.0))  # a hang bound
    finally:
        stub.stop()
    assert out["rtl_alt_m"] == pytest.approx(6.0)  # RTL_RETURN_ALT set and read back over the PARAM protocol
    mode, p, vmax, q = out["goto"]
    assert mode == "HOLD" and p[0] == pytest.approx(0.0, abs=0.2) and p[2] == pytest.approx(-2.5, abs=0.1)
    assert vmax <= 3.0 * 1.1  # DO_CHANGE_SPEED's 3 m/s, not the 12 m/s velocity limit
    yaw = math.degrees(math.atan2(2 * (q[0] * q[3] + q[1] * q[2]), 1 - 2 * (q[2] ** 2 + q[3] ** 2)))
    assert yaw == pytest.approx(90.0, abs=2.0)
    circle = out["orbit"]
    radii = [math.hypot(t.p_ned_m[0], t.p_ned_m[1] - (LEG_EAST_M - 5.0)) for t in circle]
    speeds = [math.hypot(*t.v_ned_m_s[:2]) for t in circle]
    print(f"\norbit radius {min(radii):.2f}..{max(radii):.2f} m, speed {min(speeds):.2f}..{max(speeds):.2f} m/s")
    assert min(radii) > 4.6 and max(radii) < 5.4 and min(speeds) > 1.8 and max(speeds) < 2.2  # DO_ORBIT 5 m, 2 m/s (D on the velocity biases it out)
    assert all(abs(t.p_ned_m[2] + 3.0) < 0.1 for t in circle) and circle[-1].mode == "ORBIT"
    for t in circle[::20]:  # front to the centre
        q = t.q_wxyz
        yaw = math.atan2(2 * (q[0] * q[3] + q[1] * q[2]), 1 - 2 * (q[2] ** 2 + q[3] ** 2))
        to_center = math.atan2(LEG_EAST_M - 5.0 - t.p_ned_m[1], -t.p_ned_m[0])
        assert abs(math.remainder(yaw - to_center, 2 * math.pi)) < math.radians(5.0)
    track = out["rtl_track"]
    top = min(t.p_ned_m[2] for t in track)
    assert top == pytest.approx(-6.0, abs=0.2)  # climbed to RTL_RETURN_ALT first (leg > RTL_MIN_DIST)
    overshoot = -min(t.p_ned_m[1] for t in track)  # came from the east: west of home is overshoot
    end = track[-1].p_ned_m
    print(f"\nRTL over a {LEG_EAST_M:.0f} m leg: overshoot {overshoot:.3f} m, landed {math.hypot(*end[:2]):.3f} m "
          f"from home, top {-top:.2f} m")
    assert overshoot < 0.2 and math.hypot(end[0], end[1]) < 0.2 and track[-1].landed
