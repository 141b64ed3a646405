"""``ddpi-mav train --smooth-hz`` on a log of the stub with sensor noise (real stub, collect and train processes)."""

import subprocess
import sys
from pathlib import Path

import pytest

from ddpi_mav.learn.laws import ControlLaws
from tools.quad_pipeline import COLLECT, flight

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.timeout(200)
#: the noise of the issue: 2 mm, 1 cm/s, 1 mrad, 5 mrad/s (1-sigma, white, on every published sample)
NOISE = {"noise_pos_m": 0.002, "noise_vel_m_s": 0.01, "noise_att_rad": 0.001, "noise_rate_rad_s": 0.005}


def train(log, out, *extra):
    return subprocess.run([sys.executable, "-m", "ddpi_mav.cli", "train", str(log), "-o", str(out), "--loop", "position",
                           "--compare-stub", *extra], cwd=ROOT, capture_output=True, text=True, timeout=120)


@pytest.fixture(scope="module")
def noisy_log(tmp_path_factory):
    d = tmp_path_factory.mktemp("noisy")
    config = d / "noisy.toml"
    config.write_text("[vehicle]\n" + "".join(f"{k} = {v!r}\n" for k, v in NOISE.items()))
    # 30 s with large position exploration (the default 0.02 m/s^2 is below this noise in the loop's band)
    return flight("collect", d / "noisy.mcap", "autopilot", 30.0, [*COLLECT["autopilot"], "--explore-pos-amp-m-s2", "0.35"],
                  config, timeout_s=150)


def test_smoothing_trains_the_position_loop_on_a_noisy_log(noisy_log, tmp_path):
    raw = train(noisy_log, tmp_path / "raw.json")
    assert raw.returncode == 1 and "position loop:" in raw.stderr  # refused without smoothing
    res = train(noisy_log, tmp_path / "laws.json", "--smooth-hz", "5")
    assert res.returncode == 0, res.stderr
    law = ControlLaws.load(tmp_path / "laws.json").position
    assert law.converged and law.iterations <= 8
    assert law.settings["smooth_hz"] == 5.0
    assert law.diagnostics["model_comparison"]["relative_error"] < 5e-2
