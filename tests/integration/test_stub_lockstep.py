"""Lockstep time: vehicle time moves only with set-points, heartbeats keep 1 Hz of wall time, and runs with
the same seed are identical down to the noisy telemetry."""

from __future__ import annotations

import time

import pytest

from sitl_stub.params import VehicleParams
from tests.integration.test_stub_physics import Lockstep
from tests.integration.test_stub_rawclient import HOVER, connected

pytestmark = pytest.mark.timeout(60)


def _flight(seed: int) -> list[tuple]:
    noisy = VehicleParams().replace(noise_pos_m=0.01, noise_att_rad=0.002)
    with connected(lockstep=True, seed=seed, params=noisy) as (client, _stub):
        client.heartbeat()
        for msg_id in (30, 32):
            client.set_interval(msg_id, 100.0)
        drive = Lockstep(client)
        assert client.command(400, 1).result == 0 and client.command(22).result == 0
        drive.run(2.0, lambda: client.attitude_setpoint(HOVER))
        rows = []
        for m in client.since(0):
            if m.get_type() == "LOCAL_POSITION_NED":
                rows.append(("LPN", m.time_boot_ms, m.x, m.z, m.vz))
            elif m.get_type() == "ATTITUDE":
                rows.append(("ATT", m.time_boot_ms, m.roll, m.pitch, m.yaw))
        return rows


def test_same_seed_same_telemetry_other_seed_other_noise():
    a, b, c = _flight(7), _flight(7), _flight(8)
    assert len(a) >= 390 and a == b
    assert [r[:2] for r in a] == [r[:2] for r in c] and a != c  # same times, different noise


def test_time_stands_still_without_setpoints_but_heartbeats_continue():
    with connected(lockstep=True, lockstep_step_s=0.02) as (client, stub):
        client.heartbeat()
        t0, mark = stub.sim_time_s, client.mark()
        time.sleep(2.2)
        assert stub.sim_time_s == t0
        # they keep coming on wall time, at most one a second (two due, one may be late on a busy machine)
        assert 1 <= len(client.since(mark, "HEARTBEAT")) <= 4
        for _ in range(10):
            client.attitude_setpoint(HOVER)
        deadline = time.monotonic() + 3
        while stub.sim_time_s < t0 + 0.2 and time.monotonic() < deadline:
            time.sleep(0.01)
        time.sleep(0.1)
        assert stub.sim_time_s == pytest.approx(t0 + 10 * 0.02)  # --lockstep-step-s per set-point
