"""``ddpi-mav demo --quick`` as a user runs it: a real process, the embedded stub, every stage.

The summary's numbers are recomputed here from the files the demo wrote (independent code:
plain numpy interpolation of the logged telemetry, scipy's ARE for the model-based gains) and
checked against the trainer issue's bars that the quick demo (30 s collect, 15 s flights, inner
torque) can meet: attitude loop converged in <= 10 iterations, learned position feedback gain
within 1e-2 of the discounted-ARE gain, learned RMS position error after 5 s <= 5 cm and >= 3x
below the PD baseline, and the position loop converged in <= 6 iterations. The autopilot-path bars (<= 2 cm, >= 5x) are checked by the full demo (``--inner both``), not here.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from matplotlib.image import imread
from scipy.linalg import solve_continuous_are

from ddpi_mav.flightlog import read_flight_log

ROOT = Path(__file__).resolve().parents[2]
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo") / "out"
    t0 = time.monotonic()
    res = subprocess.run([sys.executable, "-m", "ddpi_mav.cli", "demo", "--quick", "-o", str(out)], cwd=ROOT, env=ENV,
                         capture_output=True, text=True, timeout=170)
    wall = time.monotonic() - t0
    summary = json.loads((out / "summary.json").read_text()) if (out / "summary.json").exists() else None
    return out, res, summary, wall


def _rms_after(path: Path, settle_s: float = 5.0) -> float:
    """RMS of |p - p_ref| over the track phase after settle_s, straight from the log."""
    log = read_flight_log(path)
    ref, pos = log.topic("/ddpi/reference"), log.topic("/vehicle/local_position")
    track = ref["phase"] == "track"
    t = ref["t_boot_s"][track]
    keep = t - t[0] >= settle_s
    p = np.stack([np.interp(t[keep], pos["t_boot_s"], pos[k]) for k in ("x", "y", "z")], axis=1)
    return float(np.sqrt(np.mean(np.sum((p - ref["p_ned_m"][track][keep]) ** 2, axis=1))))


def _are_gain_error(law: dict) -> float:
    """Learned position feedback gain vs the discounted ARE of the stub's true model (pdd = u_p, NED)."""
    A, B = np.zeros((6, 6)), np.zeros((6, 3))
    for k in range(3):
        A[2 * k, 2 * k + 1] = 1.0
        B[2 * k + 1, k] = 1.0
    Q, R = np.array(law["Q_e"]), np.array(law["R"])
    P = solve_continuous_are(A - law["lambda"] / 2 * np.eye(6), B, Q, R)
    K_star = np.linalg.solve(R, B.T @ P)
    return float(np.linalg.norm(np.array(law["feedback_gain"]) - K_star) / np.linalg.norm(K_star))


@pytest.mark.timeout(200)
def test_demo_quick_runs_and_writes_everything(demo):
    out, res, summary, wall = demo
    assert res.returncode == 0, res.stderr[-2000:]
    print(f"\ndemo --quick: {wall:.1f} s wall ({', '.join(f'{k} {v:.1f}' for k, v in summary['stage_wall_s'].items())})"
          if summary and "stage_wall_s" in summary else f"\ndemo --quick: {wall:.1f} s wall")  # a figure, not a check
    for name in ("collect.mcap", "fly_learned_torque.mcap", "fly_pd_torque.mcap", "laws.json", "report.md",
                 "metrics.json", "summary.json"):
        assert (out / name).is_file(), name
    pngs = sorted(out.glob("*.png"))
    assert len(pngs) >= 4
    for png in pngs:
        img = imread(png)
        assert np.mean(img[..., :3].min(axis=2) < 0.9) > 0.02, f"{png.name} looks blank"
        assert f"]({png.name})" in (out / "report.md").read_text()


