"""tools/bench_stream.py runs end to end (short, accelerated) and reports sane figures; no timing checks."""

import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tools"))
import bench_stream  # noqa: E402


def test_bench_stream_reports_its_figures():
    figures = bench_stream.run(rate_hz=100.0, duration_s=1.0, speed=0)  # lockstep: independent of machine load
    assert figures["stop_reason"] == "DURATION_ELAPSED"
    for key in ("setpoints", "rate_vehicle_hz", "period_host_p50_ms", "period_host_p99_ms", "jitter_p99_ms",
                "period_vehicle_p99_ms", "overruns", "latency_p99_ms", "cpu_streamer_pct", "cpu_stub_pct"):
        assert key in figures and not (isinstance(figures[key], float) and math.isnan(figures[key])), key
    assert figures["setpoints"] > 200  # prestream + climb + 1 s of hover at 100 Hz
    assert 20.0 < figures["rate_vehicle_hz"] <= 101.0
    assert 0.0 < figures["cpu_streamer_pct"] < 400.0 and figures["period_host_p99_ms"] >= figures["period_host_p50_ms"]
