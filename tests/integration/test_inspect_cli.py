"""`ddpi-mav inspect` on real logs: finished, truncated (kill -9 style cut) and with --json."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from ddpi_mav.flightlog import FlightLogWriter
from ddpi_mav.link.codec import MavlinkCodec

ROOT = Path(__file__).resolve().parents[2]
T0 = 1_700_000_000_000_000_000
pytestmark = pytest.mark.timeout(60)


def _make_log(path, gap_at=None):
    ap, gcs = MavlinkCodec(1, 1), MavlinkCodec()
    with FlightLogWriter(path, {"connection": "udpin://127.0.0.1:14540"}, chunk_size=8192) as log:
        for i in range(2000):
            ms = i * 10 + (500 if gap_at is not None and i >= gap_at else 0)
            for frame in (ap.encode(ap.mav.attitude_encode(ms, 0, 0, 0, 0, 0, 0)),):
                (m,) = gcs.feed(frame)
                log.write_mavlink(m, T0 + ms * 1_000_000)
        log.write("/ddpi/link", {"t_boot_s": 20.0, "received": 2000, "lost": 20, "duplicates": 1,
                                 "reordered": 2, "bad_frames": 3}, T0 + 20_000_000_000)


def _inspect(*args):
    return subprocess.run([sys.executable, "-m", "ddpi_mav.cli", "inspect", *map(str, args)], cwd=ROOT,
                          capture_output=True, text=True, timeout=30)


def test_json_summary(tmp_path):
    path = tmp_path / "a.mcap"
    _make_log(path, gap_at=1000)
    proc = _inspect(path, "--json")
    assert proc.returncode == 0, proc.stderr
    s = json.loads(proc.stdout)
    att = s["topics"]["/vehicle/attitude"]
    assert att["count"] == 2000 and att["clock"] == "vehicle" and att["non_monotonic"] == 0
    assert att["gaps"] == 1 and att["max_gap_s"] == pytest.approx(0.51)
    assert att["rate_hz"] == pytest.approx(1999 / 20.49, rel=1e-6)
    assert s["link"]["lost"] == 20 and s["link"]["loss_pct"] == pytest.approx(100 * 20 / 2020)
    assert s["metadata"]["ddpi"]["connection"] == "udpin://127.0.0.1:14540"
    assert s["truncated"] is False and s["messages"] == 2001


def test_text_summary_of_a_truncated_log(tmp_path):
    path = tmp_path / "a.mcap"
    _make_log(path)
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 2 // 3])
    proc = _inspect(cut)
    assert proc.returncode == 0, proc.stderr
    assert "TRUNCATED" in proc.stdout and "bytes dropped" in proc.stdout
    line = next(x for x in proc.stdout.splitlines() if x.startswith("/vehicle/attitude"))
    count = int(line.split()[1])
    assert 1000 < count < 2000
