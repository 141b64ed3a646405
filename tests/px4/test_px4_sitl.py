"""The real-PX4 tier: PX4 v1.14 SITL (SIH, default airframe) driven through the real ``ddpi-mav`` CLI.

One PX4 serves the module (the torque refusal on the ground, then collect -> train -> fly); the ready-to-arm
test boots its own, one that is not ready to arm for its first ~40 s.
Figures are the ``ddpi-mav report`` ones: RMS of |p - p_ref| on the vehicle clock after 5 s of tracking.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from ddpi_mav.flightlog import read_flight_log
from ddpi_mav.report.metrics import flight_metrics
from px4_tier import PARAMS, SPEED, worker_instances
from tools.px4_sitl import ARMABLE, LINK_LOSS_S, px4_process

pytestmark = pytest.mark.timeout(900)
ROOT = Path(__file__).resolve().parents[2]
COLLECT_S = 60.0  # collect's default: the length PX4_MEASURED.md trained on (0.108 m learned vs 0.561 m PD)
FLY_S = 20.0  # 15 s of spiral (1.2 turns) after the 5 s settle time
#: PX4 marks its GPS healthy (and passes its pre-arm checks) only after this long (default 10 s: ready at ~8 s)
GPS_HEALTH_WAIT = {"EKF2_REQ_GPS_H": 40}
#: long enough for PX4 to publish its first position (the wait before it gets the ready timeout too), far
#: shorter than the 40 s of GPS health that GPS_HEALTH_WAIT asks for before PX4 passes its pre-arm checks
READY_TIMEOUT_S = 15
NOT_READY = f"ddpi-mav collect: error: flight stopped early: NOT_READY: not ready to arm after {READY_TIMEOUT_S} s"


def ddpi_mav(*args: str | Path, timeout_s: float = 600.0) -> subprocess.CompletedProcess:
    """The real ``ddpi-mav`` CLI in a subprocess: exit code, stdout and stderr."""
    return subprocess.run([sys.executable, "-m", "ddpi_mav.cli", *map(str, args)], cwd=ROOT, capture_output=True,
                          text=True, timeout=timeout_s)


def flight(command: str, px4, *flags: str | Path | float) -> subprocess.CompletedProcess:
    """``collect`` or ``fly`` against ``px4`` with its flags, quiet, with the SITL watchdog (LINK_LOSS_S)."""
    return ddpi_mav(command, "--connect", px4.url, *flags, "--link-loss-s", LINK_LOSS_S, "--quiet")


def last_line(text: str) -> str:
    lines = text.strip().splitlines()
    return lines[-1] if lines else ""


def events(log: Path) -> list[str]:
    return [str(e) for e in read_flight_log(log).topic("/ddpi/event")["event"]]


def test_collect_before_px4_is_ready_waits_then_flies_or_stops_not_ready(px4_sitl, tmp_path):
    """A fresh PX4 still waiting for GPS health (EKF2_REQ_GPS_H, as a real vehicle waits for a fix): with a 15 s
    ready timeout collect stops NOT_READY in one line (exit 1, nothing armed); with the default (60 s) it waits
    for PX4's SYS_STATUS PREARM_CHECK bit, then arms once and flies."""
    early, waited = tmp_path / "early.mcap", tmp_path / "waited.mcap"
    with px4_process(px4_sitl, worker_instances(), tmp_path, speed=SPEED, params={**PARAMS, **GPS_HEALTH_WAIT}) as px4:
        refused = flight("collect", px4, "--inner", "autopilot", "--ready-timeout-s", READY_TIMEOUT_S, "-o", early)
        ready_before = ARMABLE in px4.console()
        done = flight("collect", px4, "--inner", "autopilot", "--duration-s", 5, "-o", waited)
    assert not ready_before, f"PX4 passed its pre-arm checks within {READY_TIMEOUT_S} s: {refused.stderr}"
    assert refused.returncode == 1, refused.stderr
    assert last_line(refused.stderr).startswith(NOT_READY) and "Traceback" not in refused.stderr, refused.stderr
    assert "stop: NOT_READY" in refused.stdout and "ARM_REJECTED" not in refused.stdout + refused.stderr
    names = events(early)
    assert "armed" not in names and "waiting_ready" in names and names[-1] == "stop"
    assert done.returncode == 0, done.stderr
    assert "stop: DURATION_ELAPSED" in done.stdout and "ARM_REJECTED" not in done.stdout
    names = events(waited)
    assert names.index("waiting_ready") < names.index("ready") < names.index("armed") < names.index("offboard")


