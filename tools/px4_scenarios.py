"""In-process scenarios on the stub's engine (no sockets): attitude steps and PX4's position controller.

Both drive ``sitl_stub.engine.Engine`` with real MAVLink frames (SET_ATTITUDE_TARGET,
SET_POSITION_TARGET_LOCAL_NED) in lockstep fashion (10 ms of vehicle time per set-point) and measure
on what the vehicle publishes (its estimate), as a companion would. Used by ``tools/px4_calibrate.py``.
"""

from __future__ import annotations

import math
from typing import Any, Mapping

import numpy as np
from pymavlink.dialects.v20 import common as mavlink2

from sitl_stub import quat
from sitl_stub.engine import Engine
from sitl_stub.modes import Mode
from sitl_stub.params import VehicleParams

STEP_S = 0.01  # vehicle time per set-point
SMOOTH_N = 5  # samples (4 ms apart) averaged for the step response
MASK_ATTITUDE = 0b0000_0111  # ignore body rates: attitude + thrust
MASK_PVA = 0b1000_0000_0000  # position, velocity, acceleration, yaw (ignore yaw rate)
MASK_PV = 0b1001_1100_0000  # position, velocity, yaw (ignore acceleration and yaw rate)


class Driver:
    """An engine of ``profile`` plus a MAVLink encoder for a client (sysid 255)."""

    def __init__(self, profile: str, seed: int = 0, overrides: Mapping[str, float] | None = None,
                 **vehicle: Any) -> None:
        self.engine = Engine(VehicleParams.for_profile(profile).replace(**vehicle), seed=seed,
                             param_overrides=overrides or {})
        self.mav = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
        self.steps = int(round(STEP_S / self.engine.dt_s))

    def hover_at(self, altitude_m: float = 2.5, settle_s: float = 3.0) -> None:
        """Arm, take off to ``altitude_m`` and hold for ``settle_s`` (the autopilot's own modes)."""
        ap, e = self.engine.autopilot, self.engine
        ap.preflight.prearm_delay_s = 0.0  # arms at once: the pre-arm checks pass at boot (the px4 profile waits 5 s)
        ap.arm(e.t_s)
        e.params.set("MIS_TAKEOFF_ALT", altitude_m)
        ap.takeoff(math.nan, 0.0, e.t_s)
        self.advance(settle_s + altitude_m / e.params["MPC_TKO_SPEED"])

    def advance(self, seconds: float, message: Any = None) -> None:
        """Send ``message`` (if any) every 10 ms of vehicle time and run the physics in between."""
        e = self.engine
        for _ in range(int(round(seconds / STEP_S))):
            if message is not None:
                e.receive(message.pack(self.mav))
            for _ in range(self.steps):
                e.step()
            e.outbox.clear()

    def offboard(self) -> None:
        self.engine.autopilot.set_mode(Mode.OFFBOARD, self.engine.t_s)


def attitude_step(profile: str, roll_rad: float, seed: int = 0, repeats: int = 1, **vehicle: Any) -> dict[str, float]:
    """Roll step of ``roll_rad`` by SET_ATTITUDE_TARGET while hovering; times from the set-point (ms).

    Measured on the published roll relative to its mean over the last 0.5 s before the step, as a
    moving average of SMOOTH_N samples (20 ms) and averaged over ``repeats`` flights (seeds ``seed``,
    ``seed + 1`` ...) so that the vehicle's jitter from gyro noise (a few mrad) does not bias the peak:
    onset = first sample beyond 20 %, 63 % and 90 % rise, overshoot (%), mean after 1 s."""
    t, r = _step_curve(profile, roll_rad, seed, **vehicle)
    for k in range(1, repeats):
        r = r + _step_curve(profile, roll_rad, seed + k, **vehicle)[1]
    r = r / repeats
    first = (lambda level: float(t[np.argmax(r >= level)] * 1e3))  # noqa: E731
    return {"roll_rad": roll_rad, "onset_ms": first(0.2), "rise63_ms": first(0.63), "rise90_ms": first(0.9),
            "overshoot_pct": float((r.max() - 1.0) * 100.0), "final": float(np.mean(r[t > 1.0]))}


