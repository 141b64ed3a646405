"""Reduced end-to-end runs of tools/quad_pipeline.py and tools/quad_lambda_study.py (structure and sanity).

The full acceptance figures come from ``python tools/quad_pipeline.py`` (60 s collects, 30 s flights,
nominal and heavy vehicle); these runs are short so the suite stays fast.
"""

import math

import pytest

from tools import quad_lambda_study, quad_pipeline

pytestmark = pytest.mark.timeout(300)


def test_pipeline_torque_mode_learned_cascade_flies_and_lambda_study(tmp_path):
    out = quad_pipeline.run(collect_s=20.0, fly_s=8.0, vehicles=("nominal",), inners=("torque",), work_dir=str(tmp_path))
    nominal = out["nominal"]
    train = nominal["train"]["combined"]
    assert train["position"]["converged"] and train["attitude"]["converged"]
    assert train["position"]["gain_error"] < 1e-2
    fly = nominal["fly"]["torque"]
    assert 0 < fly["learned"]["position_rms_m"] < 0.05 and math.isfinite(fly["ratio"])
    assert fly["learned"]["attitude_rms_rad"] < fly["pd"]["attitude_rms_rad"]  # the learned inner loop is tighter
    assert set(nominal["checks"]) >= {"torque: learned RMS <= 5 cm", "position gains within 1e-2 of the ARE"}
    assert (tmp_path / "nominal_laws.json").exists()
    # the lambda study on the same log: the tracking error grows with lambda, flown and on the model
    # 8 s flights as in the pipeline above (15 s measured the same: flown RMS 0.96 vs 4.56 mm; 8 s: 1.01 vs 4.18 mm)
    out = quad_lambda_study.run(lambdas=(0.01, 1.0), inner="torque", fly_s=8.0, work_dir=str(tmp_path / "lambda"),
                                log=str(tmp_path / "nominal_collect_torque.mcap"))
    rows = out["rows"]
    assert [r["lambda"] for r in rows] == [0.01, 1.0]
    assert rows[1]["model_position_rms_m"] > 2 * rows[0]["model_position_rms_m"]
    assert out["grows"] and rows[1]["position_rms_m"] > rows[0]["position_rms_m"]
