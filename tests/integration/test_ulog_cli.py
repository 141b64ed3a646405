"""`ddpi-mav inspect | report | train` on PX4 ULogs: real files cut, corrupted and filtered from the shared one."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from ddpi_mav.cli import main

ROOT = Path(__file__).resolve().parents[2]
CUT = 3_000_000  # the first ~14 s of the flight: boot, arming, take-off, the switch to OFFBOARD
pytestmark = pytest.mark.timeout(60)


@pytest.fixture(scope="module")
def cut_ulog(px4_sitl_dir, tmp_path_factory) -> Path:
    """A copy of the shared ULog cut mid-message, as a crash would leave it."""
    path = tmp_path_factory.mktemp("ulog") / "cut.ulg"
    path.write_bytes((px4_sitl_dir / "collect_ulog.ulg").read_bytes()[:CUT])
    return path


def _run(capsys, *argv) -> tuple[int, str, str]:
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def test_inspect_lists_every_topic_and_the_cut(cut_ulog):
    proc = subprocess.run([sys.executable, "-m", "ddpi_mav.cli", "inspect", str(cut_ulog), "--json"], cwd=ROOT,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    s = json.loads(proc.stdout)
    assert s["truncated"] is True and 0 < s["dropped_bytes"] < 70_000
    topics = s["topics"]
    assert "/px4/ekf2_timestamps" in topics and "/px4/telemetry_status/3" in topics  # every topic, every instance
    assert topics["/px4/vehicle_local_position"]["rate_hz"] == pytest.approx(125.0, rel=0.02)
    assert topics["/vehicle/local_position"]["count"] == topics["/px4/vehicle_local_position"]["count"]
    assert s["metadata"]["ulog"]["sys_name"] == "PX4"


def test_report_from_a_ulog_alone(cut_ulog, tmp_path, capsys):
    rc, out, err = _run(capsys, "report", cut_ulog, "-o", tmp_path / "rep")
    assert rc == 0, err
    metrics = json.loads((tmp_path / "rep" / "metrics.json").read_text())
    px4 = metrics["px4"]
    assert set(px4["modes_s"]) >= {"HOLD"} and px4["estimate_vs_truth"]["position_m"]["samples"] > 10
    assert "Armed time per mode" in out and "EKF2 estimate - ground truth" in out
    assert "What PX4 logged" in (tmp_path / "rep" / "report.md").read_text()


def test_train_refuses_a_ulog_alone_with_what_it_holds(cut_ulog, tmp_path, capsys):
    rc, _out, err = _run(capsys, "train", cut_ulog, "-o", tmp_path / "laws.json")
    assert rc == 1 and len(err.strip().splitlines()) == 1
    assert "a ULog alone does not train" in err and "vehicle_local_position samples (125 Hz)" in err
    assert not (tmp_path / "laws.json").exists()


def _corrupt(src: Path, dst: Path) -> Path:
    data = bytearray(src.read_bytes())
    data[CUT // 2:CUT // 2 + 4096] = b"\xff" * 4096
    dst.write_bytes(bytes(data))
    return dst


def _topics_only(src: Path, dst: Path, names: list[str]) -> Path:
    from pyulog import ULog

    ULog(str(src), names).write_ulog(str(dst))
    return dst


@pytest.mark.parametrize("command", ["inspect", "report", "train"])
@pytest.mark.parametrize("case, needle", [
    ("corrupt", "the ULog is corrupt at byte"),
    ("cut_in_definitions", "cut short at byte"),
    ("not_a_ulog", "is not an MCAP file or a ULog"),
    ("status_only", "has no vehicle_attitude or vehicle_local_position (it logged: vehicle_status)"),
])
def test_bad_ulogs_one_line_exit_1(cut_ulog, tmp_path, capsys, command, case, needle):
    path = tmp_path / f"{case}.ulg"
    if case == "corrupt":
        _corrupt(cut_ulog, path)
    elif case == "cut_in_definitions":
        path.write_bytes(cut_ulog.read_bytes()[:2000])
    elif case == "not_a_ulog":
        path.write_bytes(b"\x00" * 1000)
    else:
        _topics_only(cut_ulog, path, ["vehicle_status"])
    extra = {"inspect": [], "report": ["-o", tmp_path / "rep"], "train": ["-o", tmp_path / "laws.json"]}[command]
    rc, _out, err = _run(capsys, command, path, *extra)
    if command == "inspect" and case == "status_only":
        assert rc == 0  # inspect summarises any ULog, whatever it logged
        return
    assert rc == 1 and len(err.strip().splitlines()) == 1 and needle in err, err


def _companion_log(ulog_path: Path, dst: Path, roll_bias: float = 0.0) -> Path:
    """An MCAP log holding PX4's ATTITUDE stream of the flight in ``ulog_path`` (real MAVLink frames)."""
    from ddpi_mav.flightlog import FlightLogWriter
    from ddpi_mav.flightlog.ulog import read_ulog
    from ddpi_mav.link.codec import MavlinkCodec

    att = read_ulog(ulog_path).topics["/vehicle/attitude"]
    ap, gcs = MavlinkCodec(1, 1), MavlinkCodec()
    with FlightLogWriter(dst, {"connection": "udpin://127.0.0.1:14540"}) as log:
        for k in range(0, len(att), 2):
            ms = int(att["time_boot_ms"][k])
            angles = [float(att[n][k]) for n in ("roll", "pitch", "yaw", "rollspeed", "pitchspeed", "yawspeed")]
            angles[0] += roll_bias
            (m,) = gcs.feed(ap.encode(ap.mav.attitude_encode(ms, *angles)))
            log.write_mavlink(m, 1_700_000_000_000_000_000 + ms * 1_000_000 + 3_000_000)
    return dst


def test_training_pairs_a_ulog_with_the_mcap_of_its_flight_only(cut_ulog, tmp_path):
    from ddpi_mav.errors import DataError
    from ddpi_mav.flightlog import load_training_logs

    same = _companion_log(cut_ulog, tmp_path / "same.mcap")
    other = _companion_log(cut_ulog, tmp_path / "other.mcap", roll_bias=0.1)
    notes: list[str] = []
    logs = load_training_logs([cut_ulog, other, same], notes.append)
    assert [str(log.path) for log in logs] == [str(other), f"{same}+{cut_ulog}"]
    assert "clock offset +0.000 ms" in notes[0] and "/vehicle/attitude from the ULog (1919 vs 960)" in notes[1]
    merged = logs[1]
    assert merged.truncated and merged.topics["/vehicle/heartbeat"].message_encoding == "ulog"
    assert not any("groundtruth" in name for name in merged.topics)  # nothing that trains reads ground truth
    with pytest.raises(DataError, match=r"no MCAP log given is of this flight \(.*other.mcap: attitude differs by 0.05"):
        load_training_logs([cut_ulog, other])
