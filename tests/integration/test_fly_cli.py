"""``ddpi-mav fly`` / ``collect`` command lines: bad inputs fail in one line before anything arms,
and ``fly --laws`` flies a laws file (here laws equal to the PD, so the result is known)."""

from __future__ import annotations

import asyncio
import json
import re
import sys
from pathlib import Path

import numpy as np
import pytest

from ddpi_mav import cli
from ddpi_mav.flightlog import read_flight_log
from test_fly_support import StubProcess, free_udp_port, observe_vehicle, run_cli, tracking_error_from_log

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "unit" / "quad"))
from test_behaviour import pd_equivalent_laws  # noqa: E402


@pytest.mark.parametrize("command", ["collect", "fly"])
@pytest.mark.parametrize("bad, message", [
    (["--trajectory", "loop"], "invalid choice: 'loop'"),
    (["--duration-s", "-3"], "must be > 0"),
    (["--tilt-max-deg", "95"], "tilt limit must be in (0, 90]"),
    (["--setpoint-rate-hz", "0"], "set-point rate"),
    (["--connect", "sctp:1.2.3.4:5"], "unknown connection URL scheme"),
])
def test_usage_errors_are_one_line_and_exit_2(command, bad, message, tmp_path, capsys):
    extra = ["--policy", "pd"] if command == "fly" else []
    with pytest.raises(SystemExit) as exit_info:
        cli.main([command, *extra, "-o", str(tmp_path / "x.mcap"), *bad])
    assert exit_info.value.code == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and lines[0].startswith(f"ddpi-mav {command}: error:")
    assert not (tmp_path / "x.mcap").exists()


def test_unreachable_vehicle_and_bad_laws_file_exit_1_in_one_line(tmp_path):
    port = free_udp_port()
    result = run_cli("fly", "--policy", "pd", "-o", str(tmp_path / "x.mcap"), "--connect", f"udpin://127.0.0.1:{port}",
                     "--heartbeat-timeout-s", "0.5", timeout=30)
    assert result.returncode == 1
    assert result.stderr.strip().count("\n") == 0 and "no autopilot heartbeat" in result.stderr
    bad_laws = tmp_path / "laws.json"
    bad_laws.write_text('{"format": "something-else"}')
    result = run_cli("fly", "--laws", str(bad_laws), "-o", str(tmp_path / "x.mcap"), timeout=30)
    assert result.returncode == 1 and "unknown format" in result.stderr
    assert result.stderr.strip().count("\n") == 0


def test_bad_input_with_a_live_vehicle_does_not_arm_it(tmp_path):
    port = free_udp_port()
    with StubProcess(port, lockstep=False, speed=1.0) as stub:
        result = run_cli("collect", "--connect", f"udpin://127.0.0.1:{port}", "-o", str(tmp_path / "x.mcap"),
                         "--tilt-max-deg", "120", timeout=30)
        seen = asyncio.run(observe_vehicle(stub.port, seconds=0.2, lockstep=False))
    assert result.returncode == 2 and seen["armed"] is False


@pytest.mark.timeout(300)
def test_fly_laws_file_on_the_spiral(tmp_path):
    laws_path = pd_equivalent_laws(hover=0.5003).save(tmp_path / "laws.json")
    out, port = tmp_path / "fly.mcap", free_udp_port()
    with StubProcess(port, lockstep=True):
        result = run_cli("fly", "--connect", f"udpin://127.0.0.1:{port}", "--laws", str(laws_path),
                         "--trajectory", "spiral", "--duration-s", "8", "-o", str(out), timeout=240)  # a hang bound
    assert result.returncode == 0, result.stderr
    # progress while flying: the first line comes with the first set-point; the next ones once a second of wall
    # time, which a lockstep flight of 11 s of vehicle time may not last on a fast machine (phases: test_fly_autopilot)
    assert re.search(r"^\[prestream\] t +\d+\.\d s +(\d+\.\d|nan) Hz$", result.stderr, re.M), result.stderr
    log = read_flight_log(out)
    meta = log.metadata["ddpi"]
    assert json.loads(meta["behaviour"])["policy"]["kind"] == "learned"
    assert json.loads(meta["behaviour"])["exploration"] == {"position": None, "attitude": None}
    assert "/ddpi/excitation" not in log.topics
    t, err = tracking_error_from_log(out)
    assert np.sqrt(np.mean(err[t > 4.0] ** 2)) < 0.05  # no exploration: tight tracking
