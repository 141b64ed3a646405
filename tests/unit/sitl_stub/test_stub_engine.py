"""The sans-I/O engine: bytes in, bytes out, on the simulated clock (client side: pymavlink dialect only)."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from sitl_stub.engine import Engine
from sitl_stub.params import VehicleParams

READY_AT_BOOT = VehicleParams(prearm_delay_s=0.0)  # these tests arm at t = 0


class Peer:
    def __init__(self, engine: Engine):
        self.e = engine
        self.mav = mavlink2.MAVLink(None, 245, 190)
        self.rx = mavlink2.MAVLink(None)
        self.rx.robust_parsing = True

    def send(self, msg, v1=False) -> None:
        buf = msg.pack(self.mav, force_mavlink1=v1)
        self.mav.seq = (self.mav.seq + 1) % 256
        self.e.receive(buf)

    def cmd(self, command, *p, target=(1, 1)) -> None:
        p = list(p) + [0.0] * (7 - len(p))
        self.send(self.mav.command_long_encode(target[0], target[1], command, 0, *p))

    def out(self) -> list:
        msgs = []
        for frame in self.e.outbox:
            msgs.extend(self.rx.parse_buffer(frame) or [])
        self.e.outbox.clear()
        return msgs

    def steps(self, n) -> list:
        for _ in range(n):
            self.e.step()
        return self.out()


def of(msgs, mtype):
    return [m for m in msgs if m.get_type() == mtype]


def test_acks_go_to_the_sender_unknown_is_unsupported_and_foreign_targets_are_ignored():
    e = Engine(READY_AT_BOOT)
    peer = Peer(e)
    peer.cmd(31000)
    peer.cmd(400, 1, target=(0, 1))  # target_system 0 is not us (PX4 ignores it)
    peer.cmd(400, 1, target=(1, 42))
    acks = of(peer.out(), "COMMAND_ACK")
    assert [(a.command, a.result, a.target_system, a.target_component) for a in acks] == [(31000, 3, 245, 190)]
    peer.cmd(520, target=(0, 0))  # REQUEST_AUTOPILOT_CAPABILITIES may be broadcast
    msgs = peer.out()
    assert [m.get_type() for m in msgs] == ["COMMAND_ACK", "AUTOPILOT_VERSION"]  # ACK first, then the message


def test_message_interval_up_to_the_physics_rate_with_stamps_on_the_grid():
    e = Engine(READY_AT_BOOT)
    peer = Peer(e)
    peer.cmd(511, 30, 4000)  # ATTITUDE 250 Hz
    peer.cmd(511, 32, 100)  # 10 kHz asked: floored at the 500 Hz physics rate
    peer.cmd(511, 33, -1)  # GLOBAL_POSITION_INT off
    peer.cmd(511, 9999, 1000)
    acks = of(peer.out(), "COMMAND_ACK")
    assert [a.result for a in acks] == [0, 0, 0, 4]  # unknown stream: FAILED
    msgs = peer.steps(500)
    att, lpn = of(msgs, "ATTITUDE"), of(msgs, "LOCAL_POSITION_NED")
    assert len(att) == 250 and all(m.time_boot_ms % 4 == 0 for m in att)
    assert len(lpn) == 500 and not of(msgs, "GLOBAL_POSITION_INT")
    peer.cmd(510, 30)
    assert of(peer.out(), "MESSAGE_INTERVAL")[0].interval_us == 4000
    peer.cmd(511, 30, 0)  # back to the default 100 Hz
    assert len(of(peer.steps(500), "ATTITUDE")) == 100


def test_telemetry_carries_the_time_and_state_of_its_step():
    e = Engine(READY_AT_BOOT)
    peer = Peer(e)
    peer.cmd(400, 1)
    peer.cmd(22)
    msgs = peer.steps(1000)
    last = of(msgs, "LOCAL_POSITION_NED")[-1]
    assert last.time_boot_ms == 2000 and e.t_s == pytest.approx(2.0)
    assert last.z == pytest.approx(e.plant.x[2], abs=1e-6) and last.vz == pytest.approx(e.plant.x[5], abs=1e-6)
    sys_status = of(msgs, "SYS_STATUS")[-1]
    prearm_gps = mavlink2.MAV_SYS_STATUS_PREARM_CHECK | mavlink2.MAV_SYS_STATUS_SENSOR_GPS
    assert sys_status.onboard_control_sensors_health & prearm_gps == prearm_gps
    assert of(msgs, "EXTENDED_SYS_STATE")[-1].landed_state == 3  # TAKEOFF


def test_echo_carries_the_step_at_which_the_setpoint_took_effect():
    e = Engine(READY_AT_BOOT)
    peer = Peer(e)
    peer.cmd(511, 83, 1000)
    peer.cmd(400, 1)
    sp = lambda thrust: peer.send(peer.mav.set_attitude_target_encode(0, 1, 1, 7, [1, 0, 0, 0], 0, 0, 0, thrust))  # noqa: E731
    sp(0.55)
    peer.cmd(176, 1, 6, 0)
    peer.out()
    peer.steps(3)
    t_rx = e.t_s
    sp(0.61)  # received between steps: applies from the step starting now
    sp(0.62)  # superseded before any step: never applied, never echoed
    echoes = of(peer.steps(5), "ATTITUDE_TARGET")
    assert [(m.time_boot_ms, round(m.thrust, 4)) for m in echoes] == [(round(t_rx * 1000), 0.62)]
    assert e.plant.thrust_n == pytest.approx(0.62 * 39.2, rel=1e-6)


def test_mavlink1_frames_params_timesync_ping_and_set_mode():
    e = Engine(READY_AT_BOOT)
    peer = Peer(e)
    peer.send(peer.mav.param_request_read_encode(1, 1, b"MPC_THR_HOVER", -1), v1=True)
    peer.send(peer.mav.param_set_encode(1, 1, b"MIS_TAKEOFF_ALT", 4.0, 9))
    e.step()
    peer.send(peer.mav.timesync_encode(0, 123456))
    peer.send(peer.mav.ping_encode(77, 5, 0, 0))
    peer.send(peer.mav.set_mode_encode(1, 1, 3 << 16))  # POSCTL through SET_MODE
    msgs = [m for m in peer.out() if m.get_type() != "ATTITUDE"]
    values = {m.param_id: m.param_value for m in of(msgs, "PARAM_VALUE")}
    assert values["MPC_THR_HOVER"] == pytest.approx(VehicleParams().hover_thrust) and values["MIS_TAKEOFF_ALT"] == 4.0
    ts = of(msgs, "TIMESYNC")[0]
    assert ts.ts1 == 123456 and ts.tc1 == 2_000_000  # vehicle boot time in ns
    ping = of(msgs, "PING")[0]
    assert (ping.seq, ping.time_usec, ping.target_system, ping.target_component) == (5, 77, 245, 190)
    ack = of(msgs, "COMMAND_ACK")[0]
    assert ack.command == 176 and ack.result == 0 and e.autopilot.mode.name == "POSCTL"
    hb = of(msgs, "HEARTBEAT")[-1]
    assert hb.custom_mode == 3 << 16 and hb.base_mode == 81


def test_position_targets_fly_there_and_bad_frames_are_refused():
    e = Engine(READY_AT_BOOT)
    peer = Peer(e)
    target = lambda frame=1, mask=0b110111111000: peer.send(peer.mav.set_position_target_local_ned_encode(  # noqa: E731
        0, 1, 1, frame, mask, 3.0, 1.0, -4.0, 0, 0, 0, 0, 0, 0, math.nan, math.nan))
    target(frame=3)  # GLOBAL_RELATIVE_ALT is not a local frame: refused with a STATUSTEXT
    assert of(peer.out(), "STATUSTEXT") and e.stats.setpoints == 0
    peer.cmd(400, 1)
    target()
    peer.cmd(176, 1, 6, 0)
    for _ in range(10):
        target()
        peer.steps(500)
    assert e.plant.x[0:3] == pytest.approx((3.0, 1.0, -4.0), abs=0.05)