def test_offboard_on_the_torque_path_is_refused_and_the_vehicle_disarmed(px4, tmp_path):
    px4.wait_for(ARMABLE, timeout_s=60)
    log = tmp_path / "torque.mcap"
    done = flight("fly", px4, "--inner", "torque", "--policy", "pd", "--duration-s", 5, "-o", log)
    assert done.returncode == 1, done.stderr
    assert last_line(done.stderr).startswith("ddpi-mav fly: error: flight stopped early: OFFBOARD_REJECTED: ")
    assert "Traceback" not in done.stderr
    ev = read_flight_log(log).topic("/ddpi/event")
    names = [str(e) for e in ev["event"]]
    assert "offboard" not in names and names.index("armed") < names.index("disarmed")
    assert ev["stop_reason"][-1] == "OFFBOARD_REJECTED" and ev["disarm_result"][-1] == "ok"
    console = px4.console()  # PX4's own word on it
    assert console.rindex("Disarmed by external command") > console.rindex("Armed by external command")


@pytest.fixture(scope="module")
def pipeline(px4, tmp_path_factory):
    """collect (defaults, ``--inner autopilot``) -> train --loop position (defaults) -> fly the law and the PD
    on the spiral, on the module's PX4; the logs and the train output."""
    work = tmp_path_factory.mktemp("px4_pipeline")
    px4.wait_for(ARMABLE, timeout_s=60)
    out = {"collect": work / "collect.mcap", "laws": work / "laws.json"}
    out["collect_run"] = flight("collect", px4, "--inner", "autopilot", "--duration-s", COLLECT_S, "-o", out["collect"])
    out["train_run"] = ddpi_mav("train", out["collect"], "-o", out["laws"], "--loop", "position")
    for name, flags in (("learned", ["--laws", out["laws"]]), ("pd", ["--policy", "pd"])):
        out[name] = work / f"{name}.mcap"
        if name == "learned" and out["train_run"].returncode != 0:
            continue
        out[f"{name}_run"] = flight("fly", px4, "--inner", "autopilot", *flags, "--trajectory", "spiral",
                                    "--duration-s", FLY_S, "-o", out[name])
    return out


def test_collect_on_px4_flies_its_full_length(pipeline):
    assert pipeline["collect_run"].returncode == 0, pipeline["collect_run"].stderr
    m = flight_metrics(read_flight_log(pipeline["collect"]))
    print(f"\ncollect: RMS {m.position_m.rms_norm:.3f} m, set-points {m.timing['rate_vehicle_hz']:.1f} Hz")
    assert m.stop_reason == "DURATION_ELAPSED" and m.tracking_s >= COLLECT_S - 0.1


def test_train_on_the_px4_collect_writes_a_position_law(pipeline):
    done = pipeline["train_run"]
    assert done.returncode == 0, done.stderr
    assert "position" in done.stdout and pipeline["laws"].is_file()


def test_the_learned_law_tracks_the_spiral_at_a_third_of_the_pd(pipeline):
    assert pipeline["train_run"].returncode == 0, pipeline["train_run"].stderr
    figures = {}
    for name in ("learned", "pd"):
        assert pipeline[f"{name}_run"].returncode == 0, pipeline[f"{name}_run"].stderr
        m = flight_metrics(read_flight_log(pipeline[name]))
        assert m.stop_reason == "DURATION_ELAPSED"
        figures[name] = (m.position_m.rms_norm, m.timing["rate_vehicle_hz"])
    print(f"\nPX4 x{SPEED:g}, spiral {FLY_S:g} s: learned {figures['learned'][0]:.3f} m "
          f"({figures['learned'][1]:.1f} Hz), PD {figures['pd'][0]:.3f} m ({figures['pd'][1]:.1f} Hz)")
    assert figures["learned"][0] <= figures["pd"][0] / 3
