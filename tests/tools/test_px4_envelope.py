"""tools/px4_envelope.py without flying: its judge on the held PX4 logs, train's outcome, the sweep itself.

(``run()`` flies ~4 min of PX4 per airframe: not in the suite; the real-PX4 tier is tests/px4.)
"""

import subprocess

import pytest

from tools import px4_envelope as env

TRAIN_STDOUT = """position loop: closed loop on the inner loop identified from the data (ARX, order and dead time north 8 / 0 ms, east 8 / 40 ms): spectral radius north 0.99062, east 0.99305 (< 1: stable)
position loop: feedback gain K (u = -K e; rows u_n, u_e, u_d):
              u_n   11.5443   10.2752   -0.0000   -0.0000   -0.0000   -0.0000
              u_e   -0.0000   -0.0000    8.9594   10.1089   -0.0000   -0.0000
              u_d   -0.0000   -0.0000   -0.0000   -0.0000    9.9272    9.9795
wrote laws.json: position (12 it)
"""


def test_judge_flags_the_limit_cycle_of_the_held_px4_log_and_not_the_pd(px4_sitl_dir):
    pd = env.judge(px4_sitl_dir / "pd.mcap")
    limit = env.judge(px4_sitl_dir / "fly.mcap")  # a stub-trained law flown on PX4: the ~1.5 Hz limit cycle
    # PX4_MEASURED.md: PD 0.45 m, tilt 7.0 deg, 0.18 rad/s; the limit cycle 0.50 m, 30.9 deg, 4.2 rad/s
    assert pd["rms_m"] == pytest.approx(0.45, abs=0.01) and pd["tilt_rms_deg"] == pytest.approx(7.0, abs=0.2)
    assert pd["rate_rms_rad_s"] == pytest.approx(0.18, abs=0.01) and pd["osc_deg"] < 1.0
    assert limit["tilt_rms_deg"] == pytest.approx(30.9, abs=0.5) and limit["rate_rms_rad_s"] > 4.0
    assert limit["osc_deg"] > 10.0 and pd["setpoint_hz"] > 95
    flags = env.verdict({"fly": {"learned": limit, "pd": pd}})
    assert {"OSCILLATES", "RATES>2xPD", "WORSE THAN PD"} <= set(flags)
    assert env.verdict({"fly": {"learned": pd, "pd": pd}}) == [">PD/3"]


def test_train_outcome_keeps_the_radius_and_gains_or_the_one_line_reason():
    ok = env.train_outcome(subprocess.CompletedProcess([], 0, TRAIN_STDOUT, ""))
    assert ok["accepted"] and ok["radius"].startswith("north 0.99062, east 0.99305")
    assert ok["K"]["u_n"] == [11.5443, 10.2752] and ok["K"]["u_e"] == [8.9594, 10.1089]
    refused = env.train_outcome(subprocess.CompletedProcess([], 1, "", "progress\nddpi-mav train: error: too short\n"))
    assert refused == {"accepted": False, "reason": "ddpi-mav train: error: too short"}


def test_the_sweep_spans_the_issue_s_airframes():
    names = [af.name for af in env.SWEEP]
    assert len(names) == len(set(names)) >= 14
    params = {k for af in env.SWEEP for k in af.params}
    assert params <= set(env.PX4_DEFAULTS)
    # the true hover of SIH (4 x 5 N): PX4's own estimate in flight on 1 kg is 0.494
    assert env.hover_thrust(1.0) == pytest.approx(0.49, abs=0.005)
    heavy = next(af for af in env.SWEEP if af.name == "mass1.4-hover0.5")
    assert "MPC_THR_HOVER" not in heavy.params and {af.seed for af in env.SWEEP} == {0, 1}
    with pytest.raises(ValueError, match="unknown airframe"):
        env.run(only=("no-such-frame",))
