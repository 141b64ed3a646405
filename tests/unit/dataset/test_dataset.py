"""The dataset on real MCAP files (written with the package's writer, read back with the mcap library)."""

import numpy as np
import pytest

from ddpi_mav import frames
from ddpi_mav.errors import DataError, LogFormatError
from ddpi_mav.flightlog import FlightLogWriter, read_flight_log
from ddpi_mav.dataset import flight_data, trajectories
from ddpi_mav.quad import realised_input
from ddpi_mav.link.codec import MavlinkCodec
from ddpi_mav.link.px4_modes import encode_custom_mode
from ddpi_mav.quad.cascade import GRAVITY_M_S2
from ddpi_mav.samples import SetpointSample

K_TRUE = 19.6  # m/s^2 per unit thrust (hover thrust 0.50034)
HOST0 = 1_700_000_000_000_000_000
BEHAVIOUR = {"policy": {"kind": "pd", "position": {"kp_1_s2": 4.0, "kd_1_s": 4.0},
                        "attitude": {"kp": [2, 2, 1], "kd": [0.2, 0.2, 0.4]}}}


def _euler(t):
    return np.stack([0.03 * np.sin(3 * t), 0.02 * np.cos(2 * t), 0.05 * np.sin(0.7 * t)], -1)


def _thrust(t_sp):
    return 0.5 + 0.02 * np.sin(5 * t_sp)


def _truth(duration_s, dt_tel=0.004, dt_sp=0.01, latency_s=0.002, fine=20):
    """Telemetry of ``pdd = g e3 - k T b3`` integrated on a fine grid (continuous attitude, held thrust)."""
    t_sp = np.arange(0.0, duration_s, dt_sp)
    t_apply = t_sp + latency_s
    t_tel = np.arange(0.0, duration_s, dt_tel)
    tf = np.arange(0.0, t_tel[-1] + 1e-12, dt_tel / fine)
    mid = tf[:-1] + 0.5 * np.diff(tf)
    eu = _euler(mid)
    b3 = frames.rotation_from_euler(eu[:, 0], eu[:, 1], eu[:, 2])[:, :, 2]
    j = np.searchsorted(t_apply, mid, side="right") - 1
    thr = np.where(j >= 0, _thrust(t_sp[np.maximum(j, 0)]), 0.5)
    acc = GRAVITY_M_S2 * realised_input.E3 - K_TRUE * thr[:, None] * b3
    v = np.concatenate([np.zeros((1, 3)), np.cumsum(acc * np.diff(tf)[:, None], axis=0)])
    p = np.concatenate([np.zeros((1, 3)), np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(tf)[:, None], axis=0)])
    p[:, 2] -= 5.0
    return t_tel, p[::fine], v[::fine], t_sp, t_apply


def write_log(path, duration_s=12.0, kind="attitude", vehicle_type=2, gap=None, hold_at=None, echo=True, echo_every=1):
    """A synthetic flight: climb until 2 s then track; OFFBOARD from 0.5 s (HOLD from ``hold_at``)."""
    codec = MavlinkCodec()
    mav = codec.mav
    t_tel, p, v, t_sp, t_apply = _truth(duration_s)
    eu = _euler(t_tel)
    rates = frames.body_rates_from_euler_rates(eu, np.gradient(eu, t_tel, axis=0))
    host = lambda t: HOST0 + int(round(t * 1e9))  # noqa: E731
    meta = {"behaviour": BEHAVIOUR, "inner": {"mode": "autopilot" if kind == "attitude" else "torque"}}
    with FlightLogWriter(path, metadata=meta, chunk_size=32 * 1024) as log:  # several chunks, whatever the wall time
        for t in np.arange(0.0, duration_s, 1.0):
            mode = "HOLD" if hold_at is not None and t >= hold_at else "OFFBOARD"
            log.write_mavlink(mav.heartbeat_encode(vehicle_type, 12, 129, encode_custom_mode(mode), 4, 3), host(t + 1e-4))
        for k, t in enumerate(t_tel):
            if gap is not None and gap[0] <= t < gap[1]:
                continue
            ms = int(round(t * 1000))
            log.write_mavlink(mav.attitude_encode(ms, *eu[k], *rates[k]), host(t))
            log.write_mavlink(mav.local_position_ned_encode(ms, *p[k], *v[k]), host(t))
        for n, (t, ta) in enumerate(zip(t_sp, t_apply)):
            thr = float(_thrust(t))
            q = tuple(frames.quat_from_euler(*_euler(t)))
            torque = (0.01 * np.sin(7 * t), 0.01 * np.cos(5 * t), 0.005 * np.sin(3 * t))
            log.write_setpoint(SetpointSample(float(t), host(t), kind, q if kind == "attitude" else None, thr,
                                              torque if kind == "actuator" else None))
            if n % echo_every:
                pass
            elif echo and kind == "attitude":
                log.write_mavlink(mav.attitude_target_encode(int(round(ta * 1000)), 0, q, 0, 0, 0, thr), host(ta))
            elif echo:
                log.write_mavlink(mav.actuator_control_target_encode(int(round(ta * 1e6)), 0, [*torque, thr, 0, 0, 0, 0]), host(ta))
            w = 0.5
            ref = {"t_boot_s": float(t), "phase": "climb" if t < 2.0 else "track",
                   "p_ned_m": [np.sin(w * t), np.cos(w * t), -5.0], "v_ned_m_s": [w * np.cos(w * t), -w * np.sin(w * t), 0.0],
                   "a_ned_m_s2": [-w * w * np.sin(w * t), -w * w * np.cos(w * t), 0.0],
                   "euler_d_rad": list(_euler(t)), "euler_rate_d_rad_s": [0.09 * np.cos(3 * t), 0.0, 0.0]}
            log.write("/ddpi/reference", ref, host(t))
        log.write_event(0.5, "offboard", log_time_ns=host(0.5))
        log.write_event(2.0, "track", log_time_ns=host(2.0))
        reason = "OFFBOARD_LEFT" if hold_at is not None else "DURATION_ELAPSED"
        log.write_event(float(t_sp[-1]), "stop", stop_reason=reason, log_time_ns=host(t_sp[-1]))
    return path


