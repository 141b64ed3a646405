"""One offboard scenario flown through every commander (our MAVLink link, MAVSDK 4.x) against the stub.

Scenario: stream set-points before OFFBOARD, arm, start OFFBOARD, climb 1 m, hover 1 s, stop (HOLD).
The stub's echoes (ATTITUDE_TARGET / ACTUATOR_CONTROL_TARGET: one per applied set-point) prove the
set-points took effect in OFFBOARD; a fresh peer then sees the vehicle in HOLD. MAVSDK flies it with
``set_attitude`` and ``set_actuator_control`` (+ MavlinkDirect, see mavsdk_commander.py).
"""

from __future__ import annotations

import asyncio

import numpy as np
import pytest

from ddpi_mav.flightlog import read_flight_log
from ddpi_mav.offboard.flight import fly
from ddpi_mav.offboard.plan import StreamConfig
from ddpi_mav.offboard.safety import StopReason
from ddpi_mav.quad.behaviour import BehaviourPolicy, PositionPD
from ddpi_mav.quad.reference import Hover
from test_fly_support import StubProcess, free_udp_port, observe_vehicle

POLICY = BehaviourPolicy(PositionPD(feedforward=True), hover_thrust=0.5)  # tracks the climb closely
ECHO = {"autopilot": "/vehicle/attitude_target", "torque": "/vehicle/actuator_control_target"}


@pytest.mark.timeout(300)
@pytest.mark.parametrize("inner", ["autopilot", "torque"])
@pytest.mark.parametrize("commander", ["mavlink", "mavsdk"])
def test_commander_conformance(commander, inner, tmp_path):
    port, out = free_udp_port(), tmp_path / "flight.mcap"
    with StubProcess(port, lockstep=True) as stub:
        result = asyncio.run(asyncio.wait_for(fly(
            f"udpin://127.0.0.1:{port}", POLICY, Hover(origin_ned_m=(0.0, 0.0, -1.0)),
            1.0, str(out), config=StreamConfig(inner=inner), commander=commander, heartbeat_timeout_s=5.0), 240))  # a hang bound (lockstep)
        after = asyncio.run(observe_vehicle(stub.port, seconds=0.5, lockstep=True))

    assert result.stop_reason is StopReason.DURATION_ELAPSED, result.detail
    assert result.engaged and result.tracking_s == pytest.approx(1.0, abs=0.05)
    assert result.rms_error_m() < 0.05
    log = read_flight_log(out)
    assert log.metadata["ddpi"]["commander"] == commander
    events = list(log.topic("/ddpi/event")["event"])
    assert events == ["start", "engage", "armed", "offboard", "climb", "track", "stop"]
    sp = log.topic("/ddpi/setpoint")
    t_engage = log.topic("/ddpi/event")["t_boot_s"][1]
    assert sp["t_boot_s"][0] <= t_engage - 1.0  # >= 1 s of set-points before arming and OFFBOARD
    echo = log.topic(ECHO[inner])
    t_offboard = log.topic("/ddpi/event")["t_boot_s"][3]
    applied = echo["t_boot_s"][echo["t_boot_s"] >= t_offboard]
    assert len(applied) >= 0.9 * 100 * (sp["t_boot_s"][-1] - t_offboard)  # one echo per applied set-point
    if inner == "torque":  # the echo carries our torques and thrust exactly (float32)
        last = echo["controls"][-1][:4]
        assert np.any(np.all(np.abs(np.column_stack([sp["torque"], sp["thrust"]]) - last) < 1e-6, axis=1))
    assert after["modes"] == {"HOLD"} and after["armed"]
    assert abs(after["samples"][-1, 3] - (-1.0)) < 0.1  # holding 1 m up
