"""`ddpi-mav report` end to end on MCAP logs written by the real FlightLogWriter."""

import json
import subprocess
import sys

import pytest
from matplotlib.image import imread

from ddpi_mav.cli import main
from tests.unit.report.report_flights import FakeFlight, write_flight, write_laws


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    d = tmp_path_factory.mktemp("logs")
    return {"learned": write_flight(d / "fly_learned.mcap", FakeFlight()),
            "pd": write_flight(d / "fly_pd.mcap", FakeFlight(pos_scale=6.0, att_scale=2.0)),
            "record": write_flight(d / "record.mcap", with_reference=False),
            "laws": write_laws(d / "laws.json")}


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "ddpi_mav.cli", "report", *map(str, args)],
                          capture_output=True, text=True, timeout=60)


def test_full_report_with_baseline_and_laws(logs, tmp_path, capsys):
    out = tmp_path / "rep"
    assert main(["report", str(logs["learned"]), "--baseline", str(logs["pd"]), "--laws", str(logs["laws"]),
                 "-o", str(out), "--labels", "learned", "PD"]) == 0
    printed = capsys.readouterr().out
    assert "learned: RMS position error after 5 s" in printed and "PD: RMS" in printed
    metrics = json.loads((out / "metrics.json").read_text())
    pngs = sorted(p.name for p in out.glob("*.png"))
    assert pngs == ["attitude_error.png", "comparison.png", "convergence.png", "position_error.png",
                    "trajectory_3d.png"]
    assert [f["file"] for f in metrics["figures"]] and all(imread(out / p).size for p in pngs)
    assert metrics["comparison"]["rms_ratio"] == pytest.approx(6.0, rel=1e-3)  # the PD error is 6x the learned
    assert metrics["laws"]["position"]["iterations"] == 4 and metrics["laws"]["attitude"]["iterations"] == 8
    md = (out / "report.md").read_text()
    assert "| RMS position error (norm) [mm] |" in md and "6.0x" in md
    for png in pngs:
        assert f"]({png})" in md


def test_report_on_a_recorded_log_without_reference(logs, tmp_path):
    out = tmp_path / "rec"
    result = _cli(logs["record"], "-o", out)
    assert result.returncode == 0, result.stderr
    assert "note: no /ddpi/reference" in result.stdout
    assert sorted(p.name for p in out.glob("*.png")) == ["telemetry.png", "trajectory_3d.png"]
    assert "No tracking metrics" in (out / "report.md").read_text()


def test_report_without_laws_or_baseline_still_has_tracking_figures(logs, tmp_path, capsys):
    out = tmp_path / "plain"
    assert main(["report", str(logs["pd"]), "-o", str(out)]) == 0
    assert sorted(p.name for p in out.glob("*.png")) == ["attitude_error.png", "position_error.png",
                                                         "trajectory_3d.png"]


@pytest.mark.parametrize("bad", ["pyproject.toml", "missing.mcap"])
def test_non_log_file_is_a_one_line_error(tmp_path, bad):
    path = tmp_path / bad
    if bad == "pyproject.toml":
        path.write_text("[project]\nname = 'x'\n")
    result = _cli(path, "-o", tmp_path / "out")
    assert result.returncode == 1
    assert result.stderr.count("\n") == 1 and result.stderr.startswith("ddpi-mav report: error:")
    assert str(path) in result.stderr and "Traceback" not in result.stderr
    assert not (tmp_path / "out").exists()


def test_bad_laws_file_and_bad_settle_time(logs, tmp_path, capsys):
    bad = tmp_path / "laws.json"
    bad.write_text(json.dumps({"format": "ddpi-mav/laws", "version": 99}))
    assert main(["report", str(logs["pd"]), "--laws", str(bad), "-o", str(tmp_path / "o")]) == 1
    err = capsys.readouterr().err
    assert "unsupported laws version 99" in err and err.count("\n") == 1
    with pytest.raises(SystemExit) as exit_info:
        main(["report", str(logs["pd"]), "--settle-s", "-1", "-o", str(tmp_path / "o")])
    assert exit_info.value.code == 2