def test_position_input_is_the_realised_acceleration(tmp_path):
    data = flight_data.flight_data(read_flight_log(write_log(tmp_path / "a.mcap")))
    assert data.vehicle_type == "quadrotor" and data.thrust.source == "echo" and data.torque is None
    assert len(data.segments) == 1
    a, b = data.segments[0]
    assert a == pytest.approx(2.0, abs=0.005) and b == pytest.approx(11.99, abs=0.01)  # track phase to the stop
    pieces = trajectories.position_pieces(data)
    gain = realised_input.estimate_thrust_gain([(p.t_s, p.v_ned_m_s(), p.thrust_axis) for p in pieces])
    assert gain.accel_per_thrust_m_s2 == pytest.approx(K_TRUE, rel=1e-5)
    traj = trajectories.position_trajectories(pieces, gain)[0]
    measured = np.diff(traj.X[:, [1, 3, 5]] + traj.X[:, [7, 9, 11]], axis=0) / np.diff(traj.t)[:, None]  # dv/dt per interval
    assert np.abs(traj.u_hold - measured).max() < 2e-4  # m/s^2; the input one interval late is far off:
    assert np.abs(traj.u_hold[1:] - measured[:-1]).max() > 20 * np.abs(traj.u_hold - measured).max()
    # reference interpolated on the telemetry grid (Hermite through p, v, a)
    x_d = traj.X[:, 6:]
    np.testing.assert_allclose(x_d[:, 0], np.sin(0.5 * traj.t), atol=1e-7)
    np.testing.assert_allclose(x_d[:, 3], -0.5 * np.sin(0.5 * traj.t), atol=1e-7)


def test_segments_split_at_gaps_and_end_at_a_mode_change(tmp_path):
    gapped = flight_data.flight_data(read_flight_log(write_log(tmp_path / "g.mcap", gap=(6.0, 6.3))))
    assert len(gapped.segments) == 2 and gapped.segments[0][1] < 6.0 and gapped.segments[1][0] >= 6.3
    held = flight_data.flight_data(read_flight_log(write_log(tmp_path / "h.mcap", hold_at=8.0)))
    assert len(held.segments) == 1 and held.segments[0][1] <= 7.0 + 1e-3  # last OFFBOARD heartbeat at 7 s


def test_attitude_trajectories_need_torque_data(tmp_path):
    data = flight_data.flight_data(read_flight_log(write_log(tmp_path / "a.mcap")))
    with pytest.raises(DataError, match="no torque inputs"):
        trajectories.attitude_trajectories(data)
    torque = flight_data.flight_data(read_flight_log(write_log(tmp_path / "t.mcap", kind="actuator")))
    traj = trajectories.attitude_trajectories(torque)[0]
    assert torque.torque.source == "echo" and traj.n_inputs == 3
    np.testing.assert_allclose(traj.X[:, 6], _euler(traj.t)[:, 0], atol=1e-5)  # reference roll (linear interp.)
    np.testing.assert_allclose(traj.X[:, 0], 0.0, atol=1e-5)  # the vehicle flies its reference attitude here
    np.testing.assert_allclose(traj.u_hold[:, 0], 0.01 * np.sin(7 * (traj.t[:-1] - 0.002)), atol=1e-3)


def test_setpoint_times_are_the_fallback_without_echoes(tmp_path):
    data = flight_data.flight_data(read_flight_log(write_log(tmp_path / "n.mcap", echo=False)))
    assert data.thrust.source == "setpoint" and any("no ATTITUDE_TARGET echo" in n for n in data.notes)
    np.testing.assert_allclose(data.thrust.t_s[:3], [0.0, 0.01, 0.02], atol=1e-12)


def test_sparse_echoes_give_the_latency_of_the_setpoints(tmp_path):
    data = flight_data.flight_data(read_flight_log(write_log(tmp_path / "s.mcap", echo_every=10)))  # 10 Hz, like PX4
    assert data.thrust.source == "setpoint+latency" and "2.0 ms" in data.notes[0]
    np.testing.assert_allclose(data.thrust.t_s[:3], [0.002, 0.012, 0.022], atol=1e-9)


def test_bad_logs_are_refused(tmp_path):
    with pytest.raises(LogFormatError, match="not a multicopter"):
        flight_data.flight_data(read_flight_log(write_log(tmp_path / "fw.mcap", vehicle_type=1)))
    path = write_log(tmp_path / "cut.mcap")
    raw = path.read_bytes()
    path.write_bytes(raw[: len(raw) * 2 // 3])
    log = read_flight_log(path)
    assert log.truncated
    with pytest.raises(LogFormatError, match="truncated"):
        flight_data.flight_data(log)
    assert flight_data.flight_data(log, allow_truncated=True).segments  # the recovered part is still usable


def test_behaviour_gains_from_metadata():
    meta = {"policy": {"position": {"kp_1_s2": 4.0, "kd_1_s": 3.0}, "attitude": {"kp": [1, 2, 3], "kd": [4, 5, 6]}}}
    kp, kd = flight_data.behaviour_gains("position", meta)
    np.testing.assert_array_equal(kp, [4, 4, 4])
    np.testing.assert_array_equal(flight_data.behaviour_gains("attitude", meta)[1], [4, 5, 6])
    assert flight_data.behaviour_gains("attitude", {"policy": {}}) is None
