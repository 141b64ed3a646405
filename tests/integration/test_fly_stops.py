"""Stops that come from outside: the stub killed mid-flight (LINK_LOST) and a mode change by another
client (OFFBOARD_LEFT). The stub runs as a subprocess and is killed by its pid."""

from __future__ import annotations

import asyncio
import os
import signal
import time

from pymavlink import mavutil  # an independent peer, as a ground station would be

from ddpi_mav.flightlog import read_flight_log
from ddpi_mav.offboard.flight import fly
from ddpi_mav.offboard.plan import StreamConfig
from ddpi_mav.offboard.safety import StopReason
from ddpi_mav.quad.behaviour import BehaviourPolicy
from ddpi_mav.quad.reference import Spiral
from test_fly_support import StubProcess, free_udp_port

CONFIG = StreamConfig(progress_period_wall_s=0.02)


async def fly_and_interfere(port: int, out, interfere, track_s: float = 0.5):
    """Fly the spiral; ``interfere()`` runs once the flight has tracked for ``track_s``; its wall time (ns)."""
    when: dict[str, int] = {}

    def progress(p):
        if p.phase == "track" and p.elapsed_s >= track_s and "t_ns" not in when:
            when["t_ns"] = time.time_ns()
            interfere()

    result = await asyncio.wait_for(fly(f"udpin://127.0.0.1:{port}", BehaviourPolicy(), Spiral(origin_ned_m=(0, 0, -1.0)),
                                        30.0, str(out), config=CONFIG, progress=progress, heartbeat_timeout_s=5.0), 40)
    return result, when.get("t_ns")


def test_stub_killed_mid_flight_is_link_lost_within_2_s_and_the_log_is_complete(tmp_path):
    port, out = free_udp_port(), tmp_path / "killed.mcap"
    with StubProcess(port, lockstep=True) as stub:
        result, killed_ns = asyncio.run(fly_and_interfere(port, out, lambda: os.kill(stub.pid, signal.SIGKILL)))
    assert killed_ns is not None
    assert result.stop_reason is StopReason.LINK_LOST, result.detail
    assert 0 < (result.t_stop_ns - killed_ns) / 1e9 < 2.0
    log = read_flight_log(out)
    assert not log.truncated and log.dropped_bytes == 0  # finished cleanly (summary written)
    events = log.topic("/ddpi/event")
    assert events["event"][-1] == "stop" and events["stop_reason"][-1] == "LINK_LOST"
    assert 0 < (events["t_detected_ns"][-1] - killed_ns) / 1e9 < 2.0
    assert len(log.topic("/ddpi/setpoint")) > 100


def test_mode_changed_by_another_client_is_offboard_left(tmp_path):
    port, out = free_udp_port(), tmp_path / "taken_over.mcap"
    with StubProcess(port, lockstep=True) as stub:
        gcs = mavutil.mavlink_connection(f"udpout:127.0.0.1:{stub.port}", source_system=255, source_component=190,
                                         dialect="common")

        def take_over():  # DO_SET_MODE POSCTL (custom main mode 3), as QGroundControl's mode switch does
            gcs.mav.command_long_send(1, 1, mavutil.mavlink.MAV_CMD_DO_SET_MODE, 0, 1 | 128, 3, 0, 0, 0, 0, 0)

        try:
            result, sent_ns = asyncio.run(fly_and_interfere(port, out, take_over))
            ack = gcs.recv_match(type="COMMAND_ACK", blocking=True, timeout=5)
        finally:
            gcs.close()
    assert ack is not None and ack.result == mavutil.mavlink.MAV_RESULT_ACCEPTED
    assert result.stop_reason is StopReason.OFFBOARD_LEFT, result.detail
    assert "POSCTL" in result.detail
    assert 0 < (result.t_stop_ns - sent_ns) / 1e9 < 1.5  # the next heartbeat shows it
    events = read_flight_log(out).topic("/ddpi/event")
    assert events["stop_reason"][-1] == "OFFBOARD_LEFT"
