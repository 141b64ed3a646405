"""The same flight over UDP, TCP and a serial pseudo-terminal against the stub subprocess, and the
TCP/serial link unplugged mid-flight (LINK_LOST, or a reconnect), with the MCAP logs read back.

The stub serves ``--tcp`` / ``--serial`` beside its UDP socket; between it and the companion sits a
relay (``link_relays``) that can cut the link like a pulled cable.
"""

from __future__ import annotations

import asyncio
import socket
import time

import numpy as np
import pytest

from ddpi_mav.flightlog import read_flight_log
from ddpi_mav.link.vehicle import Vehicle
from ddpi_mav.offboard.flight import fly
from ddpi_mav.offboard.plan import StreamConfig
from ddpi_mav.offboard.safety import StopReason, Watchdog
from ddpi_mav.quad.behaviour import BehaviourPolicy
from ddpi_mav.quad.reference import Spiral
from link_relays import PtyRelay, TcpRelay
from test_fly_support import StubProcess, free_udp_port, run_cli

DURATION_S = 5.0


def free_tcp_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _collect(url: str, out, *stub_args: str):
    with StubProcess(free_udp_port(), *stub_args, lockstep=True):
        result = run_cli("collect", "--connect", url, "--trajectory", "spiral", "--duration-s", str(DURATION_S),
                         "-o", str(out), "--setpoint-rate-hz", "100", "--seed", "0", "--quiet", timeout=90)
    assert result.returncode == 0, result.stderr
    return read_flight_log(out)


@pytest.fixture(scope="module")
def flights(tmp_path_factory):
    """One lockstep collect per transport: {name: flight log}."""
    tmp = tmp_path_factory.mktemp("links")
    logs = {}
    port = free_udp_port()
    with StubProcess(port, lockstep=True):
        result = run_cli("collect", "--connect", f"udpin://127.0.0.1:{port}", "--trajectory", "spiral",
                         "--duration-s", str(DURATION_S), "-o", str(tmp / "udp.mcap"), "--setpoint-rate-hz", "100",
                         "--seed", "0", "--quiet", timeout=90)
    assert result.returncode == 0, result.stderr
    logs["udp"] = read_flight_log(tmp / "udp.mcap")
    tcp = free_tcp_port()
    logs["tcp"] = _collect(f"tcp://127.0.0.1:{tcp}", tmp / "tcp.mcap", "--tcp", f"127.0.0.1:{tcp}")
    with PtyRelay() as relay:
        logs["serial"] = _collect(f"serial://{relay.companion_path}:921600", tmp / "serial.mcap",
                                  "--serial", relay.stub_path)
    return logs


def _engaged_setpoints(log) -> np.ndarray:
    """Vehicle times (s) of the set-points sent once OFFBOARD was engaged (climb and track): paced on
    the vehicle clock alone. The prestream and engage phases before them last as long as the arm and
    mode handshake takes in wall time, so their set-point count varies from run to run."""
    events = log.topic("/ddpi/event")
    t0 = next(t for t, e in zip(events["t_boot_s"], events["event"]) if e in ("climb", "track"))
    t = np.asarray(log.topic("/ddpi/setpoint")["t_boot_s"], dtype=float)
    return t[t >= t0] - t0


def test_same_topics_and_setpoint_count_over_udp_tcp_and_serial(flights):
    """Every tick of the 100 Hz vehicle-clock grid after OFFBOARD is either sent or counted as an
    overrun (a tick skipped because the state came more than ``fallback_wall_s`` = 20 ms of wall time
    late: a loaded host, not the transport), so set-points + overruns there is the same on every link."""
    timing = {name: log.topic("/ddpi/event")["timing"][-1] for name, log in flights.items()}
    counts = {name: len(log.topic("/ddpi/setpoint")) for name, log in flights.items()}
    engaged = {name: _engaged_setpoints(log) for name, log in flights.items()}
    print(f"\nset-points per transport: {counts}, after OFFBOARD {({n: len(t) for n, t in engaged.items()})}, "
          f"overruns {({n: t['overruns'] for n, t in timing.items()})}")
    assert all(counts[n] == timing[n]["setpoints"] for n in counts)
    assert len({len(engaged[n]) + timing[n]["overruns"] for n in counts}) == 1 and len(engaged["udp"]) > 90 * DURATION_S
    assert all(timing[n]["overruns"] <= 0.01 * counts[n] for n in counts)
    spans = {name: round(float(t[-1]), 6) for name, t in engaged.items()}
    assert len(set(spans.values())) == 1, spans
    topics = {name: set(log.topics) for name, log in flights.items()}
    assert topics["tcp"] == topics["udp"] == topics["serial"]
    for name, log in flights.items():
        assert not log.truncated, name
        events = log.topic("/ddpi/event")
        assert events["stop_reason"][-1] == "DURATION_ELAPSED", name
        assert log.topic("/ddpi/link")["bad_frames"][-1] == 0, name


def test_stream_links_log_their_connection_counters(flights):
    for name in ("tcp", "serial"):
        sock = flights[name].topic("/ddpi/link")["socket"][-1]
        assert sock["connects"] == 1 and sock["disconnects"] == 0 and sock["bytes"] > 100_000, (name, sock)


