"""``ddpi-mav collect`` against the stub subprocess: the issue's acceptance flight, both inner modes.

20 s on the spiral (lockstep stub): set-points at the requested rate on the vehicle clock,
reference and excitation logged, OFFBOARD reached, RMS position error over the last 10 s below
0.3 m (recomputed here from the logged telemetry), the event log ends with the stop reason, and
the vehicle is then in HOLD and not falling.
"""

from __future__ import annotations

import asyncio
import json

import numpy as np
import pytest

from ddpi_mav.commands import collect as collect_cmd
from ddpi_mav.flightlog import read_flight_log
from ddpi_mav.link.px4_modes import decode_custom_mode
from test_fly_support import (StubProcess, check_link_records, free_udp_port, observe_vehicle, run_cli,
                              tracking_error_from_log)
from tests.unit.flightlog.foxglove_check import check_flight_log

DURATION_S = 20.0
#: bounds against a hang only: a lockstep flight goes as fast as the machine closes the loop (80 s of wall time
#: were not enough for the torque flight with other work on the 2 cores)
HANG_S = 300
pytestmark = pytest.mark.timeout(HANG_S + 60)


@pytest.fixture(scope="module", params=["autopilot", "torque"])
def collected(request, tmp_path_factory):
    """One collect per inner mode; yields (inner, log path, CLI result, what the vehicle did after)."""
    inner = request.param
    out = tmp_path_factory.mktemp(f"collect_{inner}") / "flight.mcap"
    port = free_udp_port()
    with StubProcess(port, lockstep=True) as stub:
        result = run_cli("collect", "--connect", f"udpin://127.0.0.1:{port}", "--trajectory", "spiral",
                         "--duration-s", str(DURATION_S), "-o", str(out), "--inner", inner, "--setpoint-rate-hz", "100",
                         "--seed", "0", "--quiet", timeout=HANG_S)
        after = asyncio.run(observe_vehicle(stub.port, seconds=2.0, lockstep=True))
    return inner, out, result, after


def test_collect_exits_cleanly_and_reports(collected):
    _, out, result, _ = collected
    assert result.returncode == 0, result.stderr
    assert "stop: DURATION_ELAPSED" in result.stdout and "RMS position error" in result.stdout
    assert out.exists()


def test_link_statistics_are_logged_through_the_flight(collected):
    _, out, _, _ = collected
    log = read_flight_log(out)
    # one as logging starts, one a second of wall time, a last one as it ends: counted against the records' wall
    # span, not the flight's DURATION_S of lockstep vehicle time (9 s or 20 s of wall time depending on the machine)
    check_link_records(log)
    link, attitude = log.topic("/ddpi/link"), log.topic("/vehicle/attitude")
    assert link["lost"][-1] == 0 and link["bad_frames"][-1] == 0
    assert link["received"][-1] > len(attitude) and link["logged"][-1] >= len(attitude)


def test_setpoints_at_the_requested_rate_on_the_vehicle_clock(collected):
    inner, out, _, _ = collected
    log = read_flight_log(out)
    assert not log.truncated
    sp = log.topic("/ddpi/setpoint")
    t = sp["t_boot_s"]
    rate = (len(t) - 1) / (t[-1] - t[0])
    print(f"\n{inner}: {len(t)} set-points at {rate:.3f} Hz on the vehicle clock")
    assert rate == pytest.approx(100.0, rel=0.02)
    assert np.all(np.diff(t) > 0)
    assert set(sp["kind"]) == {"attitude" if inner == "autopilot" else "actuator"}
    thrust = sp["thrust"]
    assert np.all((thrust >= 0) & (thrust <= 1))
    if inner == "autopilot":
        q = sp["q_wxyz"]
        np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-9)
        tilt = np.degrees(np.arccos(np.clip(1 - 2 * (q[:, 1] ** 2 + q[:, 2] ** 2), -1, 1)))
        assert tilt.max() <= 35.0 + 1e-6  # the default tilt limit, after saturation
    else:
        assert np.all(np.abs(sp["torque"]) <= 1.0)
    # every set-point carries the host send time, increasing
    assert np.all(np.diff(sp["t_send_ns"]) > 0)


