"""The pure mode machine and onboard controllers, closed around the true plant (no sockets)."""

from __future__ import annotations

import math

import pytest

from sitl_stub import quat
from sitl_stub.autopilot import HEARTBEAT, Autopilot
from sitl_stub.modes import ACCEPTED, TEMPORARILY_REJECTED, Mode
from sitl_stub.setpoints import ActuatorTarget, AttitudeTarget, PositionTarget, normalise_target
from sitl_stub.dynamics import Quadrotor
from sitl_stub.params import VehicleParams
from sitl_stub.px4params import ParamTable, default_params

DT = 0.002
NAN3 = (math.nan,) * 3


class Sim:
    def __init__(self, **overrides):
        self.vp = VehicleParams()
        self.ap = Autopilot(ParamTable(default_params(self.vp), overrides), self.vp.gravity_m_s2, DT)
        self.plant = Quadrotor(self.vp, DT)
        self.k = 0
        self.applied = []

    @property
    def t(self):
        return self.k * DT

    def run(self, seconds, each=None):
        for _ in range(int(round(seconds / DT))):
            if each:
                each(self)
            act = self.ap.update(self.plant.x, self.plant.landed, self.t)
            if act.applied:
                self.applied.append(act.applied)
            self.plant.step(act.thrust, act.torque)
            self.k += 1

    def hover_sp(self, q=(1.0, 0.0, 0.0, 0.0)):
        return AttitudeTarget(q, NAN3, self.vp.hover_thrust, 7)

    def airborne(self):
        assert self.ap.arm(self.t) == ACCEPTED and self.ap.takeoff(math.nan, 0.0, self.t) == ACCEPTED
        self.run(7.0)
        assert self.ap.mode is Mode.HOLD


def test_custom_and_base_modes_match_px4():
    table = {Mode.MANUAL: 65536, Mode.ALTCTL: 131072, Mode.POSCTL: 196608, Mode.READY: 17039360,
             Mode.TAKEOFF: 33816576, Mode.HOLD: 50593792, Mode.MISSION: 67371008, Mode.RTL: 84148224,
             Mode.LAND: 100925440, Mode.OFFBOARD: 393216, Mode.STABILIZED: 458752}
    assert {m: m.custom_mode for m in table} == table
    s = Sim()
    assert s.ap.base_mode == 29 and s.ap.system_status == 3
    s.ap.arm(0.0)
    assert s.ap.base_mode == 157 and s.ap.system_status == 4
    s.ap.set_mode(Mode.POSCTL, 0.0)
    assert s.ap.base_mode == 209
    assert Mode.from_px4(4, 0) is Mode.MISSION and Mode.from_px4(6, 9) is Mode.OFFBOARD and Mode.from_px4(9, 0) is None


def test_mode_and_arming_changes_queue_a_heartbeat_and_rc_modes_are_refused():
    s = Sim()
    assert s.ap.arm(0.0) == ACCEPTED and HEARTBEAT in s.ap.events
    s.ap.events.clear()
    for mode in (Mode.MANUAL, Mode.STABILIZED, Mode.MISSION, Mode.READY, None):
        assert s.ap.set_mode(mode, 0.0) == TEMPORARILY_REJECTED
    assert HEARTBEAT not in s.ap.events and s.ap.mode is Mode.HOLD


def test_offboard_needs_proof_of_life_and_applies_setpoints_from_the_next_step():
    s = Sim()
    s.ap.arm(0.0)
    assert s.ap.set_mode(Mode.OFFBOARD, 0.0) == TEMPORARILY_REJECTED
    s.ap.setpoint(s.hover_sp(), 0.0)
    s.run(0.1)
    assert not s.applied  # not applied outside OFFBOARD
    s.ap.setpoint(ActuatorTarget((0.0, 0.0, 0.0, 0.6)), s.t)
    assert s.ap.set_mode(Mode.OFFBOARD, s.t) == ACCEPTED
    t_switch = s.t
    s.run(0.01)
    assert len(s.applied) == 1 and s.applied[0].t_s == t_switch  # the latest set-point, on the step grid
    assert s.plant.thrust_n == pytest.approx(0.6 * s.vp.max_thrust_n)
    assert s.ap.set_mode(Mode.OFFBOARD, s.t + 1.01) == TEMPORARILY_REJECTED  # stale after COM_OF_LOSS_T


def test_offboard_loss_runs_the_failsafe_after_com_of_loss_t():
    s = Sim()
    s.airborne()
    s.ap.setpoint(s.hover_sp(), s.t)
    s.ap.set_mode(Mode.OFFBOARD, s.t)
    t_last = s.t
    while s.ap.mode is Mode.OFFBOARD:
        s.run(DT)
    assert s.t - t_last == pytest.approx(1.0 + DT, abs=DT)
    assert s.ap.mode is Mode.HOLD and s.ap.failsafe and s.ap.system_status == 5
    s.run(3.0)
    assert s.ap.set_mode(Mode.POSCTL, s.t) == ACCEPTED and not s.ap.failsafe


