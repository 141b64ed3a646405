"""The flight log records of one set-point tick: the set-point, ``/ddpi/reference`` (the reference point, the
cascade's desired attitude and commanded acceleration, NED, radians, seconds of vehicle boot time) and
``/ddpi/excitation`` (the exploration added, per loop, while tracking)."""

from __future__ import annotations

from typing import Any

from ddpi_mav.flightlog import schema as topics
from ddpi_mav.offboard.control import StepOutput, VehicleState
from ddpi_mav.quad.reference import ReferencePoint
from ddpi_mav.samples import SetpointSample


def write_step(log: Any, phase: str, state: VehicleState, sp: SetpointSample, ref: ReferencePoint,
               out: StepOutput, t_track: float | None, exploration: Any, t_samples_s: tuple[float, float]) -> None:
    """Write one tick; ``t_track`` is the time into tracking (None before), ``t_samples_s`` the boot times
    of the ATTITUDE and LOCAL_POSITION_NED samples the state came from."""
    t, now = state.t_boot_s, sp.t_send_ns
    log.write_setpoint(sp)
    log.write(topics.REFERENCE_TOPIC, {
        "t_boot_s": t, "t_send_ns": now, "phase": phase, "t_ref_s": t_track,
        "p_ned_m": ref.p_ned_m, "v_ned_m_s": ref.v_ned_m_s, "a_ned_m_s2": ref.a_ned_m_s2,
        "yaw_d_rad": float(ref.yaw_rad), "euler_d_rad": out.euler_d_rad, "euler_rate_d_rad_s": out.euler_rate_d_rad_s,
        "u_p_cmd_ned_m_s2": out.u_p_cmd_ned_m_s2, "u_p_ned_m_s2": out.u_p_ned_m_s2, "saturated": out.saturated,
        "t_attitude_s": t_samples_s[0], "t_position_s": t_samples_s[1],
    }, now)
    if t_track is not None and exploration.position is not None:
        log.write(topics.EXCITATION_TOPIC, {"t_boot_s": t, "loop": "position", "value": out.excitation_position,
                                            "t_explore_s": t_track}, now)
    if t_track is not None and exploration.attitude is not None and out.excitation_attitude is not None:
        log.write(topics.EXCITATION_TOPIC, {"t_boot_s": t, "loop": "attitude",
                                            "value": out.excitation_attitude, "t_explore_s": t_track}, now)
