"""The autopilot's own position controller as the flown policy (``fly --policy autopilot``), pure.

Each step sends the reference itself as SET_POSITION_TARGET_LOCAL_NED (frame LOCAL_NED): position
(m), velocity (m/s) and, with ``setpoint="pva"``, acceleration (m/s^2) NED, plus the reference yaw
(rad). The autopilot's position controller (PX4: MPC_XY_P, MPC_XY_VEL_*, MPC_Z_*, its own tilt
and speed limits) closes the loop: this is the baseline a PX4 user would fly instead of a learned
law. Nothing is computed here; the companion's tilt and thrust limits do not apply (the autopilot's
own do), the geofence and the watchdog of the streamer do.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ddpi_mav.errors import ConfigError
from ddpi_mav.offboard.control import StepOutput, VehicleState
from ddpi_mav.quad.behaviour import Exploration
from ddpi_mav.quad.reference import ReferencePoint

#: what the set-point carries: position+velocity+acceleration, or position+velocity
AUTOPILOT_SETPOINTS = ("pva", "pv")
POSITION_MODE = "position"  # StreamConfig.inner of such a flight


@dataclass(frozen=True)
class AutopilotPolicy:
    """The autopilot's position controller; ``hover_thrust`` is only recorded (the autopilot uses its own)."""

    setpoint: str = "pva"
    hover_thrust: float = 0.5

    def __post_init__(self) -> None:
        if self.setpoint not in AUTOPILOT_SETPOINTS:
            raise ConfigError(f"autopilot set-point must be one of {', '.join(AUTOPILOT_SETPOINTS)}, got {self.setpoint!r}")

    def describe(self) -> dict:
        return {"kind": "autopilot", "setpoint": self.setpoint, "message": "SET_POSITION_TARGET_LOCAL_NED",
                "frame": "LOCAL_NED", "hover_thrust": self.hover_thrust}


@dataclass
class PositionTargetController:
    """One step: the reference as a position target; the same interface as ``CascadeController``."""

    policy: AutopilotPolicy = field(default_factory=AutopilotPolicy)
    exploration: Exploration = field(default_factory=Exploration)
    inner: str = POSITION_MODE
    kind: str = "position"

    def __post_init__(self) -> None:
        if self.exploration.position is not None or self.exploration.attitude is not None:
            raise ConfigError("the autopilot policy flies without exploration")

    def step(self, state: VehicleState, ref: ReferencePoint, t_explore_s: float | None) -> StepOutput:
        """The target of reference point ``ref`` (``state`` and ``t_explore_s`` are not used)."""
        nan3 = np.full(3, math.nan)
        p, v = np.asarray(ref.p_ned_m, float), np.asarray(ref.v_ned_m_s, float)
        a = np.asarray(ref.a_ned_m_s2, float) if self.policy.setpoint == "pva" else None
        u = a if a is not None else nan3
        return StepOutput(u, u, None, math.nan, nan3, nan3, None, np.zeros(3), None, False,
                          position_target=(p, v, a, float(ref.yaw_rad)))
