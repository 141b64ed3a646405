"""What a PX4 ULog tells about a flight beyond tracking a reference (pure: a FlightLog in, a dict out).

- ``modes_s``: armed time per PX4 mode (from ``/vehicle/heartbeat``, i.e. ``vehicle_status.nav_state``), s.
- ``attitude_setpoint``: PX4's attitude loop, measured attitude minus ``vehicle_attitude_setpoint`` at each
  logged set-point (the attitude interpolated at its time; so it includes the loop's lag), armed in OFFBOARD,
  RMS and mean per Euler angle, deg.
- ``estimate_vs_truth``: EKF2's estimate minus the simulator's ground truth (``*_groundtruth``, SITL only),
  over the armed time in OFFBOARD (all armed time if none): mean and std of the NED position (m), velocity
  (m/s) and roll / pitch / yaw (deg) errors. Only ``report`` reads ground truth; nothing that trains or flies.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ddpi_mav.flightlog import FlightLog
from ddpi_mav.flightlog.ulog import euler_angles, interpolate
from ddpi_mav.frames import wrap_pi
from ddpi_mav.link.px4_modes import decode_custom_mode

DEG = 180.0 / math.pi
PX4 = "/px4/"


def px4_metrics(log: FlightLog) -> dict[str, Any] | None:
    """The figures above for a log holding PX4's uORB topics (a ULog, alone or paired); None otherwise."""
    if not any(name.startswith(PX4) for name in log.topics):
        return None
    hb = log.topics.get("/vehicle/heartbeat")
    out: dict[str, Any] = {}
    windows: list[tuple[float, float]] = []
    if hb is not None and len(hb) >= 2 and "nav_state" in hb:
        out["modes_s"], windows, armed = _modes(hb)
        windows = windows or armed
    sp, att = log.topics.get(PX4 + "vehicle_attitude_setpoint"), log.topics.get(PX4 + "vehicle_attitude")
    if sp is not None and att is not None and len(sp) >= 2 and len(att) >= 2:
        t = sp["t_boot_s"]
        e = wrap_pi(_interp(t, att["t_boot_s"], euler_angles(att["q"])) - euler_angles(sp["q_d"]))
        out["attitude_setpoint"] = _stats(t, e * DEG, windows, ("roll_deg", "pitch_deg", "yaw_deg"), rms=True)
    truth = _truth(log, windows)
    if truth:
        out["estimate_vs_truth"] = truth
    return out


def _modes(hb: Any) -> tuple[dict[str, float], list[tuple[float, float]], list[tuple[float, float]]]:
    """Armed seconds per mode, the armed OFFBOARD intervals and the armed intervals."""
    t = hb["t_boot_s"]
    names = [decode_custom_mode(int(m)) for m in hb["custom_mode"]]
    armed = hb["base_mode"] >= 128
    modes: dict[str, float] = {}
    offboard, armed_iv = [], []
    for k in range(len(t) - 1):
        if armed[k]:
            modes[names[k]] = modes.get(names[k], 0.0) + float(t[k + 1] - t[k])
            armed_iv.append((float(t[k]), float(t[k + 1])))
            if names[k] == "OFFBOARD":
                offboard.append((float(t[k]), float(t[k + 1])))
    return {k: round(v, 3) for k, v in modes.items()}, offboard, armed_iv


def _truth(log: FlightLog, windows: list[tuple[float, float]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    pos, pos_gt = log.topics.get(PX4 + "vehicle_local_position"), log.topics.get(PX4 + "vehicle_local_position_groundtruth")
    if pos is not None and pos_gt is not None and len(pos_gt) >= 2:
        t = pos_gt["t_boot_s"]
        for key, cols in (("position_m", ("x", "y", "z")), ("velocity_m_s", ("vx", "vy", "vz"))):
            est = interpolate(t, pos["t_boot_s"], np.stack([pos[c] for c in cols], 1))
            out[key] = _stats(t, est - np.stack([pos_gt[c] for c in cols], 1), windows, ("north", "east", "down"))
    att, att_gt = log.topics.get(PX4 + "vehicle_attitude"), log.topics.get(PX4 + "vehicle_attitude_groundtruth")
    if att is not None and att_gt is not None and len(att_gt) >= 2:
        t = att_gt["t_boot_s"]
        e = wrap_pi(_interp(t, att["t_boot_s"], euler_angles(att["q"])) - euler_angles(att_gt["q"]))
        out["attitude_deg"] = _stats(t, e * DEG, windows, ("roll", "pitch", "yaw"))
    return out


def _stats(t: np.ndarray, e: np.ndarray, windows: list[tuple[float, float]], axes: tuple[str, ...],
           rms: bool = False) -> dict[str, Any]:
    """Mean and std (or RMS and mean) per axis of the finite rows of ``e`` inside ``windows``."""
    inside = np.zeros(len(t), bool) if windows else np.ones(len(t), bool)
    for a, b in windows:
        inside |= (t >= a) & (t <= b)
    e = e[inside & np.all(np.isfinite(e), axis=1)]
    out: dict[str, Any] = {"samples": int(e.shape[0]), "window_s": round(sum(b - a for a, b in windows), 3)}
    if e.shape[0]:
        first = np.sqrt(np.mean(e**2, 0)) if rms else e.mean(0)
        second = e.mean(0) if rms else e.std(0)
        names = ("rms", "mean") if rms else ("mean", "std")
        out.update({names[0]: dict(zip(axes, map(float, first))), names[1]: dict(zip(axes, map(float, second)))})
    return out


def _interp(t: np.ndarray, t_src: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Linear interpolation at ``t`` (NaN outside the samples), the third (yaw) column unwrapped first."""
    v = np.array(values, float)
    ok = np.isfinite(v[:, 2])
    v[ok, 2] = np.unwrap(v[ok, 2])
    return interpolate(t, t_src, v)


def px4_markdown(px4: dict[str, Any]) -> list[str]:
    """Markdown lines of :func:`px4_metrics`."""
    lines = ["", "## What PX4 logged (ULog)", ""]
    if px4.get("modes_s"):
        lines.append("Armed time per mode: " + ", ".join(f"{k} {v:.1f} s" for k, v in px4["modes_s"].items()))
    sp = px4.get("attitude_setpoint")
    if sp and sp["samples"]:
        lines.append(f"PX4 attitude loop (attitude - vehicle_attitude_setpoint, {sp['samples']} set-points): RMS "
                     + ", ".join(f"{k} {v:.2f}" for k, v in sp["rms"].items()))
    for key, what in (("position_m", "position [m]"), ("velocity_m_s", "velocity [m/s]"), ("attitude_deg", "attitude [deg]")):
        s = (px4.get("estimate_vs_truth") or {}).get(key)
        if s and s["samples"]:
            lines.append(f"EKF2 estimate - ground truth, {what}: mean "
                         + ", ".join(f"{k} {v:+.3f}" for k, v in s["mean"].items())
                         + "; std " + ", ".join(f"{k} {v:.3f}" for k, v in s["std"].items()))
    return lines
