"""Benchmark of the offboard streamer: set-point period and jitter, latency and CPU at up to 250 Hz.

The stub runs as a subprocess in real time (``python -m sitl_stub --speed 1``) on loopback; the
streamer (this process: Vehicle + PD policy + CascadeController + MAVLink commander + MCAP log)
climbs 1 m, then holds a hover reference for ``duration_s`` with set-points at ``rate_hz``, telemetry
(ATTITUDE, LOCAL_POSITION_NED) asked at ``state_rate_hz`` and one echo per set-point.

Figures: set-points sent and their rate on both clocks, host period p50/p99 and ``jitter_p99_ms``
(99th percentile of |host period - median period|; target < 2 ms on loopback), vehicle-clock
period p50/p99, overruns (skipped ticks), state->applied latency from the stub's echoes, CPU use of
the streamer process and of the stub process (% of one core, over the tracking phase).

    python tools/bench_stream.py [--rate-hz 250] [--duration-s 30] [--inner autopilot|torque]
"""

from __future__ import annotations

import argparse
import asyncio
import os
import re
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ddpi_mav.offboard.flight import fly  # noqa: E402
from ddpi_mav.offboard.plan import DEFAULT_TELEMETRY_RATES_HZ, StreamConfig  # noqa: E402
from ddpi_mav.quad.behaviour import BehaviourPolicy  # noqa: E402
from ddpi_mav.quad.reference import Hover  # noqa: E402


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _cpu_s(pid: int) -> float:
    """utime + stime of a process (s) from /proc; NaN where /proc is missing."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return float("nan")


def run(rate_hz: float = 250.0, duration_s: float = 30.0, inner: str = "autopilot",
        state_rate_hz: float | None = None, log: bool = True, speed: float = 1.0) -> dict:
    """Stream to a stub (real time unless ``speed``; 0 = lockstep) for ``duration_s`` after the climb; the figures."""
    port = _free_port()
    stub = subprocess.Popen([sys.executable, "-m", "sitl_stub", "--bind", "127.0.0.1:0", "--gcs", f"127.0.0.1:{port}",
                             *(["--lockstep"] if speed == 0 else ["--speed", str(speed)])],
                            stdout=subprocess.PIPE, text=True, cwd=ROOT,
                            env={**os.environ, "PYTHONPATH": str(ROOT)})
    try:
        if not re.search(r"listening", stub.stdout.readline()):
            raise RuntimeError("the stub did not start")
        state = state_rate_hz or max(rate_hz, DEFAULT_TELEMETRY_RATES_HZ["ATTITUDE"])
        rates = {**DEFAULT_TELEMETRY_RATES_HZ, "ATTITUDE": state, "LOCAL_POSITION_NED": state}
        config = StreamConfig(rate_hz=rate_hz, inner=inner, telemetry_rates_hz=rates, progress_period_wall_s=0.05)
        marks: dict[str, float] = {}

        def progress(p) -> None:
            if p.phase == "track" and "wall" not in marks:
                marks.update(wall=time.monotonic(), cpu=time.process_time(), stub=_cpu_s(stub.pid))

        with tempfile.TemporaryDirectory() as tmp:
            path = str(Path(tmp) / "bench.mcap") if log else None
            result = asyncio.run(fly(f"udpin://127.0.0.1:{port}", BehaviourPolicy(), Hover(origin_ned_m=(0, 0, -1.0)),
                                     duration_s, path, config=config, progress=progress))
        wall = time.monotonic() - marks["wall"]
        cpu = time.process_time() - marks["cpu"]
        stub_cpu = _cpu_s(stub.pid) - marks["stub"]
    finally:
        stub.kill()
        stub.wait()
    t = result.timing
    return {
        "rate_hz": rate_hz, "inner": inner, "duration_s": duration_s, "state_rate_hz": state, "speed": speed,
        "stop_reason": result.stop_reason.name,
        "setpoints": t["setpoints"], "rate_vehicle_hz": t["rate_vehicle_hz"], "rate_host_hz": t["rate_host_hz"],
        "period_host_p50_ms": t["period_host"]["p50_ms"], "period_host_p99_ms": t["period_host"]["p99_ms"],
        "jitter_p99_ms": t["jitter_p99_ms"],
        "period_vehicle_p50_ms": t["period_vehicle"]["p50_ms"], "period_vehicle_p99_ms": t["period_vehicle"]["p99_ms"],
        "overruns": t["overruns"], "resends": t["resends"],
        "latency_p50_ms": t["latency"]["p50_ms"], "latency_p99_ms": t["latency"]["p99_ms"],
        "cpu_streamer_pct": 100.0 * cpu / wall, "cpu_stub_pct": 100.0 * stub_cpu / wall,
        "rms_hover_error_m": result.rms_error_m(), "load_avg_1min": os.getloadavg()[0],
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rate-hz", type=float, default=250.0)
    p.add_argument("--duration-s", type=float, default=30.0)
    p.add_argument("--inner", choices=("autopilot", "torque"), default="autopilot")
    p.add_argument("--state-rate-hz", type=float, default=None)
    p.add_argument("--no-log", action="store_true")
    a = p.parse_args(argv)
    figures = run(a.rate_hz, a.duration_s, a.inner, a.state_rate_hz, log=not a.no_log)
    width = max(map(len, figures))
    for key, value in figures.items():
        print(f"{key:<{width}}  {value:.3f}" if isinstance(value, float) else f"{key:<{width}}  {value}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
