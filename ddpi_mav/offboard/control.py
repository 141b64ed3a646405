"""One control step of the cascade, pure: state + reference -> saturated set-point and what to log.

position loop: ``u_p = policy.position_input(x_p, x_pd, a_d) + exploration``, tilt-limited, then
``(q_d, thrust) = thrust_attitude_from_accel(u_p, yaw_d, hover_thrust)``;
attitude loop (``inner="torque"`` only): ``torque = policy.attitude_input(x_a, x_ad) + exploration``,
clipped, where ``x_ad`` holds the Euler angles of ``q_d`` and their rate (a backward
difference over consecutive steps, on vehicle time).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ddpi_mav import frames
from ddpi_mav.offboard.safety import Limits, clip_thrust, clip_torque, limit_tilt
from ddpi_mav.quad.behaviour import Exploration, Policy
from ddpi_mav.quad.cascade import thrust_attitude_from_accel
from ddpi_mav.quad.reference import ReferencePoint
from ddpi_mav.samples import SetpointSample

FloatArray = NDArray[np.float64]
INNER_MODES = ("autopilot", "torque")


def interleave(values: FloatArray, rates: FloatArray) -> FloatArray:
    """``[v0, r0, v1, r1, v2, r2]`` from two (3,) vectors (the loop-state ordering)."""
    return np.stack([np.asarray(values, float), np.asarray(rates, float)], axis=-1).reshape(-1)


@dataclass(frozen=True)
class VehicleState:
    """The state a step is computed from; ``t_boot_s`` is the older of the two samples' times."""

    t_boot_s: float
    p_ned_m: FloatArray
    v_ned_m_s: FloatArray
    euler_rad: FloatArray
    omega_frd_rad_s: FloatArray

    @classmethod
    def from_samples(cls, attitude, position) -> "VehicleState":
        """From an ``AttitudeSample`` and a ``PositionSample`` (ddpi_mav.samples)."""
        return cls(
            t_boot_s=min(attitude.t_boot_s, position.t_boot_s),
            p_ned_m=np.asarray(position.p_ned_m, float),
            v_ned_m_s=np.asarray(position.v_ned_m_s, float),
            euler_rad=np.array([attitude.roll_rad, attitude.pitch_rad, attitude.yaw_rad]),
            omega_frd_rad_s=np.asarray(attitude.omega_frd_rad_s, float),
        )

    def x_p(self) -> FloatArray:
        """Position-loop state ``[pn, vn, pe, ve, pd, vd]``."""
        return interleave(self.p_ned_m, self.v_ned_m_s)

    def x_a(self) -> FloatArray:
        """Attitude-loop state ``[phi, phidot, theta, thetadot, psi, psidot]`` (Euler rates)."""
        return interleave(self.euler_rad, frames.euler_rates_from_body_rates(self.euler_rad, self.omega_frd_rad_s))


@dataclass(frozen=True)
class StepOutput:
    """Everything one step decided. Set-point fields are after saturation."""

    u_p_cmd_ned_m_s2: FloatArray  # policy + exploration, before the tilt limit
    u_p_ned_m_s2: FloatArray  # after the tilt limit
    q_wxyz: FloatArray | None  # None for a position target
    thrust: float  # clipped to the limits
    euler_d_rad: FloatArray
    euler_rate_d_rad_s: FloatArray
    torque: FloatArray | None  # clipped; None in autopilot mode
    excitation_position: FloatArray
    excitation_attitude: FloatArray | None
    saturated: bool
    #: kind "position" only: (p_ned_m, v_ned_m_s, a_ned_m_s2 or None, yaw_rad) sent as the autopilot's target
    position_target: tuple[FloatArray, FloatArray, FloatArray | None, float] | None = None


def _vec(values: FloatArray | None) -> tuple[float, ...] | None:
    return None if values is None else tuple(float(x) for x in values)


def setpoint_from(out: StepOutput, kind: str, t_boot_s: float, t_send_ns: int) -> SetpointSample:
    """The set-point of one step's output (``kind`` attitude, actuator or position)."""
    if kind == "position":
        p, v, a, yaw = out.position_target  # type: ignore[misc]
        return SetpointSample(t_boot_s, t_send_ns, kind, None, math.nan, None, _vec(p), _vec(v), _vec(a), float(yaw))
    q = _vec(out.q_wxyz) if kind == "attitude" else None
    return SetpointSample(t_boot_s, t_send_ns, kind, q, float(out.thrust), _vec(out.torque))  # type: ignore[arg-type]


