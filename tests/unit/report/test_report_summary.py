"""report.summary: the demo's checks against the trainer issue's bars and the printed table."""

import json
import math

from ddpi_mav.report.summary import DemoSummary, FlightPair, LoopResult, format_summary


def _summary(**kw):
    loops = kw.pop("loops", (LoopResult("position", 4, True, gain_error=3e-3), LoopResult("attitude", 8, True)))
    flights = kw.pop("flights", (FlightPair("torque", 0.012, 0.03, 0.10, 0.2),))
    return DemoSummary(loops, flights, {"laws": "out/laws.json"}, {"collect": 12.0, "train": 3.0}, **kw)


def test_checks_follow_the_bars():
    checks = {c.name: c for c in _summary().checks()}
    assert set(checks) == {"position loop iterations", "attitude loop iterations",
                           "position gain error vs model-based", "learned RMS after 5 s (torque)",
                           "PD / learned RMS (torque)"}
    assert all(c.ok for c in checks.values())
    assert checks["PD / learned RMS (torque)"].value == "8.3x"


def test_misses_are_reported():
    s = _summary(loops=(LoopResult("position", 7, True, gain_error=0.02), LoopResult("attitude", 0, False, error="no torque data")),
                 flights=(FlightPair("autopilot", 0.03, 0.05, 0.12, 0.2),))
    by_name = {c.name: c.ok for c in s.checks()}
    assert by_name == {"position loop iterations": False, "position gain error vs model-based": False,
                       "attitude loop iterations": False, "learned RMS after 5 s (autopilot)": False,
                       "PD / learned RMS (autopilot)": False}  # 3 cm > 2 cm, 4x < 5x


def test_table_and_json():
    s = _summary(flights=(FlightPair("torque", 0.012, 0.03, math.nan, math.nan),))
    text = format_summary(s)
    assert "12 mm" in text and "n/a" in text and "out/laws.json" in text and "wall time: 15.0 s" in text
    assert "MISS PD / learned RMS (torque)" in text
    d = json.loads(json.dumps(s.to_dict(), allow_nan=False))  # strict JSON: NaN became null
    assert d["flights"][0]["ratio"] is None and d["checks"][0]["ok"] is True
