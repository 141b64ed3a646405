import math

import numpy as np
import pytest

from ddpi_mav.errors import ConfigError
from ddpi_mav.offboard import safety
from ddpi_mav.quad.cascade import GRAVITY_M_S2 as G, thrust_attitude_from_accel
from ddpi_mav import frames


def tilt_of(u):
    q, _ = thrust_attitude_from_accel(u, 0.0, 0.5)
    body_z = frames.rotation_from_quat(q)[..., :, 2]
    return np.degrees(np.arccos(np.clip(body_z[..., 2], -1, 1)))


def test_tilt_limit_caps_the_thrust_axis_and_keeps_small_inputs():
    limits = safety.Limits(tilt_max_rad=math.radians(35.0))
    rng = np.random.default_rng(0)
    u = rng.normal(scale=15.0, size=(2000, 3))
    sat = safety.limit_tilt(u, limits)
    assert tilt_of(sat).max() <= 35.0 + 1e-9
    small = np.array([[1.0, -0.5, 0.3], [0.0, 0.0, 0.0]])
    np.testing.assert_allclose(safety.limit_tilt(small, limits), small)
    # the vertical part has priority: only horizontal components shrink (when g - u_d is large enough)
    big = np.array([20.0, 0.0, -2.0])
    out = safety.limit_tilt(big, limits)
    assert out[2] == -2.0 and out[0] == pytest.approx(math.tan(math.radians(35)) * (G + 2.0))
    # free-fall request keeps a minimum upward thrust
    assert safety.limit_tilt([0.0, 0.0, 30.0], limits)[2] == pytest.approx(G - 0.2 * G)


def test_thrust_and_torque_clipping():
    limits = safety.Limits(torque_max=(0.2, 0.3, 0.1))
    np.testing.assert_allclose(safety.clip_thrust([-0.2, 0.5, 1.7], limits), [0.0, 0.5, 1.0])
    np.testing.assert_allclose(safety.clip_torque([1.0, -1.0, 0.05], limits), [0.2, -0.3, 0.05])


@pytest.mark.parametrize("bad", [0.0, 91.0, 180.0])
def test_limits_reject_a_tilt_outside_0_90(bad):
    with pytest.raises(ConfigError, match="tilt limit"):
        safety.Limits(tilt_max_rad=math.radians(bad))


def test_watchdog_tells_link_loss_from_stale_telemetry():
    w = safety.Watchdog(link_loss_s=1.5, stale_wall_s=0.5, stale_vehicle_s=0.5)
    assert w.check(0.3, 0.01, 0.01) is None
    assert w.check(1.6, 1.6, 0.0) is safety.StopReason.LINK_LOST
    # telemetry stopped 0.8 s ago, the last heartbeat is older: wait for the link verdict
    assert w.check(0.9, 0.8, 0.0) is None
    # a heartbeat arrived after telemetry stopped: the autopilot is alive but not streaming
    assert w.check(0.2, 0.8, 0.0) is safety.StopReason.STALE_STATE
    assert w.check(0.2, 0.01, 0.7) is safety.StopReason.STALE_STATE
    assert w.check(0.2, 0.01, 0.0, latency_s=0.6) is safety.StopReason.STALE_STATE  # fell behind the vehicle
    assert w.check(0.2, 0.01, 0.0, latency_s=0.01) is None


def test_check_mode_only_after_offboard_was_seen():
    assert safety.check_mode(False, "POSCTL", True) is None
    assert safety.check_mode(True, "OFFBOARD", True) is None
    assert safety.check_mode(True, "HOLD", True) is safety.StopReason.OFFBOARD_LEFT
    assert safety.check_mode(True, "OFFBOARD", False) is safety.StopReason.OFFBOARD_LEFT


def test_a_pilots_mode_is_pilot_takeover_unless_a_failsafe_chose_it():
    for mode in ("POSCTL", "ALTCTL", "MANUAL", "STABILIZED"):
        assert safety.check_mode(True, mode, True, 4) is safety.StopReason.PILOT_TAKEOVER
    assert safety.check_mode(True, "POSCTL", True, 5) is safety.StopReason.OFFBOARD_LEFT  # PX4's offboard-loss failsafe
    assert safety.check_mode(True, "POSCTL", False, 3) is safety.StopReason.OFFBOARD_LEFT
    assert safety.check_mode(True, "RTL", True, 4) is safety.StopReason.OFFBOARD_LEFT


def test_battery_limits_from_battery_status_then_sys_status():
    class Msg:
        def __init__(self, **kw):
            self.__dict__.update(kw)

    limits = safety.BatteryLimits(min_remaining_pct=15.0, min_voltage_v=14.5)
    reading = safety.battery_reading(Msg(battery_remaining=-1), Msg(battery_remaining=12, voltage_battery=15000))
    assert reading == (12.0, 15.0) and "12 % remaining, below 15 %" in limits.check(*reading)
    assert limits.check(*safety.battery_reading(None, Msg(battery_remaining=-1, voltage_battery=14000))).endswith("below 14.5 V")
    assert limits.check(*safety.battery_reading(None, Msg(battery_remaining=-1, voltage_battery=0xFFFF))) is None
    assert safety.BatteryLimits(0.0).check(3.0, None) is None  # 0 = off
    with pytest.raises(ConfigError):
        safety.BatteryLimits(min_remaining_pct=100.0)


def test_geofence_box():
    fence = safety.Geofence.around([[0, 0, 0], [2, -1, -10]], margin_m=1.0)
    assert fence.min_ned_m == (-1.0, -2.0, -11.0) and fence.max_ned_m == (3.0, 1.0, 1.0)
    assert fence.contains([1, 0, -5]) and not fence.contains([1, 0, 2])
    with pytest.raises(ConfigError, match="empty"):
        safety.Geofence((0, 0, 0), (1, -1, 1))


def test_stop_reason_names_are_the_documented_ones():
    names = {r.name for r in safety.StopReason}
    assert {"DURATION_ELAPSED", "LINK_LOST", "STALE_STATE", "OFFBOARD_REJECTED", "OFFBOARD_LEFT",
            "USER_ABORT", "GEOFENCE"} <= names
