"""Physics over the wire against closed form (issue 3), in lockstep: each set-point advances 10 ms and the
LOCAL_POSITION_NED / ATTITUDE stamped at the new time come back, so every sample's time is exact.

Plant defaults: m = 2 kg, max thrust 39.2 N, J_z = 10.2e-3 kg m^2, max yaw torque 0.1 N m, g = 9.80665.
"""

from __future__ import annotations

import numpy as np
import pytest

from tests.integration.test_stub_rawclient import RawClient, connected

pytestmark = pytest.mark.timeout(90)
G, M, T_MAX, JZ, TAU_Z_MAX = 9.80665, 2.0, 39.2, 10.2e-3, 0.1
STEP_S = 0.01


class Lockstep:
    """Drives a lockstep stub: one set-point per 10 ms, collecting the telemetry of each interval."""

    def __init__(self, client: RawClient):
        self.c = client
        self.t_ms = None

    def run(self, seconds: float, send) -> dict[str, np.ndarray]:
        rows = []
        for _ in range(int(round(seconds / STEP_S))):
            mark = self.c.mark()
            send()
            lpn = self.c.wait("LOCAL_POSITION_NED", lambda m: self.t_ms is None or m.time_boot_ms > self.t_ms,
                              after=mark, timeout=5)
            att = self.c.wait("ATTITUDE", lambda m: m.time_boot_ms == lpn.time_boot_ms, after=mark, timeout=5)
            if self.t_ms is not None:
                assert lpn.time_boot_ms == self.t_ms + 10  # exactly one lockstep interval per set-point
            self.t_ms = lpn.time_boot_ms
            rows.append((lpn.time_boot_ms / 1000, lpn.z, lpn.vz, att.roll, att.pitch, att.yaw, att.yawspeed))
        a = np.array(rows)
        return dict(zip(("t", "z", "vz", "roll", "pitch", "yaw", "yawspeed"), a.T))


@pytest.fixture(scope="module")
def flight():
    with connected(lockstep=True) as (client, stub):
        client.heartbeat()
        for msg_id in (30, 32):
            client.set_interval(msg_id, 100.0)
        drive = Lockstep(client)
        hover = client.param("MPC_THR_HOVER")
        idle = lambda: client.attitude_setpoint(hover)  # noqa: E731  proof of life; not applied outside OFFBOARD
        assert client.command(400, 1).result == 0
        assert client.command(22).result == 0  # NAV_TAKEOFF to MIS_TAKEOFF_ALT, then HOLD
        settle = drive.run(9.0, idle)
        yield client, stub, drive, hover, settle


def _slope(t, y):
    return np.polyfit(t, y, 1)[0]


def test_takeoff_reaches_hold_at_takeoff_altitude(flight):
    client, stub, _drive, hover, settle = flight
    assert stub.truth().mode == "HOLD"
    assert abs(settle["z"][-1] + 2.5) < 0.05 and abs(settle["vz"][-1]) < 0.01
    assert hover == pytest.approx(M * G / T_MAX, rel=1e-6)  # MPC_THR_HOVER is the true hover thrust


def test_hover_thrust_holds_altitude_then_thrust_and_free_fall_match_closed_form(flight):
    client, stub, drive, hover, _ = flight
    drive.run(STEP_S, lambda: client.attitude_setpoint(hover))  # latest set-point: level, hover thrust
    assert client.command(176, 1 | 128, 6, 0).result == 0
    held = drive.run(10.0, lambda: client.attitude_setpoint(hover))
    print(f"\nhover at MPC_THR_HOVER={hover:.7f}: altitude range {np.ptp(held['z']) * 100:.2f} cm over 10 s")
    assert np.ptp(held["z"]) < 0.05, np.ptp(held["z"])  # within 5 cm over 10 s

    thrust = 0.6
    climb = drive.run(1.0, lambda: client.attitude_setpoint(thrust))
    a_d = _slope(climb["t"][5:], climb["vz"][5:])
    expected = G - thrust * T_MAX / M  # NED: (m g - T) / m, i.e. (T - m g) / m upwards
    print(f"thrust {thrust}: a_down {a_d:.6f} m/s^2 vs (m g - T)/m {expected:.6f} (rel {a_d / expected - 1:.1e})")
    assert a_d == pytest.approx(expected, rel=0.02), (a_d, expected)

    fall = drive.run(0.4, lambda: client.attitude_setpoint(0.0))
    g_measured = _slope(fall["t"][3:], fall["vz"][3:])
    print(f"free fall: {g_measured:.6f} m/s^2 vs g {G} (rel {g_measured / G - 1:.1e})")
    assert g_measured == pytest.approx(G, rel=0.01)
    assert client.command(176, 1 | 128, 4, 3).result == 0  # back to HOLD
    drive.run(5.0, lambda: client.attitude_setpoint(hover))
    assert stub.truth().mode == "HOLD" and not stub.truth().landed


def test_pure_yaw_torque_gives_tau_over_jz(flight):
    client, stub, drive, hover, _ = flight
    u_yaw = 0.5
    drive.run(STEP_S, lambda: client.actuator_setpoint(0.0, 0.0, u_yaw, hover))
    assert client.command(176, 1 | 128, 6, 0).result == 0
    spin = drive.run(0.3, lambda: client.actuator_setpoint(0.0, 0.0, u_yaw, hover))
    psi_dd = _slope(spin["t"][2:], spin["yawspeed"][2:])
    print(f"yaw torque: psi_dd {psi_dd:.6f} rad/s^2 vs tau_z/J_z {u_yaw * TAU_Z_MAX / JZ:.6f}")
    assert psi_dd == pytest.approx(u_yaw * TAU_Z_MAX / JZ, rel=0.02), psi_dd
    assert np.max(np.abs(spin["roll"])) < 0.01 and np.max(np.abs(spin["pitch"])) < 0.01
    assert client.command(176, 1 | 128, 4, 3).result == 0
