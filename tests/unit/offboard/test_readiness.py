"""Ready to arm from SYS_STATUS's PREARM_CHECK bit, with the HEARTBEAT STANDBY fallback (pure)."""

from __future__ import annotations

from types import SimpleNamespace

from ddpi_mav.offboard.readiness import PREARM_CHECK_BIT, not_ready_detail, readiness, waiting_line


def sys_status(present: int, health: int) -> SimpleNamespace:
    return SimpleNamespace(onboard_control_sensors_present=present, onboard_control_sensors_health=health)


def test_the_prearm_bit_decides_when_the_vehicle_sends_it():
    assert readiness(sys_status(PREARM_CHECK_BIT | 1, PREARM_CHECK_BIT), 0, False).ready
    not_ready = readiness(sys_status(PREARM_CHECK_BIT | 1, 1), 3, False)  # STANDBY does not override the bit
    assert not not_ready.ready and "PREARM_CHECK" in not_ready.waiting_for
    assert readiness(sys_status(PREARM_CHECK_BIT, 0), 4, True).ready  # already armed


def test_px4_reports_the_bit_in_health_only():
    """PX4 v1.14 SITL as measured: PREARM_CHECK never in ``present``, in ``health`` once ready."""
    assert not readiness(sys_status(0x0220000D, 0x2220003F), 3, False, autopilot=12).ready
    assert readiness(sys_status(0x0220000D, 0x3220003F), 3, False, autopilot=12).ready
    assert not readiness(None, 3, False, autopilot=12).ready  # PX4: wait for its SYS_STATUS
    assert readiness(sys_status(0x0220000D, 0x2220003F), 3, False, autopilot=3).ready  # not PX4: STANDBY


def test_without_the_bit_heartbeat_standby_is_ready():
    assert readiness(sys_status(1, 1), 3, False).ready
    assert readiness(None, 3, False).ready
    waiting = readiness(None, 0, False)
    assert not waiting.ready and "STANDBY" in waiting.waiting_for and "now 0" in waiting.waiting_for


def test_the_lines_name_px4s_preflight_text_only():
    line = waiting_line("the checks", "Preflight Fail: ekf2 missing data", 3.2, 60)
    assert line == "waiting for the checks; vehicle says: Preflight Fail: ekf2 missing data (3 of 60 s)"
    assert "says" not in waiting_line("the checks", "Armed by external command", 1, 60)
    detail = not_ready_detail("the checks", "Preflight Fail: ekf2 missing data", 60)
    assert detail == "not ready to arm after 60 s (waited for the checks): Preflight Fail: ekf2 missing data"
