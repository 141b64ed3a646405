"""tools/px4_calibrate.py: the PX4 figures come from the logs, the profile lands in the issue's bands.

In-process flights only (no CLI): the PD behaviour policy and the limit-cycle gains, one attitude step and
PX4's own position controller (p, v, a), on the lockstep engine; the PX4 side is computed from
../shared/data/px4-sitl (compared here with the numbers PX4_MEASURED.md states).
"""

import pytest

from tools import px4_calibrate

pytestmark = pytest.mark.timeout(120)


def test_calibration_rows(px4_sitl_dir):
    rows = {r["figure"]: r for r in px4_calibrate.run(px4_sitl_dir, cli=False, duration_s=20.0, limit_s=10.0,
                                                      steps=(0.1,), step_repeats=1, autopilot_s=20.0,
                                                      autopilot_cases=("p+v+a",))}
    print("\n" + px4_calibrate.table(list(rows.values())))
    # the PX4 side is computed from the logs: PX4_MEASURED.md's figures
    assert rows["PD RMS m"]["px4"] == pytest.approx(0.45, abs=0.01)
    assert rows["PD tilt RMS deg"]["px4"] == pytest.approx(7.0, abs=0.1)
    assert rows["PD body-rate RMS rad/s"]["px4"] == pytest.approx(0.18, abs=0.01)
    assert rows["limit cycle tilt RMS deg"]["px4"] == pytest.approx(30.9, abs=0.3)
    assert rows["limit cycle body-rate RMS rad/s"]["px4"] == pytest.approx(4.2, abs=0.2)
    # the profile: every figure with an acceptance band inside it
    checked = {name: r for name, r in rows.items() if r["ok"] is not None}
    assert {"PD RMS m", "PD tilt RMS deg", "limit cycle tilt RMS deg", "limit cycle body-rate RMS rad/s",
            "step rise 63% ms (0.1 rad, mean of 1)",
            "step overshoot % (0.1 rad, mean of 1)", "PX4 controller p+v+a RMS m"} <= set(checked)
    assert all(r["ok"] for r in checked.values()), [n for n, r in checked.items() if not r["ok"]]


def test_log_figures_give_the_trainer_thrust_gain(px4_sitl_dir):
    f = px4_calibrate.log_figures(px4_sitl_dir / "collect.mcap")
    # SIH physics: 4 rotors x SIH_T_MAX 5 N on SIH_MASS 1 kg = 20 m/s^2 per unit thrust; the drag-aware fit
    # recovers it from PX4's EKF2 data (a drag-free one gave 18.32, PX4_MEASURED.md), and PX4's hover 0.494
    assert f["thrust_gain_m_s2"] == pytest.approx(20.0, rel=0.02) and f["hover_thrust"] == pytest.approx(0.494, abs=0.01)
    assert f["attitude_on_4ms_grid"] == 1.0 and 230 < f["ATTITUDE Hz"] < 251 and f["LOCAL_POSITION_NED Hz"] < 126


def test_a_missing_log_folder_is_one_line_and_exit_1(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    script = Path(px4_calibrate.__file__)
    for folder in (tmp_path / "absent", tmp_path):  # no folder; a folder without the logs
        done = subprocess.run([sys.executable, str(script), "--px4-dir", str(folder)], capture_output=True,
                              text=True, timeout=60)
        assert done.returncode == 1
        assert done.stdout == "" and len(done.stderr.strip().splitlines()) == 1, done.stderr
        assert "no PX4 SITL logs" in done.stderr and "Traceback" not in done.stderr
