"""The px4 profile: SIH plant + PX4 allocation, PX4 parameters, estimates (not truth) and PX4's streams."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from sitl_stub import quat
from sitl_stub.__main__ import build_parser, config_from_args
from sitl_stub.allocation import Allocator
from sitl_stub.engine import Engine
from sitl_stub.modes import Mode
from sitl_stub.params import ConfigError, VehicleParams

ATTITUDE, LOCAL_POSITION, ATTITUDE_TARGET = 30, 32, 83


def sih_wrench(u: list[float]) -> tuple[float, float, float, float]:
    """SIH's force/torque equations for sihsim_quadx (T_MAX 5 N, L 0.2 m, Q_MAX 0.1 N m), independent of the stub."""
    return (5.0 * sum(u), 0.2 * 5.0 * (-u[0] + u[1] + u[2] - u[3]), 0.2 * 5.0 * (u[0] - u[1] + u[2] - u[3]),
            0.1 * (u[0] + u[1] - u[2] - u[3]))


def test_allocation_gives_pure_axis_torques_and_keeps_thrust():
    mix = Allocator()
    thrust0 = sih_wrench(mix.motors(0.5, (0.0, 0.0, 0.0)))
    assert thrust0 == pytest.approx((10.0, 0.0, 0.0, 0.0))
    for axis in range(3):
        cmd = [0.0, 0.0, 0.0]
        cmd[axis] = 0.1
        wrench = sih_wrench(mix.motors(0.5, tuple(cmd)))
        assert wrench[0] == pytest.approx(10.0)  # collective unchanged
        others = [w for k, w in enumerate(wrench[1:]) if k != axis]
        assert others == pytest.approx([0.0, 0.0], abs=1e-12)
        assert wrench[1 + axis] > 0
    # roll/pitch scale: 0.1 roll -> motors +-0.0707 -> 4 x 0.0707 x 1 N m (PX4's normalisation)
    assert sih_wrench(mix.motors(0.5, (0.1, 0.0, 0.0)))[1] == pytest.approx(0.4 / math.sqrt(2))


def test_allocation_saturates_into_range_and_only_reduces_thrust():
    mix = Allocator()
    u = mix.motors(0.95, (0.6, -0.4, 0.5))
    assert all(0.0 <= m <= 1.0 for m in u)
    assert sum(u) / 4 <= 0.95
    roll = sih_wrench(u)[1]
    assert roll > 0  # the commanded direction survives


def test_px4_parameters_are_readable_and_change_the_controllers():
    e = Engine(VehicleParams.for_profile("px4"))
    p = e.params
    expect = {"MC_ROLL_P": 6.5, "MC_PITCH_P": 6.5, "MC_YAW_P": 2.8, "MC_YAW_WEIGHT": 0.4, "MC_ROLLRATE_P": 0.15,
              "MC_ROLLRATE_I": 0.2, "MC_ROLLRATE_D": 0.003, "MC_YAWRATE_P": 0.2, "MC_YAWRATE_I": 0.1,
              "MC_ROLLRATE_K": 1.0, "MC_ROLLRATE_MAX": 220.0, "MC_YAWRATE_MAX": 200.0, "MPC_XY_P": 0.95,
              "MPC_XY_VEL_P_ACC": 1.8, "MPC_XY_VEL_I_ACC": 0.4, "MPC_XY_VEL_D_ACC": 0.2, "MPC_Z_P": 1.0,
              "MPC_Z_VEL_P_ACC": 4.0, "MPC_Z_VEL_I_ACC": 2.0, "MPC_THR_HOVER": 0.5, "MPC_TILTMAX_AIR": 45.0,
              "MPC_ACC_HOR": 3.0, "SIH_MASS": 1.0, "SIH_IXX": 0.025, "SIH_IZZ": 0.03, "SIH_T_MAX": 5.0,
              "SIH_Q_MAX": 0.1, "SIH_L_ROLL": 0.2, "SIH_KDV": 1.0, "SIH_KDW": 0.025, "SIH_T_TAU": 0.05,
              "CA_ROTOR0_PX": 0.15, "CA_ROTOR2_KM": -0.05}
    assert {k: p[k] for k in expect} == pytest.approx(expect)
    assert p.set("SIH_MASS", 2.0) is None  # the plant is read-only
    e.step()
    assert e.autopilot.att.att_p[0] == 6.5
    assert p.set("MC_ROLL_P", 4.0) is not None
    e.step()
    e.step()  # the autopilot runs every 4 ms (two physics steps)
    assert e.autopilot.att.att_p[0] == 4.0
    assert Engine(VehicleParams()).params["MC_ROLL_P"] == 30.0  # the ideal vehicle keeps its own


def test_profile_composes_with_other_flags_and_toml(tmp_path):
    args = build_parser().parse_args(["--profile", "px4", "--mass-kg", "1.5", "--wind-ned-m-s", "1,0,0",
                                      "--lockstep"])
    c = config_from_args(args)
    assert (c.params.profile, c.params.mass_kg, c.params.inertia_kgm2, c.params.wind_ned_m_s, c.lockstep) == \
        ("px4", 1.5, (0.025, 0.025, 0.03), (1.0, 0.0, 0.0), True)
    toml = tmp_path / "v.toml"
    toml.write_text('profile = "px4"\npayload_kg = 0.2\n[server]\nspeed = 5.0\n')
    c = config_from_args(build_parser().parse_args(["--config", str(toml), "--motor-tau-s", "0.02"]))
    assert (c.params.profile, c.params.drag_linear_n_s_m, c.params.payload_kg, c.params.motor_tau_s, c.speed) == \
        ("px4", 1.0, 0.2, 0.02, 5.0)
    assert config_from_args(build_parser().parse_args([])).params == VehicleParams()
    with pytest.raises(ConfigError):
        VehicleParams(profile="nope")


