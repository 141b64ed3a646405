"""report.plots: every figure renders headless to a PNG with drawn content."""

import numpy as np
import pytest
from matplotlib.image import imread

from ddpi_mav.report import plots
from ddpi_mav.report.metrics import ErrorStats, TrackingSeries, error_stats


def _ink(path):
    """Fraction of pixels that are not (near) white."""
    img = imread(path)
    return float(np.mean(img[..., :3].min(axis=2) < 0.9))


@pytest.fixture()
def series():
    t = np.linspace(0.0, 12.0, 1201)
    ref = np.stack([2 * np.sin(0.5 * t), 2 * np.cos(0.5 * t), -2.5 - 0.8 * t], axis=1)
    err = np.stack([0.3 * np.exp(-t), 0.01 * np.sin(t), 0.005 * np.ones_like(t)], axis=1)
    att = np.stack([0.05 * np.sin(t), 0.0 * t, 0.01 + 0.0 * t], axis=1)
    return TrackingSeries(t, t + 5.0, ref + err, ref, att, np.zeros_like(att))


def test_axis_errors_and_trajectory(tmp_path, series):
    st = error_stats(series.t_s, series.e_pos_ned_m, 5.0, ("north", "east", "down"))
    a = plots.plot_axis_errors(series.t_s, series.e_pos_ned_m, tmp_path / "e.png", "t", ("n", "e", "d"), "m", stats=st)
    b = plots.plot_trajectory_3d(series.p_ned_m, tmp_path / "t.png", "t", series.p_ref_ned_m, series.p_ref_ned_m * 1.05)
    for path in (a, b):
        assert imread(path).shape[:2] == (pytest.approx(800, abs=120), pytest.approx(850, abs=200))
        assert _ink(path) > 0.02


def test_convergence_skips_infinite_first_change_and_handles_no_history(tmp_path):
    hist = {"position": [{"iteration": 1, "weight_change": float("inf"), "residual": 1e-3},
                         {"iteration": 2, "weight_change": 1e-3, "residual": 5e-4, "weight_norm": 3.0}],
            "attitude": []}
    assert _ink(plots.plot_convergence(hist, tmp_path / "c.png", "c")) > 0.02
    assert _ink(plots.plot_convergence({}, tmp_path / "none.png", "none")) > 0.0


def test_comparison_and_telemetry(tmp_path, series):
    worse = TrackingSeries(series.t_s, series.t_boot_s, series.p_ref_ned_m + 5 * series.e_pos_ned_m, series.p_ref_ned_m)
    stats = tuple(error_stats(s.t_s, s.e_pos_ned_m, 5.0, ("north", "east", "down")) for s in (series, worse))
    assert isinstance(stats[0], ErrorStats)
    c = plots.plot_comparison((series, worse), stats, tmp_path / "cmp.png", "cmp", ("learned", "PD"))
    t = plots.plot_telemetry(series.t_s, series.p_ned_m, None, None, tmp_path / "tel.png", "tel")
    assert _ink(c) > 0.02 and _ink(t) > 0.02
