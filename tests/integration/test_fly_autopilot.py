"""``fly --policy autopilot``: the reference streamed as SET_POSITION_TARGET_LOCAL_NED and tracked by the stub's
own position controller (lockstep), logged like every other flight (set-points, link statistics, progress), and
read by ``report`` as a flight and as a baseline."""

from __future__ import annotations

import asyncio

import numpy as np
import pytest

from ddpi_mav import cli
from ddpi_mav.errors import LogFormatError
from ddpi_mav.flightlog import read_flight_log
from ddpi_mav.offboard.flight import fly
from ddpi_mav.offboard.plan import StreamConfig
from ddpi_mav.offboard.position_target import AutopilotPolicy
from ddpi_mav.offboard.safety import StopReason
from ddpi_mav.quad.reference import Spiral
from ddpi_mav.dataset.flight_data import flight_data
from ddpi_mav.report import report
from ddpi_mav.report.metrics import comparison, flight_metrics
from test_fly_support import StubProcess, check_link_records, free_udp_port, tracking_error_from_log

TRACK_S = 4.0
HANG_S = 240  # a bound against a hang: a lockstep flight goes as fast as the machine closes the loop
pytestmark = pytest.mark.timeout(HANG_S + 60)
CLIMB_SPEED_M_S = 2.0


@pytest.fixture(scope="module")
def flown(tmp_path_factory):
    out, port, progress = tmp_path_factory.mktemp("autopilot") / "autopilot.mcap", free_udp_port(), []
    # progress on every set-point: what it reports then depends on vehicle time only, not on how many set-points
    # a lockstep flight closes per 20 ms of wall time (a fast machine flies the 1 s prestream in less than that)
    config = StreamConfig(progress_period_wall_s=0.0, climb_speed_m_s=CLIMB_SPEED_M_S)
    with StubProcess(port, lockstep=True):
        result = asyncio.run(asyncio.wait_for(fly(
            f"udpin://127.0.0.1:{port}", AutopilotPolicy("pva"), Spiral(origin_ned_m=(0, 0, -1.5)), TRACK_S,
            str(out), config=config, progress=progress.append, heartbeat_timeout_s=5.0), HANG_S))
    return result, out, progress


def test_the_stub_position_controller_tracks_the_spiral(flown):
    result, out, _ = flown
    assert result.stop_reason is StopReason.DURATION_ELAPSED, result.detail
    t, err = tracking_error_from_log(out)
    rms = float(np.sqrt(np.mean(err[t > 2.5] ** 2)))
    print(f"\nautopilot pva on the ideal stub: RMS after 2.5 s {rms * 1e3:.1f} mm (max {err[t > 2.5].max() * 1e3:.1f} mm)")
    assert np.isfinite(rms) and rms < 0.1  # 56 mm measured: the lag of PX4's D term on the measured acceleration


def test_setpoints_are_the_reference_as_position_targets(flown):
    _, out, _ = flown
    log = read_flight_log(out)
    sp, ref = log.topic("/ddpi/setpoint"), log.topic("/ddpi/reference")
    assert set(sp["kind"]) == {"position"} and len(sp) == len(ref) > 500
    for name in ("p_ned_m", "v_ned_m_s", "a_ned_m_s2"):
        np.testing.assert_allclose(sp[name], ref[name], atol=1e-9)
    np.testing.assert_allclose(sp["yaw_rad"], ref["yaw_d_rad"])
    inner = log.metadata["ddpi"]["inner"]
    assert "SET_POSITION_TARGET_LOCAL_NED" in inner and '"position"' in inner
    # the vehicle flew on them: its POSITION_TARGET_LOCAL_NED reports positions that were sent
    echo = log.topic("/vehicle/position_target_local_ned")
    sent = sp["p_ned_m"][:, None, :]
    reported = np.column_stack([echo["x"], echo["y"], echo["z"]])[None, :, :]
    assert np.min(np.abs(sent - reported).max(axis=2), axis=0).max() < 1e-5


def test_the_flight_log_records_link_statistics(flown):
    _, out, _ = flown
    log = read_flight_log(out)
    check_link_records(log)  # a first one, one a second of wall time, a last one: however fast the flight went
    link = log.topic("/ddpi/link")
    assert link["received"][-1] > 1000 and link["lost"][-1] == 0 and link["logged"][-1] > 1000


def test_progress_reports_the_time_into_each_phase(flown):
    _, _, progress = flown
    by_phase = {phase: [p.elapsed_s for p in progress if p.phase == phase] for phase in ("prestream", "climb", "track")}
    assert max(by_phase["prestream"]) > 0.9  # 1 s of prestream, reported at every 10 ms set-point
    climb = np.array(by_phase["climb"])
    assert climb.max() > 1.0 and np.all(np.diff(climb) >= 0)  # the climb lasts about 1.6 s here
    assert max(by_phase["track"]) > TRACK_S - 0.1


def test_report_reads_it_as_flight_and_as_baseline(flown):
    """The report's metrics and labels (its figures are the same code for every log, tested elsewhere)."""
    _, out, _ = flown
    log = read_flight_log(out)
    m = flight_metrics(log, settle_s=2.5)
    assert report._label(log, m) == "autopilot" and m.inner == "position" and m.stop_reason == "DURATION_ELAPSED"
    assert 0 < m.position_m.rms_norm < 0.1 and m.timing["setpoints"] == len(log.topic("/ddpi/setpoint"))
    assert comparison(m, flight_metrics(log, settle_s=2.5))["rms_ratio"] == pytest.approx(1.0)


def test_policy_autopilot_with_torque_inner_loop_is_a_usage_error(tmp_path, capsys):
    code = cli.main(["fly", "--policy", "autopilot", "--inner", "torque", "-o", str(tmp_path / "x.mcap")])
    assert code == 2 and "--inner torque does not apply" in capsys.readouterr().err
    assert not (tmp_path / "x.mcap").exists()


def test_train_refuses_it(flown):
    _, out, _ = flown
    with pytest.raises(LogFormatError, match="position targets only"):  # one line from the CLI, exit 1
        flight_data(read_flight_log(out))
