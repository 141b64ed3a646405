"""Stops that come from outside: the stub killed mid-flight (LINK_LOST), a mode change by another
client (OFFBOARD_LEFT, or PILOT_TAKEOVER for a pilot's mode), a draining battery (LOW_BATTERY) and a
vehicle that never gets ready to arm (NOT_READY). The stub runs as a subprocess and is killed by its pid."""

from __future__ import annotations

import asyncio
import os
import signal
import subprocess
import sys
import time

import pytest
from pymavlink import mavutil  # an independent peer, as a ground station would be

from ddpi_mav.flightlog import read_flight_log
from ddpi_mav.offboard.flight import fly
from ddpi_mav.offboard.plan import StreamConfig
from ddpi_mav.offboard.safety import Geofence, StopReason
from ddpi_mav.quad.behaviour import BehaviourPolicy
from ddpi_mav.quad.reference import Spiral
from test_fly_support import ENV, ROOT, StubProcess, free_udp_port, observe_vehicle

CONFIG = StreamConfig(progress_period_wall_s=0.0)  # progress on every set-point: its times are vehicle time only
#: bounds against a hang only: a lockstep flight goes as fast as the machine closes the loop (40 s of wall time
#: were not enough to reach 0.5 s of tracking and then see the link lost, twice in 3 runs under load)
HANG_S = 240
pytestmark = pytest.mark.timeout(HANG_S + 60)


async def fly_and_interfere(port: int, out, interfere, track_s: float = 0.5):
    """Fly the spiral; ``interfere()`` runs once the flight has tracked for ``track_s``; its wall time (ns)."""
    when: dict[str, int] = {}

    def progress(p):
        if p.phase == "track" and p.elapsed_s >= track_s and "t_ns" not in when:
            when["t_ns"] = time.time_ns()
            interfere()

    result = await asyncio.wait_for(fly(f"udpin://127.0.0.1:{port}", BehaviourPolicy(), Spiral(origin_ned_m=(0, 0, -1.0)),
                                        30.0, str(out), config=CONFIG, progress=progress, heartbeat_timeout_s=5.0), HANG_S)
    return result, when.get("t_ns")


def test_stub_killed_mid_flight_is_link_lost_within_2_s_and_the_log_is_complete(tmp_path):
    port, out = free_udp_port(), tmp_path / "killed.mcap"
    with StubProcess(port, lockstep=True) as stub:
        result, killed_ns = asyncio.run(fly_and_interfere(port, out, lambda: os.kill(stub.pid, signal.SIGKILL)))
    assert killed_ns is not None
    assert result.stop_reason is StopReason.LINK_LOST, result.detail
    delay_s = (result.t_stop_ns - killed_ns) / 1e9
    print(f"\nLINK_LOST {delay_s:.2f} s after the stub was killed")
    assert delay_s > 0
    log = read_flight_log(out)
    assert not log.truncated and log.dropped_bytes == 0  # finished cleanly (summary written)
    events = log.topic("/ddpi/event")
    assert events["event"][-1] == "stop" and events["stop_reason"][-1] == "LINK_LOST"
    # declared once the last heartbeat is link_loss_s old, never sooner; the slack above it is only for a busy
    # machine's scheduling (the kill comes 0-1 s after a heartbeat, so "within 2 s of the kill" was 0.5 s of slack)
    quiet_s = (events["t_detected_ns"][-1] - log.topic("/vehicle/heartbeat").log_time_ns[-1]) / 1e9
    link_loss_s = CONFIG.watchdog.link_loss_s
    assert (events["t_detected_ns"][-1] - killed_ns) > 0 and link_loss_s - 0.01 <= quiet_s < link_loss_s + 2.0, quiet_s
    assert len(log.topic("/ddpi/setpoint")) > 100


@pytest.mark.parametrize("mode, main, sub, reason", [("POSCTL", 3, 0, StopReason.PILOT_TAKEOVER),
                                                     ("HOLD", 4, 3, StopReason.OFFBOARD_LEFT)])