def test_reference_and_excitation_topics_and_metadata(collected):
    inner, out, _, _ = collected
    log = read_flight_log(out)
    ref, exc = log.topic("/ddpi/reference"), log.topic("/ddpi/excitation")
    assert len(ref) == len(log.topic("/ddpi/setpoint"))
    for field in ("p_ned_m", "v_ned_m_s", "a_ned_m_s2", "euler_d_rad", "euler_rate_d_rad_s"):
        assert ref[field].shape == (len(ref), 3) and np.all(np.isfinite(ref[field]))
    loops = set(exc["loop"])
    assert loops == ({"position"} if inner == "autopilot" else {"position", "attitude"})
    pos_exc = exc["value"][exc["loop"] == "position"]
    # m/s^2: the default of the inner mode, a sum of `count` sines of amplitude a, has an RMS of a sqrt(count / 2)
    defaults = collect_cmd.DEFAULTS[inner]
    expected_rms = defaults.rms_m_s2()
    assert 0.7 * expected_rms < np.sqrt(np.mean(pos_exc**2)) < 1.4 * expected_rms
    meta = log.metadata["ddpi"]
    assert json.loads(meta["trajectory"])["reference"]["name"] == "spiral"
    assert json.loads(meta["inner"])["mode"] == inner
    behaviour = json.loads(meta["behaviour"])
    assert behaviour["policy"]["kind"] == "pd" and behaviour["exploration"]["position"]["count"] == defaults.count
    omega = np.asarray(behaviour["exploration"]["position"]["omega_rad_s"])
    assert defaults.band_rad_s[0] <= omega.min() and omega.max() <= defaults.band_rad_s[1]
    # no --hover-thrust given: the PD used the vehicle's MPC_THR_HOVER (the stub's true 0.500339)
    assert json.loads(meta["loops"])["position"]["hover_thrust"] == pytest.approx(0.500339, abs=1e-6)


def test_mode_went_offboard_and_tracking_error_is_small(collected):
    _, out, _, _ = collected
    log = read_flight_log(out)
    modes = [decode_custom_mode(int(m)) for m in log.topic("/vehicle/heartbeat")["custom_mode"]]
    assert "OFFBOARD" in modes
    t, err = tracking_error_from_log(out)
    assert t[-1] == pytest.approx(DURATION_S, abs=0.05)
    rms_last_10 = float(np.sqrt(np.mean(err[t >= t[-1] - 10.0] ** 2)))
    print(f"\nRMS position error over the last 10 s: {rms_last_10:.3f} m")
    assert rms_last_10 < 0.3


def test_event_log_ends_with_the_stop_reason_and_vehicle_holds(collected):
    _, out, _, after = collected
    events = read_flight_log(out).topic("/ddpi/event")
    names = list(events["event"])
    assert names[0] == "start" and names[-1] == "stop"
    assert [n for n in names if n in ("prestream", "engage", "armed", "offboard", "climb", "track")] == \
        ["engage", "armed", "offboard", "climb", "track"]
    assert events["stop_reason"][-1] == "DURATION_ELAPSED"
    assert after["modes"] == {"HOLD"} and after["armed"]
    s = after["samples"]
    assert s[-1, 0] - s[0, 0] >= 1.9
    # columns: t, n, e, d, vn, ve, vd. Not falling: never moving down, ends where it stopped climbing.
    assert s[:, 6].max() < 0.2
    assert abs(s[-1, 6]) < 0.1 and abs(s[-1, 3] - s[0, 3]) < 0.5 and s[-1, 3] < -5.0


def test_foxglove_topics_are_valid_and_show_the_vehicle_on_the_reference(collected):
    """Every foxglove.* message valid by Foxglove's published schemas; in 3D the vehicle flies the reference."""
    inner, out, _, _ = collected
    if inner != "autopilot":
        pytest.skip("one collect log is enough here: test_demo checks a torque-mode log")
    _, rms, lowest = check_flight_log(out)
    assert rms < 0.3 and lowest > 2.0
