"""The benchmark and the lambda study run end to end at small sizes (figures are sane, not timed)."""

import numpy as np

from tools import bench_train, lambda_study


def test_bench_run_small():
    r = bench_train.run(duration_s=20.0, rate_hz=100.0, short_duration_s=10.0, iv=False)
    assert r["samples"] == 2001 and r["short_samples"] == 1001
    assert r["unknowns"] == 78 + 36 and r["rank"] < r["unknowns"]  # one reference: not all identifiable
    assert r["converged"] and r["feedback_gain_error"] < 1e-3
    for key in ("fit_s", "per_iteration_s", "short_per_iteration_s", "naive_fit_s", "ratio", "ratio_cpu", "peak_traced_mb"):
        assert np.isfinite(r[key]) and r[key] > 0
    # the straightforward fit solves the same problem: the same answer to 1e-6 (largest entry)
    assert r["naive_weight_difference"] < 1e-6 and r["naive_gain_difference"] < 1e-6
    assert r["naive_critic_difference"] < 1e-6
    assert r["peak_traced_mb"] < 500


def test_bench_iv_figures_small():
    traj = bench_train.make_data(20.0, 50.0)
    short = bench_train.Trajectory(traj.t[:751], traj.X[:751], traj.u[:750])
    r = bench_train.iv_figures(traj, short, 50.0, window_samples=10)
    # noise-free: the trapezoid's O(h^2) at 50 Hz (1.3e-3 measured; the 250 Hz bench gives 1.8e-6)
    assert r["iv_windows"] == 1001 - 1 - 10 - 11 + 1 and r["iv_feedback_gain_error"] < 3e-3
    for key in ("iv_fit_s", "iv_per_iteration_s", "iv_short_fit_s", "iv_short_per_iteration_s"):
        assert np.isfinite(r[key]) and r[key] > 0


def test_lambda_study_error_grows_with_lambda():
    r = lambda_study.run(lambdas=(0.01, 0.5), duration_s=10.0, rate_hz=200.0)
    rows = r["rows"]
    assert [row["lambda"] for row in rows] == [0.01, 0.5]
    assert rows[0]["e1_bound_model"] < rows[1]["e1_bound_model"]
    for row in rows:
        assert row["converged"] and row["K_error"] < 1e-4
        assert abs(row["e1_bound_learned"] - row["e1_bound_model"]) < 0.05 * row["e1_bound_model"]
    table = lambda_study.format_table(r)
    assert len(table) == 2 + len(rows) and "lambda" in table[1]
