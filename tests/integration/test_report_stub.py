"""`ddpi-mav report` on a log `ddpi-mav record` wrote from the real stub (no reference: telemetry figures)."""

import json

import numpy as np
from matplotlib.image import imread

from ddpi_mav.cli import main
from ddpi_mav.flightlog import read_flight_log
from sitl_stub.server import StubConfig, StubServer


def test_report_on_a_recorded_stub_log(tmp_path, capsys):
    log_path, out = tmp_path / "record.mcap", tmp_path / "report"
    with StubServer(StubConfig(bind=("127.0.0.1", 0), gcs=None, speed=5.0)) as stub:
        stub.start()
        assert main(["record", "--connect", f"udpout://127.0.0.1:{stub.address[1]}", "-o", str(log_path),
                     "--duration-s", "2"]) == 0
    log = read_flight_log(log_path)
    assert len(log.topic("/vehicle/local_position")) > 10 and "/ddpi/reference" not in log.topics
    assert main(["report", str(log_path), "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "note: no /ddpi/reference" in printed
    assert sorted(p.name for p in out.glob("*.png")) == ["telemetry.png", "trajectory_3d.png"]
    for png in out.glob("*.png"):
        assert np.mean(imread(png)[..., :3].min(axis=2) < 0.9) > 0.02
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["flight"]["position_m"] is None and metrics["flight"]["command"] == "record"