def test_mode_changed_by_another_client_is_pilot_takeover_or_offboard_left(tmp_path, mode, main, sub, reason):
    port, out = free_udp_port(), tmp_path / "taken_over.mcap"
    with StubProcess(port, lockstep=True) as stub:
        gcs = mavutil.mavlink_connection(f"udpout:127.0.0.1:{stub.port}", source_system=255, source_component=190,
                                         dialect="common")

        def take_over():  # DO_SET_MODE as QGroundControl's mode switch (or an RC mode switch) does
            gcs.mav.command_long_send(1, 1, mavutil.mavlink.MAV_CMD_DO_SET_MODE, 0, 1 | 128, main, sub, 0, 0, 0, 0)

        try:
            result, sent_ns = asyncio.run(fly_and_interfere(port, out, take_over))
            ack = gcs.recv_match(type="COMMAND_ACK", blocking=True, timeout=5)
            heartbeat, until = None, time.monotonic() + 2.5  # the newest heartbeat, well after the flight ended
            while time.monotonic() < until:
                heartbeat = gcs.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5) or heartbeat
        finally:
            gcs.close()
    assert ack is not None and ack.result == mavutil.mavlink.MAV_RESULT_ACCEPTED
    assert result.stop_reason is reason, result.detail
    assert mode in result.detail
    delay_s = (result.t_stop_ns - sent_ns) / 1e9
    print(f"\n{reason.name} {delay_s:.3f} s after DO_SET_MODE {mode} from another client")
    assert 0 < delay_s < 1.5  # the next heartbeat shows it
    events = read_flight_log(out).topic("/ddpi/event")
    assert events["stop_reason"][-1] == reason.name
    # the companion leaves the pilot's choice alone: no HOLD request after a takeover
    assert str(events["stop_result"][-1]).startswith("not requested"), events["stop_result"][-1]
    assert heartbeat is not None and (heartbeat.custom_mode >> 16) & 0xFF == main  # still in that mode


def test_a_draining_battery_is_low_battery_and_lands(tmp_path):
    """4000 %/min: 100 % -> 15 % in 1.3 s of armed (simulated) time, during the climb."""
    port, out = free_udp_port(), tmp_path / "battery.mcap"
    config = StreamConfig(stop_mode="LAND")
    with StubProcess(port, "--battery-drain-pct-per-min", "4000", lockstep=True):
        result = asyncio.run(asyncio.wait_for(fly(
            f"udpin://127.0.0.1:{port}", BehaviourPolicy(), Spiral(origin_ned_m=(0, 0, -1.0)), 30.0, str(out),
            config=config, heartbeat_timeout_s=5.0), 40))
    assert result.stop_reason is StopReason.LOW_BATTERY, result.detail
    assert "below 15 %" in result.detail and result.engaged
    events = read_flight_log(out).topic("/ddpi/event")
    assert events["stop_reason"][-1] == "LOW_BATTERY" and events["stop_result"][-1] == "ok"


def test_a_vehicle_never_ready_to_arm_is_not_ready_with_px4s_text(tmp_path):
    port, out, progress = free_udp_port(), tmp_path / "not_ready.mcap", []
    config = StreamConfig(ready_timeout_wall_s=1.5, progress_period_wall_s=0.2)
    with StubProcess(port, "--prearm-delay-s", "-1", lockstep=True):
        result = asyncio.run(asyncio.wait_for(fly(
            f"udpin://127.0.0.1:{port}", BehaviourPolicy(), Spiral(origin_ned_m=(0, 0, -1.0)), 5.0, str(out),
            config=config, heartbeat_timeout_s=5.0, progress=progress.append), 40))
    assert result.stop_reason is StopReason.NOT_READY, result.detail
    assert "not ready to arm after 1.5 s" in result.detail and "PREARM_CHECK" in result.detail
    assert result.detail.endswith(": Preflight Fail: ekf2 missing data")  # PX4's (the stub's) own reason
    assert "\n" not in result.detail and not result.engaged
    waiting = [p.waiting for p in progress if p.waiting]
    assert waiting and all(w.startswith("waiting for the pre-arm checks") for w in waiting)
    events = read_flight_log(out).topic("/ddpi/event")
    names = list(events["event"])
    assert "waiting_ready" in names and "armed" not in names and events["stop_reason"][-1] == "NOT_READY"


def test_a_vehicle_ready_after_some_seconds_is_waited_for_and_flown(tmp_path):
    port, out, progress = free_udp_port(), tmp_path / "late_ready.mcap", []
    config = StreamConfig(progress_period_wall_s=0.05)
    with StubProcess(port, "--prearm-delay-s", "3", lockstep=True):
        result = asyncio.run(asyncio.wait_for(fly(
            f"udpin://127.0.0.1:{port}", BehaviourPolicy(), Spiral(origin_ned_m=(0, 0, -1.0)), 1.0, str(out),
            config=config, heartbeat_timeout_s=5.0, progress=progress.append), 40))
    assert result.stop_reason is StopReason.DURATION_ELAPSED, result.detail
    assert any(p.waiting for p in progress)
    names = list(read_flight_log(out).topic("/ddpi/event")["event"])
    assert names.index("waiting_ready") < names.index("ready") < names.index("armed")


def test_telemetry_stopped_by_another_client_is_stale_state(tmp_path):
    port, out = free_udp_port(), tmp_path / "stale.mcap"
    with StubProcess(port, lockstep=True) as stub:
        gcs = mavutil.mavlink_connection(f"udpout:127.0.0.1:{stub.port}", source_system=255, source_component=190,
                                         dialect="common")

        def stop_attitude():  # SET_MESSAGE_INTERVAL(ATTITUDE, -1): the stream is switched off, heartbeats go on
            gcs.mav.command_long_send(1, 1, mavutil.mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, 30, -1, 0, 0, 0, 0, 0)

        try:
            result, _ = asyncio.run(fly_and_interfere(port, out, stop_attitude))
        finally:
            gcs.close()
    assert result.stop_reason is StopReason.STALE_STATE, result.detail
    assert read_flight_log(out).topic("/ddpi/event")["stop_reason"][-1] == "STALE_STATE"


