"""Offboard behaviour over the wire: loss failsafe, set-point echoes with exact effect times (speed x5)."""

from __future__ import annotations

import time

import numpy as np
import pytest

from tests.integration.test_stub_rawclient import HOVER, OFFBOARD, connected

pytestmark = pytest.mark.timeout(180)
SPEED = 5.0


def _wait_sim(stub, t_s, timeout=60.0):  # a bound for a stuck clock: a busy machine runs the stub slower than x5
    deadline = time.monotonic() + timeout
    while stub.sim_time_s < t_s:
        assert time.monotonic() < deadline, f"vehicle time stuck at {stub.sim_time_s}"
        time.sleep(0.005)


@pytest.fixture
def hovering():
    """Armed, taken off and settled in HOLD at 2.5 m."""
    with connected(speed=SPEED) as (client, stub):
        client.heartbeat()
        assert client.command(400, 1).result == 0
        assert client.command(22).result == 0
        _wait_sim(stub, stub.sim_time_s + 7.0)
        assert stub.truth().mode == "HOLD" and abs(stub.truth().p_ned_m[2] + 2.5) < 0.1
        yield client, stub


def test_setpoint_loss_leaves_offboard_within_1_5_s_and_holds_altitude(hovering):
    client, stub = hovering
    client.set_interval(83, 1000.0)  # one echo per applied set-point
    client.set_interval(32, 50.0)
    client.start_stream(lambda: client.attitude_setpoint(HOVER), 0.005)
    _wait_sim(stub, stub.sim_time_s + 0.5)
    assert client.command(176, 1 | 128, 6, 0).result == 0
    _wait_sim(stub, stub.sim_time_s + 2.0)
    assert stub.truth().mode == "OFFBOARD", "failsafe while streaming: the client thread was starved"
    client.stop_stream()
    mark = client.mark()
    hb = client.wait("HEARTBEAT", lambda m: m.custom_mode != OFFBOARD, after=mark, timeout=3.0)
    before = client.since(0)[:client.index_of(hb)]
    t_last_sp = max(m.time_boot_ms for m in before if m.get_type() == "ATTITUDE_TARGET") / 1000  # echoes only
    t_switch = max(m.time_boot_ms for m in before if m.get_type() == "ATTITUDE") / 1000
    assert 0.9 < t_switch - t_last_sp <= 1.5, (t_last_sp, t_switch)  # COM_OF_LOSS_T = 1.0 s of vehicle time
    assert hb.custom_mode == (4 << 16 | 3 << 24) and hb.base_mode & 128  # Hold, still armed
    _wait_sim(stub, t_switch + 5.2)
    after = [m for m in client.since(mark, "LOCAL_POSITION_NED") if t_switch <= m.time_boot_ms / 1000 <= t_switch + 5]
    z = np.array([m.z for m in after])
    print(f"\nleft OFFBOARD {t_switch - t_last_sp:.3f} s after the last set-point took effect; "
          f"altitude within {np.max(np.abs(z - z[0])) * 100:.1f} cm over the next 5 s")
    assert len(z) > 200 and np.max(np.abs(z - z[0])) < 0.5, np.max(np.abs(z - z[0]))
    assert not stub.truth().landed


def test_attitude_echo_per_setpoint_carries_its_effect_time(hovering):
    client, stub = hovering
    client.set_interval(83, 1000.0)
    sent = []

    def send():
        thrust = round(0.45 + 0.001 * (len(sent) % 100), 4)  # tag each set-point by its thrust
        sent.append(thrust)
        client.attitude_setpoint(thrust)

    client.start_stream(send, 0.005)
    _wait_sim(stub, stub.sim_time_s + 0.5)
    start = client.command(176, 1 | 128, 6, 0)
    assert start.result == 0
    n_start = len(sent)
    _wait_sim(stub, stub.sim_time_s + 1.0)
    client.stop_stream()
    n_sent = len(sent) - n_start
    end = client.command(176, 1 | 128, 4, 3)
    assert end.result == 0
    window = client.since(0)[client.index_of(start):client.index_of(end)]
    echoes = [m for m in window if m.get_type() == "ATTITUDE_TARGET"]  # in OFFBOARD: echoes only
    times = [m.time_boot_ms for m in echoes]
    # about 40 set-points in 1 s of vehicle time on an idle machine; a loaded one sends fewer (21 echoes seen at
    # load 7), and set-points arriving within one 2 ms physics step share an echo
    assert n_sent >= 5 and len(echoes) >= min(25, n_sent // 2)
    assert all(t % 2 == 0 for t in times) and times == sorted(times) and len(set(times)) == len(times)
    assert {round(m.thrust, 4) for m in echoes} <= set(sent)
    assert all(list(m.q) == [1.0, 0.0, 0.0, 0.0] and m.type_mask == 7 for m in echoes)
    assert stub.stats()["echoes"] >= len(echoes)


def test_actuator_echo_is_clamped_and_stamped_in_microseconds(hovering):
    client, stub = hovering
    client.set_interval(140, 1000.0)
    client.start_stream(lambda: client.actuator_setpoint(2.0, -3.0, 0.0, 0.52), 0.01)
    _wait_sim(stub, stub.sim_time_s + 0.3)
    start = client.command(176, 1 | 128, 6, 0)
    assert start.result == 0
    echo = client.wait("ACTUATOR_CONTROL_TARGET", after=client.index_of(start), timeout=2.0)
    client.stop_stream()
    client.command(176, 1 | 128, 4, 3)
    assert echo.time_usec % 2000 == 0 and echo.group_mlx == 0
    assert list(echo.controls[:4]) == pytest.approx([1.0, -1.0, 0.0, 0.52], abs=1e-6)