async def _fly_and_cut(url: str, out, relay, link_loss_s: float = 1.5):
    """Fly the spiral for 4 s; cut the relay once tracking has run 0.5 s; (result, wall ns of the cut)."""
    when: dict[str, int] = {}

    def progress(p):
        if p.phase == "track" and p.elapsed_s >= 0.5 and "t_ns" not in when:
            when["t_ns"] = time.time_ns()
            relay.cut()

    config = StreamConfig(progress_period_wall_s=0.02, watchdog=Watchdog(link_loss_s=link_loss_s))
    result = await asyncio.wait_for(fly(url, BehaviourPolicy(), Spiral(origin_ned_m=(0, 0, -1.0)), 4.0, str(out),
                                        config=config, progress=progress, heartbeat_timeout_s=5.0), 40)
    return result, when.get("t_ns")


def _assert_complete(out, reason: str):
    log = read_flight_log(out)
    assert not log.truncated and log.dropped_bytes == 0
    events = log.topic("/ddpi/event")
    assert events["event"][-1] == "stop" and events["stop_reason"][-1] == reason
    assert "track" in list(events["event"])
    assert len(log.topic("/ddpi/setpoint")) > 100
    return log


def _assert_link_lost(result, cut_ns, out):
    assert cut_ns is not None
    assert result.stop_reason is StopReason.LINK_LOST, result.detail
    delay_s = (result.t_stop_ns - cut_ns) / 1e9
    print(f"\nLINK_LOST {delay_s:.2f} s after the cut (link loss 1.5 s; the stub beats at 1 Hz)")
    assert 0.5 < delay_s < 3.0
    _assert_complete(out, "LINK_LOST")


def test_tcp_connection_closed_mid_flight_is_link_lost_and_the_log_is_complete(tmp_path):
    tcp = free_tcp_port()
    with StubProcess(free_udp_port(), "--tcp", f"127.0.0.1:{tcp}", lockstep=True), \
            TcpRelay(("127.0.0.1", tcp), refuse=True) as relay:
        result, cut_ns = asyncio.run(_fly_and_cut(f"tcp://127.0.0.1:{relay.port}", tmp_path / "t.mcap", relay))
    _assert_link_lost(result, cut_ns, tmp_path / "t.mcap")


def test_pty_closed_mid_flight_is_link_lost_and_the_log_is_complete(tmp_path):
    with PtyRelay() as relay, StubProcess(free_udp_port(), "--serial", relay.stub_path, lockstep=True):
        result, cut_ns = asyncio.run(_fly_and_cut(f"serial://{relay.companion_path}:115200", tmp_path / "s.mcap",
                                                  relay))
    _assert_link_lost(result, cut_ns, tmp_path / "s.mcap")


def test_tcp_dropped_and_accepted_again_reconnects_and_the_flight_goes_on(tmp_path):
    tcp = free_tcp_port()
    out = tmp_path / "r.mcap"
    with StubProcess(free_udp_port(), "--tcp", f"127.0.0.1:{tcp}", lockstep=True), \
            TcpRelay(("127.0.0.1", tcp), refuse=False) as relay:
        result, cut_ns = asyncio.run(_fly_and_cut(f"tcp://127.0.0.1:{relay.port}", out, relay))
    assert relay.cuts == 1 and relay.clients == 2
    assert result.stop_reason is StopReason.DURATION_ELAPSED, result.detail
    log = _assert_complete(out, "DURATION_ELAPSED")
    sock = log.topic("/ddpi/link")["socket"][-1]
    assert sock["connects"] == 2 and sock["disconnects"] == 1, sock


def test_companion_listening_with_tcpin_hears_the_stub(tmp_path):
    tcp = free_tcp_port()

    async def main():
        vehicle = Vehicle("tcpin://127.0.0.1:0")
        await vehicle.open()
        try:
            with TcpRelay(("127.0.0.1", tcp), companion=vehicle.local_address):
                await vehicle.wait_heartbeat(5.0)
                t = await vehicle.wait_telemetry(0.0, 5.0, {"ATTITUDE"})
        finally:
            await vehicle.close()
        return vehicle.sysid, t

    with StubProcess(free_udp_port(), "--tcp", f"127.0.0.1:{tcp}", lockstep=False, speed=1.0):
        sysid, t_boot = asyncio.run(main())
    assert sysid == 1 and t_boot > 0


def test_bad_serial_device_and_refused_tcp_fail_in_one_line(tmp_path):
    result = run_cli("collect", "--connect", "serial:///dev/ttyNOPE0:921600", "-o", str(tmp_path / "x.mcap"),
                     timeout=30)
    assert result.returncode in (1, 2) and result.stderr.strip().count("\n") == 0, result.stderr
    assert "no serial device /dev/ttyNOPE0" in result.stderr and "ls /dev/serial/by-id/" in result.stderr
    result = run_cli("collect", "--connect", f"tcp://127.0.0.1:{free_tcp_port()}", "-o", str(tmp_path / "x.mcap"),
                     "--heartbeat-timeout-s", "0.5", timeout=30)
    assert result.returncode == 1 and result.stderr.strip().count("\n") == 0, result.stderr
    assert "no autopilot heartbeat" in result.stderr and "not connected (Connection refused)" in result.stderr
    assert not (tmp_path / "x.mcap").exists()
