"""tools/bench_record.py runs end to end with small sizes (figures are not checked here)."""

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.timeout(120)
def test_bench_record_small(tmp_path):
    spec = importlib.util.spec_from_file_location("bench_record", ROOT / "tools" / "bench_record.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    figures = bench.run(seconds=0.5, rates=(500,), tmp=tmp_path)
    assert {t["receiver"] for t in figures["trials"]} == {"ddpi", "mavutil"}
    for t in figures["trials"]:
        assert 0 < t["logged"] <= t["sent"] and t["lost"] == t["sent"] - t["logged"]
        assert t["cpu_us_per_msg"] > 0 and t["achieved_rate"] > 100
    assert set(figures["summary"]) == {"ddpi", "mavutil"}
    assert figures["cpu_ratio_mavutil_over_ddpi"] > 0
    assert not list(tmp_path.glob("*.mcap"))  # benchmark logs are removed
