"""Shared helpers for the offboard flight tests (collect / fly / conformance): no tests here.

The stub runs as a real subprocess (``python -m sitl_stub``) on loopback with an ephemeral port;
lockstep time keeps flights fast and independent of machine load (simulated time advances
10 ms per set-point, so the loop latency does not depend on how busy the host is).
"""

from __future__ import annotations

import asyncio
import os
import re
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from ddpi_mav.flightlog import read_flight_log
from ddpi_mav.link.vehicle import Vehicle
from ddpi_mav.offboard.commander import encode_setpoint
from ddpi_mav.offboard.plan import idle_setpoint

ROOT = Path(__file__).resolve().parents[2]
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class StubProcess:
    """``python -m sitl_stub`` sending to ``gcs_port`` until a peer is heard; ``.port`` is where it listens."""

    def __init__(self, gcs_port: int, *extra: str, lockstep: bool = True, speed: float = 1.0) -> None:
        mode = ["--lockstep"] if lockstep else ["--speed", str(speed)]
        cmd = [sys.executable, "-m", "sitl_stub", "--bind", "127.0.0.1:0", "--gcs", f"127.0.0.1:{gcs_port}", *mode, *extra]
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV, cwd=ROOT)
        banner = self.proc.stdout.readline()
        match = re.search(r"127\.0\.0\.1:(\d+)", banner)
        if match is None:
            self.kill()
            raise RuntimeError(f"stub did not start: {banner!r} {self.proc.stderr.read()!r}")
        self.port = int(match.group(1))

    @property
    def pid(self) -> int:
        return self.proc.pid

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait(timeout=10)

    def __enter__(self) -> "StubProcess":
        return self

    def __exit__(self, *exc: object) -> None:
        self.kill()


def run_cli(*args: str, timeout: float = 60.0) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "ddpi_mav.cli", *args], capture_output=True, text=True,
                          timeout=timeout, env=ENV, cwd=ROOT)


def interp_rows(t: np.ndarray, t_src: np.ndarray, values: np.ndarray) -> np.ndarray:
    return np.stack([np.interp(t, t_src, values[:, k]) for k in range(values.shape[1])], axis=1)


def tracking_error_from_log(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """(t since tracking start, |p - p_ref|) recomputed from the logged telemetry and reference."""
    log = read_flight_log(path)
    ref, pos = log.topic("/ddpi/reference"), log.topic("/vehicle/local_position")
    track = ref["phase"] == "track"
    t = ref["t_boot_s"][track]
    p = interp_rows(t, pos["t_boot_s"], np.column_stack([pos["x"], pos["y"], pos["z"]]))
    return t - t[0], np.linalg.norm(p - ref["p_ned_m"][track], axis=1)


async def observe_vehicle(stub_port: int, seconds: float, lockstep: bool) -> dict:
    """Watch the stub from a fresh peer for ``seconds`` of vehicle time (advancing it with idle set-points
    in lockstep: they are proof of life only, ignored outside OFFBOARD). Modes seen and positions."""
    async with await Vehicle.connect(f"udpout://127.0.0.1:{stub_port}", heartbeat_timeout_s=5.0) as v:
        deadline = time.monotonic() + 20.0
        while v.position is None and time.monotonic() < deadline:
            if lockstep:
                v.send(encode_setpoint(v.codec.mav, idle_setpoint("autopilot"), v.sysid))
            await asyncio.sleep(0.01)
        t0, samples, modes = v.position.t_boot_s, [], set()
        while v.position.t_boot_s < t0 + seconds and time.monotonic() < deadline:
            if lockstep:
                v.send(encode_setpoint(v.codec.mav, idle_setpoint("autopilot"), v.sysid))
            await asyncio.sleep(0.002)
            samples.append((v.position.t_boot_s, *v.position.p_ned_m, *v.position.v_ned_m_s))
            modes.add(v.mode)
        return {"samples": np.array(samples), "modes": modes, "armed": v.armed}


def check_link_records(log, period_s: float = 1.0) -> np.ndarray:
    """Check the ``/ddpi/link`` records of a flight log against what the logger promises whatever the machine's
    speed: one before the first set-point (logging starts before the flight), one per ``period_s`` of wall time
    counted from it and never early, and a last one after the last set-point; counters never decrease.

    The periodic count is checked against the records' own wall span (a lockstep flight's vehicle time says
    nothing of it), and from below only loosely: a loaded host may delay the 0.1 s tick that writes them.
    Returns the ``received`` counter of each record.
    """
    link, sp = log.topic("/ddpi/link"), log.topic("/ddpi/setpoint")
    t_ns = link.log_time_ns
    assert len(link) >= 2, len(link)  # the first and the last, however fast the flight went
    assert t_ns[0] <= sp.log_time_ns[0] and t_ns[-1] >= sp.log_time_ns[-1]
    assert np.all(np.diff(t_ns) >= 0)
    periods = (t_ns[-1] - t_ns[0]) / 1e9 / period_s
    periodic = len(link) - 2
    assert periods / 2 - 1 <= periodic <= periods + 0.01, (periodic, periods)
    received = np.asarray(link["received"])
    assert np.all(np.diff(received) >= 0) and received[-1] > received[0], received
    return received