def _step_curve(profile: str, roll_rad: float, seed: int, **vehicle: Any) -> tuple[np.ndarray, np.ndarray]:
    """(time since the step set-point s, smoothed roll response normalised by the step)."""
    d = Driver(profile, seed, **vehicle)
    d.hover_at()
    e, mav = d.engine, d.mav
    hover = e.vehicle.hover_thrust
    level = mav.set_attitude_target_encode(0, 1, 1, MASK_ATTITUDE, (1.0, 0.0, 0.0, 0.0), 0, 0, 0, hover)
    d.advance(0.2, level)
    d.offboard()
    pre = _sample(d, 1.5, level)
    step = mav.set_attitude_target_encode(0, 1, 1, MASK_ATTITUDE, quat.from_euler(roll_rad, 0.0, 0.0), 0, 0, 0,
                                          hover / math.cos(roll_rad))
    t0 = e.t_s
    post = _sample(d, 1.5, step)[:374]  # same length whatever the seed
    base = float(np.mean(pre[pre[:, 0] > pre[-1, 0] - 0.5, 1]))
    smooth = np.convolve(post[:, 1], np.ones(SMOOTH_N) / SMOOTH_N, mode="same")[SMOOTH_N:-SMOOTH_N]
    return post[SMOOTH_N:-SMOOTH_N, 0] - t0, (smooth - base) / roll_rad


def _sample(d: Driver, seconds: float, message: Any) -> np.ndarray:
    """(t, published roll) at every new estimate while streaming ``message``."""
    e, rows = d.engine, []
    for _ in range(int(round(seconds / STEP_S))):
        e.receive(message.pack(d.mav))
        for _ in range(d.steps):
            e.step()
            o = e.observation()
            if not rows or o.t_s > rows[-1][0]:
                rows.append((o.t_s, o.euler_rad[0]))
        e.outbox.clear()
    return np.array(rows)


def position_target_flight(profile: str, duration_s: float = 30.0, with_accel: bool = True, rate_hz: float = 50.0,
                           seed: int = 0, settle_s: float = 5.0, **vehicle: Any) -> dict[str, float]:
    """PX4's own position controller on the spiral: SET_POSITION_TARGET_LOCAL_NED (p, v, a or p, v; yaw) at
    ``rate_hz`` from the spiral anchored at the hover point. RMS of |p - p_ref| (published position at
    each set-point's time) and tilt RMS (published attitude) after ``settle_s``."""
    from ddpi_mav.quad.reference import Spiral  # the companion's reference

    d = Driver(profile, seed, **vehicle)
    d.hover_at()
    e, mav = d.engine, d.mav
    o = e.observation()
    ref = Spiral().anchored_at(o.p_ned_m)
    every = max(1, int(round(1.0 / (rate_hz * STEP_S))))
    mask = MASK_PVA if with_accel else MASK_PV
    errors, tilts, t0, msg = [], [], e.t_s, None
    for k in range(int(round(duration_s / STEP_S))):
        t = k * STEP_S
        if k % every == 0:
            r = ref(t)
            msg = mav.set_position_target_local_ned_encode(0, 1, 1, mavlink2.MAV_FRAME_LOCAL_NED, mask,
                                                           *r.p_ned_m, *r.v_ned_m_s, *r.a_ned_m_s2, 0.0, 0.0)
            if k == 0:
                e.receive(msg.pack(mav))
                d.offboard()
            if t >= settle_s:
                o = e.observation()
                errors.append(np.asarray(o.p_ned_m) - ref(o.t_s - t0).p_ned_m)
                tilts.append(math.acos(max(-1.0, min(1.0, math.cos(o.euler_rad[0]) * math.cos(o.euler_rad[1])))))
        d.advance(STEP_S, msg)
    err = np.array(errors)
    return {"rms_m": float(np.sqrt(np.mean(np.sum(err**2, axis=1)))),
            "tilt_rms_deg": float(np.degrees(np.sqrt(np.mean(np.square(tilts))))),
            "mode": e.autopilot.mode.name}


