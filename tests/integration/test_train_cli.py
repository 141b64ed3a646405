"""``ddpi-mav train`` on real logs: real stub and collect processes on loopback, real MCAP files."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ddpi_mav.flightlog import FlightLogWriter
from ddpi_mav.learn.laws import ControlLaws
from ddpi_mav.link.codec import MavlinkCodec
from tools.quad_pipeline import COLLECT, flight

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.timeout(300)


def cli(*args, timeout=120):
    return subprocess.run([sys.executable, "-m", "ddpi_mav.cli", *map(str, args)], cwd=ROOT, capture_output=True,
                          text=True, timeout=timeout)


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    d = tmp_path_factory.mktemp("train")
    return {"torque": flight("collect", d / "torque.mcap", "torque", 15.0, COLLECT["torque"], None, timeout_s=200),
            # 8 s is short: larger position exploration than the default identifies the position loop in it
            "autopilot": flight("collect", d / "ap.mcap", "autopilot", 8.0,
                                [*COLLECT["autopilot"], "--explore-pos-amp-m-s2", "0.35"], None, timeout_s=200),
            "quiet": flight("collect", d / "quiet.mcap", "autopilot", 6.0, ["--explore-pos-amp-m-s2", "0"], None, timeout_s=200)}


def test_both_loops_from_a_torque_log_with_the_model_yardstick(logs, tmp_path):
    out = tmp_path / "laws.json"
    res = cli("train", logs["torque"], "-o", out, "--compare-stub")
    assert res.returncode == 0, res.stderr
    # the convergence table per loop was printed as it ran, with the diagnostics
    assert "iter  weight change" in res.stdout and "rank" in res.stdout and "condition" in res.stdout
    laws = ControlLaws.load(out)
    pos, att = laws.position, laws.attitude
    assert pos.converged and att.converged
    assert abs(pos.hover_thrust - 0.500339) < 1e-4  # estimated from the data, no model
    assert pos.diagnostics["model_comparison"]["relative_error"] < 1e-2
    assert att.diagnostics["model_comparison"]["relative_error"] < 5e-2
    # the position law flies u_p = -K e + feed-forward along the reference velocity; no absolute position term
    X = np.zeros(12)
    X[6] = X[8] = X[10] = 100.0  # far-away reference positions
    np.testing.assert_allclose(pos.act(X), 0.0, atol=1e-12)
    data = json.loads(out.read_text())
    assert data["format"] == "ddpi-mav/laws" and data["position"]["logs"][0]["sha256"]


def test_a_log_without_torque_trains_position_and_names_the_missing_thing(logs, tmp_path):
    px4 = tmp_path / "px4.toml"
    px4.write_text('profile = "px4"\n')
    res = cli("train", logs["autopilot"], "-o", tmp_path / "l.json", "--compare-stub", px4)
    assert res.returncode == 0, res.stderr
    assert "attitude loop: no torque data" in res.stderr
    # the ideal stub's inner loop is fast: the realised formulation, whose yardstick is the double integrator
    assert "the lagged-plant yardstick is for the commanded formulation" in res.stdout
    laws = ControlLaws.load(tmp_path / "l.json")
    assert laws.attitude is None and laws.position.converged
    only = cli("train", logs["autopilot"], "-o", tmp_path / "a.json", "--loop", "attitude")
    assert only.returncode == 1 and not (tmp_path / "a.json").exists()
    assert only.stderr.strip().splitlines()[-1].startswith("ddpi-mav train: error: attitude loop: no torque data")


def test_a_log_without_exploration_is_refused_not_fitted(logs, tmp_path):
    res = cli("train", logs["quiet"], "-o", tmp_path / "q.json", "--loop", "position")
    line = _one_line_error(res)  # the trainer's rank test or the realised-input test, whichever trips first
    assert line.startswith("ddpi-mav train: error: position loop:") and "exploration" in line
    assert not (tmp_path / "q.json").exists()


def test_several_logs_combine(logs, tmp_path):
    res = cli("train", logs["autopilot"], logs["torque"], "-o", tmp_path / "c.json", "--loop", "position")
    assert res.returncode == 0, res.stderr
    law = ControlLaws.load(tmp_path / "c.json").position
    assert law.diagnostics["trajectories"] == 2 and len(law.logs) == 2


def test_a_value_that_is_not_positive_definite_is_refused():
    from ddpi_mav.training.checks import check_value
    from ddpi_mav.errors import InsufficientExcitationError
    from ddpi_mav.training.approximators import basis_exponents

    crit = basis_exponents([4, 5], (2,), 12)  # e_psi^2, e_psi e_psidot, e_psidot^2
    check_value(crit, np.array([33.9, 3.53, 0.2]), [4, 5], ["e_psi", "e_psidot"], "")  # the ARE's P: fine
    with pytest.raises(InsufficientExcitationError, match="not positive definite"):
        check_value(crit, np.array([-13.5, 0.1, -0.01]), [4, 5], ["e_psi", "e_psidot"], "attitude/yaw: ")


def _one_line_error(res):
    lines = res.stderr.strip().splitlines()
    assert res.returncode == 1 and len(lines) == 1 and "Traceback" not in res.stderr, res.stderr
    return lines[0]


def test_truncated_log_other_vehicle_and_bad_laws_are_one_line_errors(logs, tmp_path):
    cut = tmp_path / "cut.mcap"
    raw = Path(logs["torque"]).read_bytes()
    cut.write_bytes(raw[: len(raw) // 2])
    assert "truncated" in _one_line_error(cli("train", cut, "-o", tmp_path / "x.json"))
    plane = tmp_path / "plane.mcap"
    with FlightLogWriter(plane) as log:
        log.write_mavlink(MavlinkCodec().mav.heartbeat_encode(1, 12, 129, 0, 4, 3), 1_000_000_000)
    assert "not a multicopter" in _one_line_error(cli("train", plane, "-o", tmp_path / "x.json"))
    bad = tmp_path / "bad.json"
    good = ControlLaws.load(_trained(logs, tmp_path)).to_dict()
    for mutate, words in ((lambda d: d.update(version=99), "unsupported laws version"),
                          (lambda d: d["position"]["actor"].update(weights=[[0.0]]), "inconsistent shapes")):
        d = json.loads(json.dumps(good))
        mutate(d)
        bad.write_text(json.dumps(d))
        assert words in _one_line_error(cli("fly", "--laws", bad, "-o", tmp_path / "f.mcap", "--connect", "udpin://127.0.0.1:0"))
    assert "usage" in cli("train", "-o", tmp_path / "x.json").stderr  # no log given: argparse, exit 2


def _trained(logs, tmp_path):
    out = tmp_path / "ok.json"
    assert cli("train", logs["autopilot"], "-o", out).returncode == 0
    return out
