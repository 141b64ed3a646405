"""tools/bench_stub.py runs and reports sane figures (timings are not asserted here)."""

import pytest

from tools import bench_stub

pytestmark = pytest.mark.timeout(60)


def test_bench_reports_cpu_and_factor_per_scenario():
    figures = bench_stub.run(duration_s=0.5, settle_s=0.8, scenarios=("realtime_default", "speed10_demo"))
    assert set(figures) == {"realtime_default", "speed10_demo"}
    for name, f in figures.items():
        assert set(f) == {"speed", "cpu_percent", "factor", "cpu_ms_per_sim_s", "one_core_factor", "msgs_per_s",
                          "setpoints_per_s", "altitude_m"}
        assert f["one_core_factor"] > 0 and f["cpu_ms_per_sim_s"] > 0
        assert 0 < f["cpu_percent"] < 200 and f["msgs_per_s"] > 100 and f["setpoints_per_s"] > 5
        # never ahead of the asked speed; how close it gets is the machine's (speed 10 reached 0.6x with 10 % of a
        # core under load), a figure the bench prints, not a check
        assert 0 < f["factor"] < 1.5 * f["speed"], (name, f)