def pd_flight(profile: str, kp: float = 4.0, kd: float = 4.0, feedforward: bool = False, duration_s: float = 30.0,
              seed: int = 0, settle_s: float = 5.0, **vehicle: Any) -> dict[str, float]:
    """The companion's PD behaviour policy (hover thrust MPC_THR_HOVER) in :func:`policy_flight`."""
    from ddpi_mav.quad.behaviour import AttitudePD, BehaviourPolicy, PositionPD

    return policy_flight(profile, lambda e: BehaviourPolicy(PositionPD(kp, kd, feedforward), AttitudePD(),
                                                             e.params["MPC_THR_HOVER"]),
                         duration_s, seed, settle_s, **vehicle)


def policy_flight(profile: str, make_policy: Any, duration_s: float = 30.0, seed: int = 0, settle_s: float = 5.0,
                  **vehicle: Any) -> dict[str, float]:
    """A companion policy (``make_policy(engine)``: PD, learned laws; inner autopilot) flown in-process at 100 Hz
    on the spiral anchored at the hover point, on the published state. RMS of |p - p_ref| on the published
    position (m) and on the stub's truth (``true_rms_m``), tilt RMS (deg), body-rate RMS (rad/s), RMS roll / pitch
    error against the attitude set-point (deg) and the dominant roll frequency above 0.5 Hz."""
    from ddpi_mav.offboard.control import CascadeController, VehicleState
    from ddpi_mav.quad.reference import Spiral

    d = Driver(profile, seed, **vehicle)
    d.hover_at()
    e, mav = d.engine, d.mav
    ctl = CascadeController(make_policy(e))
    ref = Spiral().anchored_at(e.observation().p_ned_m)
    rows, t0, in_force = [], e.t_s, np.zeros(2)  # in_force: roll, pitch of the set-point last sent
    for k in range(int(round(duration_s / STEP_S))):
        o, truth = e.observation(), e.truth()
        state = VehicleState(o.t_s, np.asarray(o.p_ned_m), np.asarray(o.v_ned_m_s), np.asarray(o.euler_rad),
                             np.asarray(o.omega_frd_rad_s))
        r = ref(max(0.0, o.t_s - t0))
        out = ctl.step(state, r, None)
        msg = mav.set_attitude_target_encode(0, 1, 1, MASK_ATTITUDE, [float(c) for c in out.q_wxyz], 0, 0, 0,
                                             float(out.thrust))
        if k == 0:
            e.receive(msg.pack(mav))
            d.offboard()
        if k * STEP_S >= settle_s:
            true_ref = ref(max(0.0, truth.t_boot_s - t0)).p_ned_m
            rows.append((*(np.asarray(o.p_ned_m) - r.p_ned_m), *o.euler_rad[:2], *o.omega_frd_rad_s,
                         *(np.asarray(truth.p_ned_m) - true_ref), *(np.asarray(o.euler_rad[:2]) - in_force)))
        in_force = np.asarray(out.euler_d_rad[:2], float)
        d.advance(STEP_S, msg)
    a = np.array(rows)
    tilt = np.arccos(np.clip(np.cos(a[:, 3]) * np.cos(a[:, 4]), -1.0, 1.0))
    rp = np.degrees(np.sqrt(np.mean(a[:, 11:13] ** 2, axis=0)))
    return {"rms_m": float(np.sqrt(np.mean(np.sum(a[:, :3] ** 2, axis=1)))),
            "true_rms_m": float(np.sqrt(np.mean(np.sum(a[:, 8:11] ** 2, axis=1)))),
            "tilt_rms_deg": float(np.degrees(np.sqrt(np.mean(tilt**2)))),
            "rate_rms_rad_s": float(np.sqrt(np.mean(np.sum(a[:, 5:8] ** 2, axis=1)))),
            "roll_error_rms_deg": float(rp[0]), "pitch_error_rms_deg": float(rp[1]),
            "roll_peak_hz": dominant_hz(a[:, 3], 1.0 / STEP_S), "mode": e.autopilot.mode.name}


def dominant_hz(x: np.ndarray, sample_hz: float, above_hz: float = 0.5) -> float:
    """Frequency of the largest spectral peak of ``x`` above ``above_hz`` (Hz)."""
    x = np.asarray(x, float) - np.mean(x)
    f = np.fft.rfftfreq(len(x), 1.0 / sample_hz)
    p = np.abs(np.fft.rfft(x * np.hanning(len(x))))
    keep = f > above_hz
    return float(f[keep][np.argmax(p[keep])]) if keep.any() else math.nan