def hovering(seed: int = 0, seconds: float = 8.0, **vehicle) -> Engine:
    e = Engine(VehicleParams.for_profile("px4").replace(**{"prearm_delay_s": 0.0, **vehicle}), seed=seed)  # arms at t = 0
    e.autopilot.arm(0.0)
    e.autopilot.takeoff(math.nan, 0.0, 0.0)
    for _ in range(int(seconds / e.dt_s)):
        e.step()
    e.outbox.clear()
    return e


def test_hover_thrust_is_the_sih_physics_and_the_estimate_is_not_the_truth():
    e = hovering()
    # flown on the estimate: the estimate holds the take-off altitude, the truth is off by the estimate's error
    assert e.autopilot.mode is Mode.HOLD and e.observation().p_ned_m[2] == pytest.approx(-2.5, abs=0.5)
    assert e.truth().p_ned_m[2] == pytest.approx(-2.5, abs=1.0)
    perr, rerr = [], []
    for _ in range(500):
        e.step()
        t, o = e.truth(), e.observation()
        perr.append(math.dist(o.p_ned_m, t.p_ned_m))
        rerr.append(abs(o.euler_rad[0] - quat.to_euler(t.q_wxyz)[0]))
    assert 0.005 < max(perr) < 1.5 and 1e-4 < max(rerr) < math.radians(8)
    mav = mavlink2.MAVLink(None, 245, 190)
    climbs = {}
    for thrust in (9.80665 / 20.0, 0.5):  # m g / (4 x 5 N), and PX4's MPC_THR_HOVER
        e = hovering()
        sp = mav.set_attitude_target_encode(0, 1, 1, 0b111, (1.0, 0.0, 0.0, 0.0), 0, 0, 0, thrust).pack(mav)
        e.receive(sp)
        e.autopilot.set_mode(Mode.OFFBOARD, e.t_s)
        stream(e, 3.0, sp)  # SIH_KDV 1 N s/m on 1 kg: the climb rate settles to (T - m g) / KDV within ~1 s
        climbs[thrust] = -e.truth().v_ned_m_s[2]
    assert abs(climbs[9.80665 / 20.0]) < 0.04 and climbs[0.5] == pytest.approx(0.5 * 20.0 - 9.80665, abs=0.04), climbs


def test_estimate_errors_zero_publishes_the_true_state():
    e = hovering(estimate_errors=0.0)
    truths, compared = {}, 0
    for _ in range(100):
        truths[round(e.truth().t_boot_s, 6)] = e.truth()
        e.step()
        o = e.observation()
        t = truths.get(round(o.t_s, 6))  # the estimate of the state at its tick (PX4's 4 ms; the physics steps 2 ms)
        if t is None:
            continue
        compared += 1
        assert math.dist(o.p_ned_m, t.p_ned_m) < 1e-9 and math.dist(o.v_ned_m_s, t.v_ned_m_s) < 1e-9
        assert math.dist(o.euler_rad, quat.to_euler(t.q_wxyz)) < 1e-6  # the published tick's truth, no noise
    assert compared >= 40
    with pytest.raises(ConfigError, match="estimate_errors"):
        VehicleParams.for_profile("px4").replace(estimate_errors=-1.0)


def test_estimate_is_seeded():
    a, b, c = hovering(1, 3.0), hovering(1, 3.0), hovering(2, 3.0)
    assert a.observation() == b.observation() and a.observation() != c.observation()


def stream(e: Engine, seconds: float, setpoint=None) -> dict[int, list]:
    rx = mavlink2.MAVLink(None)
    rx.robust_parsing = True
    out: dict[int, list] = {}
    for _ in range(int(round(seconds / 0.01))):
        if setpoint is not None:
            e.receive(setpoint)
        for _ in range(5):
            e.step()
        for frame in e.outbox:
            for m in rx.parse_buffer(frame) or []:
                out.setdefault(m.get_msgId(), []).append(m)
        e.outbox.clear()
    return out


def test_streams_as_px4_sends_them():
    e = hovering(seconds=4.0)
    for msg_id in (ATTITUDE, LOCAL_POSITION, ATTITUDE_TARGET):
        assert e.set_interval(msg_id, 1000.0)  # ask for 1 kHz
    mav = mavlink2.MAVLink(None, 245, 190)
    q = quat.from_euler(0.05, 0.0, 0.0)
    sp = mav.set_attitude_target_encode(0, 1, 1, 0b111, q, 0, 0, 0, 0.5).pack(mav)
    e.receive(sp)
    e.autopilot.set_mode(Mode.OFFBOARD, e.t_s)
    got = stream(e, 2.0, sp)
    rate = {k: len({m.time_boot_ms for m in got[k]}) / 2.0 for k in (ATTITUDE, LOCAL_POSITION, ATTITUDE_TARGET)}
    assert rate[ATTITUDE] == pytest.approx(250, abs=2) and rate[LOCAL_POSITION] == pytest.approx(125, abs=2)
    assert rate[ATTITUDE_TARGET] == pytest.approx(100, abs=2)
    assert all(m.time_boot_ms % 4 == 0 for k in (ATTITUDE, LOCAL_POSITION, ATTITUDE_TARGET) for m in got[k])
    assert all(list(m.q) == pytest.approx(list(q), abs=1e-6) and m.thrust == pytest.approx(0.5) for m in got[83][1:])
