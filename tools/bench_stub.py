"""Benchmark of sitl_stub: CPU use in real time and the fastest accelerated factor.

Runs the stub as a subprocess (``python -m sitl_stub``) and a raw pymavlink-dialect client on loopback.
Scenarios (each flies: the client holds 2 m with attitude set-points in OFFBOARD, so the physics
integrates in the air):

* ``realtime_default``: speed 1, PX4 ONBOARD default streams, set-points at 20 Hz (MAVSDK's rate).
* ``realtime_demo``: speed 1, ATTITUDE + LOCAL_POSITION_NED at 250 Hz, one echo per set-point, 100 Hz set-points.
* ``speed10_demo``: the same load at ``--speed 10`` (set-points at 100 Hz of vehicle time).
* ``fastest_demo``: the same load at ``--speed 1000``: the stub runs as fast as it can.

Figures per scenario: stub CPU (% of one core, from /proc), achieved factor (vehicle time / wall time from
the telemetry time stamps), CPU per simulated second and the factor one free core would allow
(vehicle time / stub CPU time: robust when other processes share the cores), messages received per
wall second, set-points sent per wall second, final altitude (2 m when the hold worked).

    python tools/bench_stub.py [--duration-s 5]
"""

from __future__ import annotations

import argparse
import json
import os
import select
import socket
import subprocess
import sys
import time
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink2

ROOT = Path(__file__).resolve().parents[1]
HOVER = 2.0 * 9.80665 / 39.2
DEMO_INTERVALS_US = {30: 4000, 32: 4000, 83: 1000}


def _cpu_s(pid: int) -> float:
    """utime + stime of a process (s), from /proc."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


class _Client:
    """Raw MAVLink client: one socket, the pymavlink dialect codec, no threads."""

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.port = self.sock.getsockname()[1]
        self.mav = mavlink2.MAVLink(None, srcSystem=245, srcComponent=190)
        self.mav.robust_parsing = True
        self.stub: tuple[str, int] | None = None
        self.received = 0
        self.t_boot_s = 0.0
        self.z_m, self.vz_m_s = 0.0, 0.0

    def send(self, msg) -> None:
        if self.stub:
            self.sock.sendto(msg.pack(self.mav), self.stub)
            self.mav.seq = (self.mav.seq + 1) % 256

    def poll(self, timeout_s: float) -> list:
        out = []
        ready, _, _ = select.select([self.sock], [], [], max(timeout_s, 0.0))
        while ready:
            try:
                data, addr = self.sock.recvfrom(65535)
            except BlockingIOError:
                break
            self.stub = addr[:2]
            out.extend(self.mav.parse_buffer(data) or [])
        for m in out:
            self.received += 1
            if m.get_type() == "ATTITUDE":
                self.t_boot_s = max(self.t_boot_s, m.time_boot_ms / 1000.0)
            elif m.get_type() == "LOCAL_POSITION_NED":
                self.t_boot_s = max(self.t_boot_s, m.time_boot_ms / 1000.0)
                self.z_m, self.vz_m_s = m.z, m.vz
        return out

    def command(self, cmd: int, *params: float) -> None:
        p = list(params) + [0.0] * (7 - len(params))
        self.send(self.mav.command_long_encode(1, 1, cmd, 0, *p))

    def setpoint(self) -> None:
        """Level attitude, thrust from a PD altitude hold at 2 m."""
        thrust = HOVER + 0.05 * (self.z_m + 2.0) + 0.08 * self.vz_m_s
        self.send(self.mav.set_attitude_target_encode(0, 1, 1, 7, [1, 0, 0, 0], 0, 0, 0, min(max(thrust, 0), 1)))


def _start_stub(client_port: int, speed: float) -> tuple[subprocess.Popen, int]:
    cmd = [sys.executable, "-m", "sitl_stub", "--bind", "127.0.0.1:0", "--gcs", f"127.0.0.1:{client_port}",
           "--speed", str(speed)]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, text=True)
    banner = proc.stdout.readline()  # type: ignore[union-attr]
    port = int(banner.split("udp ", 1)[1].split(",", 1)[0].rsplit(":", 1)[1])
    return proc, port


def _scenario(speed: float, intervals_us: dict[int, int], setpoint_hz: float, duration_s: float,
              settle_s: float = 4.0) -> dict:
    client = _Client()
    proc, _port = _start_stub(client.port, speed)
    try:
        deadline = time.monotonic() + 10.0
        while client.stub is None and time.monotonic() < deadline:
            client.poll(0.05)
        if client.stub is None:
            raise RuntimeError("no telemetry from the stub")
        client.send(client.mav.heartbeat_encode(6, 8, 0, 0, 0))
        for msg_id, us in intervals_us.items():
            client.command(511, msg_id, us)
        period = 1.0 / setpoint_hz
        next_sp, setpoints = client.t_boot_s, 0
        phase_end = {"arm": client.t_boot_s + 0.3, "offboard": client.t_boot_s + 0.6, "settle": client.t_boot_s + max(settle_s, 0.7)}
        done: set[str] = set()
        wall0 = cpu0 = sim0 = recv0 = None
        wall_end = None
        while True:
            client.poll(0.0005)
            if client.t_boot_s >= next_sp:
                client.setpoint()
                setpoints += 1
                next_sp = max(next_sp + period, client.t_boot_s)
            if "arm" not in done and client.t_boot_s >= phase_end["arm"]:
                client.command(400, 1)
                done.add("arm")
            if "offboard" not in done and client.t_boot_s >= phase_end["offboard"]:
                client.command(176, 1, 6, 0)
                done.add("offboard")
            if wall0 is None and client.t_boot_s >= phase_end["settle"]:
                wall0, cpu0, sim0, recv0, sp0 = time.monotonic(), _cpu_s(proc.pid), client.t_boot_s, client.received, setpoints
                wall_end = wall0 + duration_s
            if wall_end is not None and time.monotonic() >= wall_end:
                break
        wall = time.monotonic() - wall0
        cpu, sim = _cpu_s(proc.pid) - cpu0, client.t_boot_s - sim0
        return {"speed": speed, "cpu_percent": round(100 * cpu / wall, 1), "factor": round(sim / wall, 2),
                "cpu_ms_per_sim_s": round(1000 * cpu / sim, 1), "one_core_factor": round(sim / cpu, 1),
                "msgs_per_s": round((client.received - recv0) / wall),
                "setpoints_per_s": round((setpoints - sp0) / wall), "altitude_m": round(-client.z_m, 2)}
    finally:
        proc.terminate()
        proc.wait(timeout=5)
        client.sock.close()


def run(duration_s: float = 5.0, fast_speed: float = 1000.0, scenarios: tuple[str, ...] | None = None,
        settle_s: float = 4.0) -> dict:
    """Figures of each scenario (see the module docstring); ``settle_s`` of vehicle time before measuring."""
    table = {
        "realtime_default": (1.0, {}, 20.0),
        "realtime_demo": (1.0, DEMO_INTERVALS_US, 100.0),
        "speed10_demo": (10.0, DEMO_INTERVALS_US, 100.0),
        "fastest_demo": (fast_speed, DEMO_INTERVALS_US, 100.0),
    }
    names = scenarios or tuple(table)
    return {name: _scenario(*table[name], duration_s=duration_s, settle_s=settle_s) for name in names}


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration-s", type=float, default=5.0)
    ap.add_argument("--fast-speed", type=float, default=1000.0)
    a = ap.parse_args()
    print(json.dumps(run(a.duration_s, a.fast_speed), indent=2))