def echo_values(setpoint: SetpointSample) -> tuple[float, ...] | None:
    """The values the autopilot echoes for a set-point (ATTITUDE_TARGET q + thrust, ACTUATOR_CONTROL_TARGET
    controls 0..3); None for a position target (POSITION_TARGET_LOCAL_NED is periodic, not an echo)."""
    if setpoint.kind == "attitude":
        return (*setpoint.q_wxyz, setpoint.thrust)  # type: ignore[misc]
    if setpoint.kind == "actuator":
        return (*setpoint.torque, setpoint.thrust)  # type: ignore[misc]
    return None


@dataclass
class CascadeController:
    """Runs the position loop and (torque mode) the attitude loop each step; keeps the last attitude set-point."""

    policy: Policy
    limits: Limits = field(default_factory=Limits)
    inner: str = "autopilot"
    exploration: Exploration = field(default_factory=Exploration)
    _last: tuple[float, FloatArray, FloatArray] | None = field(default=None, init=False, repr=False)
    _thrust: float = field(default=0.5, init=False, repr=False)  # the last thrust set-point (the one in force)

    def __post_init__(self) -> None:
        if self.inner not in INNER_MODES:
            raise ValueError(f"inner mode must be one of {INNER_MODES}, got {self.inner!r}")

    @property
    def kind(self) -> str:
        """The set-point kind it produces: ``"attitude"`` (autopilot inner loop) or ``"actuator"`` (torque)."""
        return "attitude" if self.inner == "autopilot" else "actuator"

    def step(self, state: VehicleState, ref: ReferencePoint, t_explore_s: float | None) -> StepOutput:
        """One step; ``t_explore_s`` is the exploration time (None: no exploration this step)."""
        explore = t_explore_s is not None
        e_pos = self.exploration.position_at(t_explore_s) if explore else np.zeros(3)
        observe = getattr(self.policy, "observe", None)
        if observe is not None:  # a law with a state of its own (inner loop, consistent velocity: autopilot path)
            observe(state.t_boot_s, state.p_ned_m, state.v_ned_m_s, state.euler_rad, state.omega_frd_rad_s, self._thrust)
        u_cmd = np.asarray(self.policy.position_input(state.x_p(), ref.x_d(), ref.a_ned_m_s2), float) + e_pos
        u_sat = limit_tilt(u_cmd, self.limits)
        q_d, thrust_raw = thrust_attitude_from_accel(u_sat, float(ref.yaw_rad), self.policy.hover_thrust)
        thrust = float(clip_thrust(thrust_raw, self.limits))
        self._thrust = thrust
        euler_d, rate_d = self._attitude_reference(state.t_boot_s, q_d)
        torque = e_att = None
        saturated = bool(np.any(np.abs(u_sat - u_cmd) > 1e-12) or abs(thrust - float(thrust_raw)) > 1e-12)
        if self.inner == "torque":
            e_att = self.exploration.attitude_at(t_explore_s) if explore else np.zeros(3)
            raw = np.asarray(self.policy.attitude_input(state.x_a(), interleave(euler_d, rate_d)), float) + e_att
            torque = clip_torque(raw, self.limits)
            saturated = saturated or bool(np.any(torque != raw))
        return StepOutput(u_cmd, u_sat, q_d, thrust, euler_d, rate_d, torque, e_pos, e_att, saturated)

    def _attitude_reference(self, t_s: float, q_d: FloatArray) -> tuple[FloatArray, FloatArray]:
        euler_d = frames.euler_from_quat(q_d)
        rate_d = np.zeros(3)
        if self._last is not None:
            t_prev, euler_prev, rate_prev = self._last
            dt = t_s - t_prev
            rate_d = frames.wrap_pi(euler_d - euler_prev) / dt if dt > 0 else rate_prev
        self._last = (t_s, euler_d, rate_d)
        return euler_d, rate_d
