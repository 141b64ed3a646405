"""PX4's multicopter Orbit mode (DO_ORBIT -> nav state ORBIT, ``FlightTaskOrbit``), simplified (pure).

The vehicle circles ``center_ne`` at ``radius_m`` (clockwise seen from above when the command's radius is
positive) at the tangential speed, limited so the centripetal acceleration stays within MPC_ACC_HOR,
holding the altitude; a radial P term (MPC_XY_P) pulls it onto the circle. Yaw behaviour (DO_ORBIT p3):
0 front to the centre, 1 the heading at the start, 2 uncontrolled (no yaw set-point), 3 front along
the tangent, 4 (RC) as 1. NED metres, m/s, radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sitl_stub.control import Vec3

MIN_RADIUS_M = 1.0
DEFAULT_SPEED_M_S = 1.0  # PX4 FlightTaskOrbit default tangential speed
YAW_TO_CENTER, YAW_HOLD_INITIAL, YAW_UNCONTROLLED, YAW_TANGENT = 0, 1, 2, 3


@dataclass(frozen=True)
class Orbit:
    """One orbit: centre (N, E), altitude (D), radius, tangential speed, direction and yaw behaviour."""

    center_ne: tuple[float, float]
    d_m: float
    radius_m: float
    speed_m_s: float
    clockwise: bool
    yaw_behaviour: int
    initial_yaw_rad: float

    @classmethod
    def from_command(cls, radius: float, speed: float, yaw_behaviour: float, center_ne: tuple[float, float],
                     d_m: float, p: Vec3, yaw: float, acc_max: float) -> "Orbit":
        """DO_ORBIT parameters (NaN: the current position, altitude or default speed) at position ``p``."""
        r = abs(radius) if math.isfinite(radius) and abs(radius) >= MIN_RADIUS_M else max(MIN_RADIUS_M, 1.0)
        v = abs(speed) if math.isfinite(speed) and speed != 0 else DEFAULT_SPEED_M_S
        v = min(v, math.sqrt(acc_max * r))
        center = center_ne if all(math.isfinite(c) for c in center_ne) else (p[0], p[1])
        mode = int(yaw_behaviour) if math.isfinite(yaw_behaviour) and 0 <= yaw_behaviour <= 3 else YAW_HOLD_INITIAL
        return cls(center, d_m if math.isfinite(d_m) else p[2], r, v, not radius < 0, mode, yaw)

    def setpoint(self, p: Vec3, kp: float) -> tuple[tuple[float, float], tuple[float, float], float]:
        """(velocity N/E, centripetal acceleration N/E, yaw or NaN) at position ``p``."""
        rn, re = p[0] - self.center_ne[0], p[1] - self.center_ne[1]
        dist = math.hypot(rn, re)
        un, ue = (rn / dist, re / dist) if dist > 1e-6 else (1.0, 0.0)
        tn, te = (-ue, un) if self.clockwise else (ue, -un)
        radial = kp * (self.radius_m - dist)
        v = (self.speed_m_s * tn + radial * un, self.speed_m_s * te + radial * ue)
        a_c = self.speed_m_s ** 2 / self.radius_m
        acc = (-a_c * un, -a_c * ue)
        if self.yaw_behaviour == YAW_TO_CENTER:
            yaw = math.atan2(-ue, -un)
        elif self.yaw_behaviour == YAW_TANGENT:
            yaw = math.atan2(te, tn)
        elif self.yaw_behaviour == YAW_UNCONTROLLED:
            yaw = math.nan
        else:
            yaw = self.initial_yaw_rad
        return v, acc, yaw
