"""``python -m sitl_stub`` as a subprocess: banner, Ctrl-C, TOML config, usage errors, --speed 10 factor."""

from __future__ import annotations

import select
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mavlink2

pytestmark = pytest.mark.timeout(60)
ROOT = Path(__file__).resolve().parents[2]


class Peer:
    """Minimal raw client without threads."""

    def __init__(self):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.port = self.sock.getsockname()[1]
        self.mav = mavlink2.MAVLink(None, 245, 190)
        self.mav.robust_parsing = True
        self.stub = None

    def recv(self, timeout):
        out = []
        if select.select([self.sock], [], [], timeout)[0]:
            data, self.stub = self.sock.recvfrom(65535)
            out = [m for m in (self.mav.parse_buffer(data) or []) if m.get_msgId() >= 0]
        return out

    def send(self, msg):
        self.sock.sendto(msg.pack(self.mav), self.stub)
        self.mav.seq = (self.mav.seq + 1) % 256

    def wait(self, mtype, pred=lambda m: True, timeout=5.0):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            for m in self.recv(0.05):
                if m.get_type() == mtype and pred(m):
                    return m
        raise AssertionError(f"no {mtype} within {timeout} s")


def _run(peer, *args):
    proc = subprocess.Popen([sys.executable, "-m", "sitl_stub", "--bind", "127.0.0.1:0", "--gcs",
                             f"127.0.0.1:{peer.port}", *args], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    banner = proc.stdout.readline()
    return proc, banner


def _stop(proc):
    proc.send_signal(signal.SIGINT)
    try:
        return proc.wait(timeout=30)  # a hang bound: 0.4-0.8 s to exit measured under load, > 5 s seen once
    finally:
        if proc.poll() is None:
            proc.kill()


def test_banner_then_ctrl_c_stops_cleanly():
    peer = Peer()
    proc, banner = _run(peer)
    try:
        assert banner.startswith("sitl-stub: listening on udp 127.0.0.1:") and f"127.0.0.1:{peer.port}" in banner
        assert "hover thrust 0.500339" in banner
        port = int(banner.split("udp 127.0.0.1:", 1)[1].split(",", 1)[0])
        peer.wait("HEARTBEAT")
        assert peer.stub[1] == port
    finally:
        rc = _stop(proc)  # SIGINT, bounded wait
    assert rc == 0
    assert "Traceback" not in proc.stderr.read()


def test_toml_config_and_flags_reach_the_vehicle(tmp_path):
    cfg = tmp_path / "stub.toml"
    cfg.write_text('[vehicle]\nmass_kg = 2.5\npayload_kg = 0.1\n[params]\nCOM_OF_LOSS_T = 0.5\n[server]\nspeed = 2.0\n')
    peer = Peer()
    proc, banner = _run(peer, "--config", str(cfg), "--thrust-max-n", "50", "--param", "MIS_TAKEOFF_ALT=4")
    try:
        assert "speed x2" in banner and f"hover thrust {2.6 * 9.80665 / 50:.6f}" in banner
        peer.wait("HEARTBEAT")
        values = {}
        for name in ("SIM_MASS", "SIM_PAYLOAD", "SIM_T_MAX", "COM_OF_LOSS_T", "MIS_TAKEOFF_ALT", "MPC_THR_HOVER"):
            peer.send(peer.mav.param_request_read_encode(1, 1, name.encode(), -1))
            values[name] = peer.wait("PARAM_VALUE", lambda m, n=name: m.param_id == n).param_value
    finally:
        _stop(proc)
    assert values == pytest.approx({"SIM_MASS": 2.5, "SIM_PAYLOAD": 0.1, "SIM_T_MAX": 50.0, "COM_OF_LOSS_T": 0.5,
                                    "MIS_TAKEOFF_ALT": 4.0, "MPC_THR_HOVER": 2.6 * 9.80665 / 50}, rel=1e-6)


@pytest.mark.parametrize("args", [["--speed", "-1"], ["--mass-kg", "0"], ["--bind", "nowhere"],
                                  ["--loss", "1.5"], ["--config", "/nonexistent.toml"]])
def test_bad_values_are_usage_errors(args):
    proc = subprocess.run([sys.executable, "-m", "sitl_stub", *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=20)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and proc.stderr.strip().count("\n") <= 30


def test_speed_10_runs_the_stub_never_ahead_of_10x_wall_time_while_streaming():
    """The flag reaches the server; its pacer (tests/unit/sitl_stub/test_stub_clock.py) never runs ahead of it.
    How close to 10x a machine gets is a figure (tools/bench_stub.py: 38x the fastest when idle), not a check:
    1.4-7.4x measured here with other work on the 2 cores."""
    peer = Peer()
    proc, banner = _run(peer, "--speed", "10")
    assert "speed x10;" in banner, banner
    try:
        peer.wait("HEARTBEAT")
        peer.send(peer.mav.heartbeat_encode(6, 8, 0, 0, 0))
        for msg_id in (30, 32):
            peer.send(peer.mav.command_long_encode(1, 1, 511, 0, msg_id, 4000, 0, 0, 0, 0, 0))  # 250 Hz
        first = peer.wait("ATTITUDE")
        t0_wall, t0_sim, count = time.monotonic(), first.time_boot_ms / 1000, 0
        last = first
        while time.monotonic() - t0_wall < 2.0:
            for m in peer.recv(0.05):
                if m.get_type() == "ATTITUDE":
                    last, count = m, count + 1
        factor = (last.time_boot_ms / 1000 - t0_sim) / (time.monotonic() - t0_wall)
    finally:
        _stop(proc)
    print(f"\n--speed 10: vehicle time {factor:.2f} x wall time, {count} ATTITUDE in 2 s of wall time")
    assert 0 < factor <= 10.0 * 1.05, factor
    assert count >= 0.8 * 250 * (last.time_boot_ms - first.time_boot_ms) / 1000  # 250 Hz of vehicle time kept flowing
