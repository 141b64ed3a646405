"""SET_POSITION_TARGET_LOCAL_NED frames and yaw as PX4 v1.14 handles them (issue 13 points 18, 19), through the
sans-I/O engine with pymavlink-framed set-points, against the true plant state."""

from __future__ import annotations

import math

import pytest

from sitl_stub import quat
from sitl_stub.engine import Engine
from tests.unit.sitl_stub.test_stub_engine import READY_AT_BOOT, Peer, of

POS_ONLY = 0b110111111000  # x, y, z used
VEL_YAWRATE = 0b010111000111  # vx, vy, vz and yaw rate used (MAVSDK set_velocity_body / set_velocity_ned + rate)
STEPS_PER_S = 500


def _target(peer: Peer, frame: int, mask: int, p=(0.0, 0.0, 0.0), v=(0.0, 0.0, 0.0), yaw=0.0, yaw_rate=0.0):
    peer.send(peer.mav.set_position_target_local_ned_encode(0, 1, 1, frame, mask, *p, *v, 0, 0, 0, yaw, yaw_rate))


def _texts(msgs) -> list[str]:
    """Status texts, chunks joined per id in chunk_seq order."""
    by_id: dict[int, list] = {}
    for m in of(msgs, "STATUSTEXT"):
        by_id.setdefault(m.id, []).append(m)
    return ["".join(c.text for c in sorted(chunks, key=lambda c: c.chunk_seq)) for chunks in by_id.values()]


def _fly(peer: Peer, seconds: float, send=None, hz: float = 10.0) -> list:
    """Step the engine for ``seconds`` of vehicle time, calling ``send()`` at ``hz``; returns the output."""
    out = []
    every = int(STEPS_PER_S / hz)
    for k in range(int(seconds * STEPS_PER_S)):
        if send is not None and k % every == 0:
            send()
        peer.e.step()
        if k % every == 0:
            out.extend(peer.out())
    return out + peer.out()


@pytest.fixture
def hovering():
    """Armed and holding 2.5 m above home (HOLD)."""
    e = Engine(READY_AT_BOOT)
    peer = Peer(e)
    peer.cmd(400, 1)
    peer.cmd(22)
    _fly(peer, 4.0)
    assert e.autopilot.mode.name == "HOLD" and e.plant.x[2] == pytest.approx(-2.5, abs=0.1)
    peer.out()
    return e, peer


def _yaw_deg(e: Engine) -> float:
    return math.degrees(quat.yaw_of(e.plant.x[6:10]))


def test_body_ned_positions_are_ignored_so_a_position_only_setpoint_is_invalid_and_no_proof_of_life(hovering):
    e, peer = hovering
    start = tuple(e.plant.x[0:3])
    body_pos = lambda: _target(peer, 8, POS_ONLY, p=(1.0, 0.5, -1.0))  # noqa: E731 - the issue's stream
    out = _fly(peer, 1.0, body_pos)
    texts = _texts(out)
    assert "SET_POSITION_TARGET_LOCAL_NED invalid" in texts and e.stats.setpoints == 0
    peer.cmd(176, 1, 6, 0)
    assert of(peer.out(), "COMMAND_ACK")[0].result == 1  # no offboard signal
    _fly(peer, 5.0, body_pos)
    assert e.autopilot.mode.name == "HOLD" and tuple(e.plant.x[0:3]) == pytest.approx(start, abs=0.05)


@pytest.mark.parametrize("frame", [7, 9, 3])
def test_offset_frames_are_unsupported_as_in_px4_1_14(frame):
    e = Engine(READY_AT_BOOT)
    peer = Peer(e)
    _target(peer, frame, VEL_YAWRATE, v=(1.0, 0.0, 0.0))
    texts = _texts(peer.out())
    assert texts == [f"SET_POSITION_TARGET_LOCAL_NED coordinate frame {frame} unsupported"]
    assert e.stats.setpoints == 0


def test_body_velocity_at_yaw_90_flies_east_and_keeps_the_heading(hovering):
    e, peer = hovering
    face_east = lambda: _target(peer, 1, 0b100111111000, p=(0.0, 0.0, -2.5), yaw=math.pi / 2)  # noqa: E731
    _fly(peer, 0.3, face_east)
    peer.cmd(176, 1, 6, 0)
    _fly(peer, 3.0, face_east)
    assert _yaw_deg(e) == pytest.approx(90.0, abs=1.0)
    p0 = tuple(e.plant.x[0:3])
    _fly(peer, 4.0, lambda: _target(peer, 8, VEL_YAWRATE, v=(1.0, 0.0, 0.0)))  # forward 1 m/s, yaw ignored
    v = e.plant.x[3:6]
    assert v[1] == pytest.approx(1.0, abs=0.15) and abs(v[0]) < 0.05  # east, not north (PID overshoot ~10 %)
    assert e.plant.x[1] - p0[1] > 3.0 and abs(e.plant.x[0] - p0[0]) < 0.2
    assert _yaw_deg(e) == pytest.approx(90.0, abs=1.0)  # the heading it had, not the one on entering OFFBOARD


def test_a_yaw_rate_with_yaw_ignored_turns_at_that_rate(hovering):
    e, peer = hovering
    turn = lambda: _target(peer, 1, VEL_YAWRATE, yaw_rate=math.radians(30.0))  # noqa: E731
    _fly(peer, 0.3, turn)
    peer.cmd(176, 1, 6, 0)
    _fly(peer, 0.5, turn)  # spin-up
    y0 = _yaw_deg(e)
    _fly(peer, 2.0, turn)
    assert (_yaw_deg(e) - y0) % 360.0 == pytest.approx(60.0, abs=3.0)
    y1 = _yaw_deg(e)
    _fly(peer, 2.0, lambda: _target(peer, 1, VEL_YAWRATE))  # rate 0, yaw ignored: holds where it is now
    assert _yaw_deg(e) == pytest.approx(y1, abs=5.0)


def _global(peer: Peer, frame: int, mask: int, alt: float):
    lat, lon = 473977420 + 90, 85455940 + 133  # about 1 m north, 1 m east of home
    peer.send(peer.mav.set_position_target_global_int_encode(0, 1, 1, frame, mask, lat, lon, alt, 0, 0, 0, 0, 0, 0,
                                                             0.0, 0.0))


def test_global_int_takes_px4s_int_frames_only_and_a_partial_position_is_no_position():
    e = Engine(READY_AT_BOOT)
    peer = Peer(e)
    for frame in (0, 3, 10):  # GLOBAL, GLOBAL_RELATIVE_ALT, GLOBAL_TERRAIN_ALT: the non-INT frames are refused
        _global(peer, frame, POS_ONLY, 2.0)
    assert _texts(peer.out()) == [f"SET_POSITION_TARGET_GLOBAL_INT invalid coordinate frame {f}" for f in (0, 3, 10)]
    assert e.stats.setpoints == 0
    _global(peer, 6, POS_ONLY, 2.0)  # relative to home
    _global(peer, 5, POS_ONLY, 490.0)  # AMSL: home 488 m
    _global(peer, 11, POS_ONLY, 2.0)  # above terrain (flat: the home altitude)
    _global(peer, 6, POS_ONLY | 4, 2.0)  # z ignored: PX4 drops the whole position, nothing is left
    assert e.stats.setpoints == 3 and not of(peer.out(), "STATUSTEXT")
    tp = e.autopilot._latest.p_ned_m
    assert tp == pytest.approx((1.0, 1.0, -2.0), abs=0.02)