def test_progress_and_summary_table_are_printed(demo):
    _, res, summary, _ = demo
    for stage in ("[1/5] collect", "[2/5] train", "[3/5] fly the learned laws", "[4/5] fly the PD baseline",
                  "[5/5] report"):
        assert stage in res.stderr
    assert "%" in res.stderr  # progress bars
    text = res.stdout
    assert "== ddpi-mav demo: summary ==" in text
    for row in ("position", "attitude", "torque", "PD/learned", "gain error vs model", "files:", str(summary["files"]["laws"])):
        assert row in text
    learned = summary["flights"][0]
    assert f"{learned['learned_rms_m'] * 1e3:.3g} mm" in text


def test_summary_numbers_match_the_files(demo):
    out, _, summary, _ = demo
    laws = json.loads((out / "laws.json").read_text())
    loops = {lr["loop"]: lr for lr in summary["loops"]}
    for loop in ("position", "attitude"):
        assert loops[loop]["iterations"] == laws[loop]["iterations"] == len(laws[loop]["convergence"])
    pair = summary["flights"][0]
    assert pair["inner"] == "torque"
    assert pair["learned_rms_m"] == pytest.approx(_rms_after(out / "fly_learned_torque.mcap"), rel=1e-3)
    assert pair["pd_rms_m"] == pytest.approx(_rms_after(out / "fly_pd_torque.mcap"), rel=1e-3)
    assert loops["position"]["gain_error"] == pytest.approx(_are_gain_error(laws["position"]), rel=1e-6, abs=1e-9)
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["flight"]["position_m"]["rms_norm"] == pytest.approx(pair["learned_rms_m"])


def test_bars_the_quick_demo_meets(demo):
    out, _, summary, _ = demo
    loops = {lr["loop"]: lr for lr in summary["loops"]}
    att = loops["attitude"]
    assert att["error"] is None and att["converged"] and att["iterations"] <= 10
    assert loops["position"]["converged"]
    assert loops["position"]["gain_error"] <= 1e-2
    pair = summary["flights"][0]
    assert pair["learned_rms_m"] <= 0.05
    assert pair["pd_rms_m"] / pair["learned_rms_m"] >= 3.0
    assert pair["learned_stop"] == pair["pd_stop"] == "DURATION_ELAPSED"
    checks = {c["name"]: c["ok"] for c in summary["checks"]}
    assert checks["learned RMS after 5 s (torque)"] and checks["PD / learned RMS (torque)"]


def test_position_loop_iteration_bar(demo):
    _, _, summary, _ = demo
    position = next(lr for lr in summary["loops"] if lr["loop"] == "position")
    assert position["converged"] and position["iterations"] <= 6


def test_usage_and_output_errors(tmp_path):
    bad = subprocess.run([sys.executable, "-m", "ddpi_mav.cli", "demo", "--fly-s", "-3"], cwd=ROOT, env=ENV,
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "--fly-s" in bad.stderr
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    res = subprocess.run([sys.executable, "-m", "ddpi_mav.cli", "demo", "--quick", "-o", str(blocker / "out")], cwd=ROOT,
                         env=ENV, capture_output=True, text=True, timeout=60)
    assert res.returncode == 1
    assert res.stderr.count("\n") == 1 and "cannot create the output folder" in res.stderr


def test_report_on_a_demo_log_alone_has_the_tracking_figures(demo, tmp_path):
    out, _, _, _ = demo
    res = subprocess.run([sys.executable, "-m", "ddpi_mav.cli", "report", str(out / "fly_pd_torque.mcap"), "-o",
                          str(tmp_path / "rep")], cwd=ROOT, env=ENV, capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    assert sorted(p.name for p in (tmp_path / "rep").glob("*.png")) == ["attitude_error.png", "position_error.png",
                                                                         "trajectory_3d.png"]
    metrics = json.loads((tmp_path / "rep" / "metrics.json").read_text())
    assert metrics["flight"]["position_m"]["rms_norm"] == pytest.approx(_rms_after(out / "fly_pd_torque.mcap"), rel=1e-3)