def test_leaving_the_geofence_box_stops_the_flight(tmp_path):
    out = tmp_path / "fence.mcap"
    config = StreamConfig(geofence=Geofence((-3.0, -3.0, -1.5), (3.0, 3.0, 1.0)))
    port = free_udp_port()
    with StubProcess(port, lockstep=True):
        result = asyncio.run(asyncio.wait_for(fly(
            f"udpin://127.0.0.1:{port}", BehaviourPolicy(), Spiral(origin_ned_m=(0, 0, -1.0)), 30.0, str(out),
            config=config, heartbeat_timeout_s=5.0), HANG_S))
    assert result.stop_reason is StopReason.GEOFENCE, result.detail
    pos = read_flight_log(out).topic("/vehicle/local_position")
    assert pos["z"].min() > -1.8  # stopped soon after crossing d = -1.5 m (the spiral climbs at 0.8 m/s)


@pytest.fixture(scope="module")
def refused(tmp_path_factory):
    """COM_OF_LOSS_T = 0: no set-point stream is ever fresh enough, the stub refuses OFFBOARD (after arming).
    The flight, its progress reports, and the vehicle as a fresh peer sees it afterwards."""
    port, out, progress = free_udp_port(), tmp_path_factory.mktemp("refused") / "refused.mcap", []
    with StubProcess(port, "--param", "COM_OF_LOSS_T=0", lockstep=True) as stub:
        result = asyncio.run(asyncio.wait_for(fly(
            f"udpin://127.0.0.1:{port}", BehaviourPolicy(), Spiral(origin_ned_m=(0, 0, -1.0)), 5.0, str(out),
            config=CONFIG, heartbeat_timeout_s=5.0, progress=progress.append), HANG_S))
        after = asyncio.run(observe_vehicle(stub.port, seconds=0.2, lockstep=True))
    return result, out, progress, after


def test_offboard_refused_by_the_vehicle_is_offboard_rejected(refused):
    result, out, _, _ = refused
    assert result.stop_reason is StopReason.OFFBOARD_REJECTED, result.detail
    assert "TEMPORARILY_REJECTED" in result.detail and not result.engaged
    events = read_flight_log(out).topic("/ddpi/event")
    assert "offboard" not in list(events["event"]) and events["stop_reason"][-1] == "OFFBOARD_REJECTED"


def test_a_vehicle_armed_but_never_flown_is_disarmed(refused):
    _, out, _, after = refused
    events = read_flight_log(out).topic("/ddpi/event")
    names = list(events["event"])
    assert "armed" in names and "disarmed" in names and names.index("armed") < names.index("disarmed")
    assert events["disarm_result"][-1] == "ok"
    assert after["armed"] is False  # not left armed on the ground until the autopilot's auto-disarm (10 s)


def test_progress_reports_the_time_into_prestream_and_engage(refused):
    _, _, progress, _ = refused
    prestream = [p.elapsed_s for p in progress if p.phase == "prestream"]
    assert 0.5 < max(prestream) <= 1.05 and prestream == sorted(prestream)  # 1 s of prestream, vehicle time
    engage = [p.elapsed_s for p in progress if p.phase == "engage"]
    # reported (if the ACKs take long enough to be) on the engage phase's own clock, not the flight's (> 1 s)
    assert all(0 <= e < 1.0 for e in engage) and engage == sorted(engage)


@pytest.mark.parametrize("command", [["collect"], ["fly", "--policy", "pd"]])
def test_ctrl_c_is_user_abort_exit_130_and_the_log_is_complete(tmp_path, command):
    port, out = free_udp_port(), tmp_path / "abort.mcap"
    with StubProcess(port, lockstep=True):
        proc = subprocess.Popen([sys.executable, "-m", "ddpi_mav.cli", *command, "--connect", f"udpin://127.0.0.1:{port}",
                                 "--duration-s", "60", "--climb-speed-m-s", "3", "-o", str(out)],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV, cwd=ROOT)
        try:
            deadline = time.monotonic() + 30
            for line in proc.stderr:  # progress lines; interrupt once tracking
                if "[    track]" in line or time.monotonic() > deadline:
                    break
            proc.send_signal(signal.SIGINT)
            stdout, stderr = proc.communicate(timeout=60)  # a hang bound
        finally:
            if proc.poll() is None:
                proc.kill()
    assert proc.returncode == 130  # as README and docs/cli.md promise for an interrupted command
    assert "stop: USER_ABORT" in stdout and "interrupted" in stderr and "USER_ABORT" in stderr
    log = read_flight_log(out)
    assert not log.truncated and log.topic("/ddpi/event")["stop_reason"][-1] == "USER_ABORT"