def test_offboard_loss_action_land_when_configured():
    s = Sim(COM_OBL_RC_ACT=4)
    s.airborne()
    s.ap.setpoint(s.hover_sp(), s.t)
    s.ap.set_mode(Mode.OFFBOARD, s.t)
    s.run(1.2)
    assert s.ap.mode is Mode.LAND
    s.run(6.0)  # 2.5 m at 0.7 m/s, then COM_DISARM_LAND = 2 s on the ground
    assert s.plant.landed and not s.ap.armed and s.ap.mode is Mode.HOLD


def test_preflight_auto_disarm_after_ten_seconds_on_the_ground():
    s = Sim()
    s.ap.arm(0.0)
    s.run(9.9)
    assert s.ap.armed
    s.run(0.2)
    assert not s.ap.armed and any(getattr(e, "text", "").startswith("Disarmed by auto") for e in s.ap.events)


def test_arming_and_disarming_rules_in_the_air():
    s = Sim()
    s.airborne()
    assert s.ap.disarm(s.t) == TEMPORARILY_REJECTED and s.ap.armed
    s.ap.set_mode(Mode.LAND, s.t)
    assert s.ap.disarm(s.t, force=True) == ACCEPTED and not s.ap.armed
    assert s.ap.mode is Mode.HOLD
    s.run(0.1)
    assert s.ap.arm(s.t) == TEMPORARILY_REJECTED  # falling, not landed
    assert s.ap.arm(s.t, force=True) == ACCEPTED


def test_takeoff_holds_then_rtl_returns_and_lands():
    s = Sim()
    s.airborne()
    z = s.plant.x[2]
    s.run(5.0)
    assert z == pytest.approx(-2.5, abs=0.05) and abs(s.plant.x[2] - z) < 0.02 and abs(s.plant.x[0]) < 1e-6
    s.ap.setpoint(PositionTarget((6.0, -4.0, -3.0), NAN3, NAN3, 0.5), s.t)
    s.ap.set_mode(Mode.OFFBOARD, s.t)
    s.run(12.0, each=lambda sim: sim.ap.setpoint(PositionTarget((6.0, -4.0, -3.0), NAN3, NAN3, 0.5), sim.t))
    assert s.plant.x[0:3] == pytest.approx((6.0, -4.0, -3.0), abs=0.05)
    assert quat.yaw_of(s.plant.x[6:10]) == pytest.approx(0.5, abs=0.01)
    s.ap.set_mode(Mode.RTL, s.t)
    s.run(20.0)
    assert s.plant.landed and abs(s.plant.x[0]) < 0.6 and abs(s.plant.x[1]) < 0.6


def test_attitude_setpoint_is_tracked_like_a_fast_first_order_lag():
    s = Sim()
    s.airborne()
    target = quat.from_euler(0.1, 0.0, 0.0)
    sp = AttitudeTarget(target, NAN3, s.vp.hover_thrust, 7)
    s.ap.setpoint(sp, s.t)
    s.ap.set_mode(Mode.OFFBOARD, s.t)
    roll = []
    s.run(0.3, each=lambda sim: (sim.ap.setpoint(sp, sim.t), roll.append(quat.to_euler(sim.plant.x[6:10])[0])))
    t63 = next(k for k, r in enumerate(roll) if r >= 0.0632) * DT
    assert t63 <= 0.05 and max(roll) <= 0.105 and roll[-1] == pytest.approx(0.1, abs=0.002)


def test_body_rate_setpoint_and_normalisation():
    s = Sim()
    s.airborne()
    rate_sp = AttitudeTarget(None, (0.0, 0.0, 0.5), s.vp.hover_thrust, 128)
    s.ap.setpoint(rate_sp, s.t)
    s.ap.set_mode(Mode.OFFBOARD, s.t)
    s.run(1.0, each=lambda sim: sim.ap.setpoint(rate_sp, sim.t))
    assert s.plant.x[12] == pytest.approx(0.5, abs=0.02)
    n = normalise_target(AttitudeTarget((2.0, 0.0, 0.0, 0.0), NAN3, 1.7, 7), 0.3)
    assert n.q_wxyz == (1.0, 0.0, 0.0, 0.0) and n.thrust == 1.0
    assert normalise_target(AttitudeTarget(None, NAN3, None, 64 | 128), 0.3).thrust == 0.3
    assert normalise_target(ActuatorTarget((3, -3, 0.2, -1)), 0.0).controls == (1, -1, 0.2, 0)
