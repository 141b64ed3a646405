"""PX4 navigator-like set-points for the stub's auto modes (pure: state and parameters in, set-points out).

* Horizontal moves (Hold after a reposition, Return, Land) fly towards the target at
  ``min(cruise, sqrt(2 a d), MPC_XY_P d)``: at most the cruise speed (MPC_XY_CRUISE, DO_CHANGE_SPEED or the
  reposition's own speed, capped by MPC_XY_VEL_MAX), braking at MPC_ACC_HOR so the vehicle stops at the
  target; the velocity set-point changes at most at MPC_ACC_HOR, as PX4's trajectory generator (which also
  limits jerk; the stub does not).
* Return (RTL, PX4 v1.14 ``rtl.cpp``): climb to the return altitude (RTL_RETURN_ALT above home, lowered near
  home by the RTL_CONE_ANG cone within RTL_MIN_DIST, never below 2 NAV_ACC_RAD outside the acceptance
  radius, never below the current altitude) at MPC_Z_V_AUTO_UP, fly home at that altitude, land there.
* Landing descends at MPC_Z_V_AUTO_DN above MPC_LAND_ALT1, MPC_LAND_SPEED below MPC_LAND_ALT2, linear in between.

NED metres, m/s, radians; heights are metres above home (the local origin).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

from sitl_stub import quat
from sitl_stub.control import Vec3
from sitl_stub.dynamics import State
from sitl_stub.modes import Mode
from sitl_stub.orbit import Orbit
from sitl_stub.px4params import ParamTable

NAN = math.nan
REACHED_M = 0.1  # altitude error at which a climb counts as done
RETURN_ACCEPT_M = 0.5  # horizontal distance from home at which the return turns into the landing


@dataclass(frozen=True)
class AutoTarget:
    """Input to the onboard position controller: position (NaN = velocity only on that axis), velocity
    feed-forward (NED), yaw, and an optional climb-rate limit (m/s)."""

    p_ned_m: Vec3
    v_ned_m_s: Vec3
    yaw_rad: float
    climb_max_m_s: float | None = None
    a_ned_m_s2: Vec3 = (NAN, NAN, NAN)


class RtlPhase(Enum):
    CLIMB = "climb"
    RETURN = "return"
    LAND = "land"


def approach_velocity(p: Vec3, target_ne: tuple[float, float], speed_max: float, acc_max: float,
                      kp: float) -> tuple[float, float]:
    """Horizontal velocity (N, E) towards ``target_ne`` that brakes to a stop there."""
    dn, de = target_ne[0] - p[0], target_ne[1] - p[1]
    d = math.hypot(dn, de)
    if d < 1e-9:
        return 0.0, 0.0
    v = min(speed_max, math.sqrt(2.0 * acc_max * d), kp * d)
    return v * dn / d, v * de / d


def descent_speed(height_m: float, params: ParamTable) -> float:
    """PX4 land descent speed (m/s, down) at ``height_m`` above home."""
    slow, fast = params["MPC_LAND_SPEED"], params["MPC_Z_V_AUTO_DN"]
    alt1, alt2 = params["MPC_LAND_ALT1"], params["MPC_LAND_ALT2"]
    if height_m <= alt2 or alt1 <= alt2:
        return slow if height_m <= alt2 else fast
    if height_m >= alt1:
        return fast
    return slow + (fast - slow) * (height_m - alt2) / (alt1 - alt2)


def return_altitude(dist_m: float, height_m: float, params: ParamTable) -> float:
    """PX4 v1.14 multicopter return altitude above home for a vehicle ``dist_m`` from home at ``height_m``."""
    ret, cone = params["RTL_RETURN_ALT"], params["RTL_CONE_ANG"]
    if cone <= 0:
        return max(height_m, ret)
    acc = params["NAV_ACC_RAD"]
    alt = ret
    if dist_m <= acc:
        alt = 2.0 * dist_m
    else:
        if dist_m <= params["RTL_MIN_DIST"]:
            alt = min(dist_m / math.tan(math.radians(min(max(cone, 1.0), 89.0))), alt)
        alt = max(alt, 2.0 * acc)
    return max(alt, height_m)


class Navigator:
    """Set-points of the auto modes: the Hold (or reposition) target, cruise speed, Return phases, Orbit."""

    def __init__(self, params: ParamTable, dt_s: float) -> None:
        self.params = params
        self.dt_s = dt_s
        self._v_ne = (0.0, 0.0)  # horizontal velocity set-point of the last step
        self._a_ne = (0.0, 0.0)  # its rate of change: the acceleration feed-forward
        self.cruise_m_s: float | None = None  # DO_CHANGE_SPEED (None: MPC_XY_CRUISE)
        self.phase = RtlPhase.LAND
        self._rtl_alt_m = 0.0
        self._climb_ne = (0.0, 0.0)
        self.hold: tuple[Vec3, float] = ((0.0, 0.0, 0.0), 0.0)  # Hold target (NED) and yaw
        self.hold_speed_m_s: float | None = None  # a reposition's own speed
        self._orbit: Orbit | None = None

    def speed_limit(self, override_m_s: float | None = None) -> float:
        """Horizontal cruise speed (m/s) of the auto modes."""
        speed = override_m_s or self.cruise_m_s or self.params["MPC_XY_CRUISE"]
        return min(speed, self.params["MPC_XY_VEL_MAX"])

    def latch(self, x: State, v_ne: tuple[float, float]) -> None:
        """On a mode change or arming: hold here with this heading; the velocity set-point starts at ``v_ne``."""
        self.hold = ((x[0], x[1], x[2]), quat.yaw_of(x[6:10]))  # type: ignore[arg-type]
        self.hold_speed_m_s = None
        self._v_ne = v_ne
        self._a_ne = (0.0, 0.0)

    def reposition(self, p_ned_m: Vec3, yaw_rad: float, speed_m_s: float, x: State) -> None:
        """DO_REPOSITION in Hold (PX4 navigator): NaN components keep the current position; a NaN yaw faces the
        target (MPC_YAW_MODE 0) when it is farther than NAV_ACC_RAD, else keeps the heading; a speed > 0
        replaces the cruise speed for this move."""
        n, e, d = (c if math.isfinite(c) else x[k] for k, c in enumerate(p_ned_m))
        if not math.isfinite(yaw_rad):
            far = math.hypot(n - x[0], e - x[1]) > self.params["NAV_ACC_RAD"]
            yaw_rad = math.atan2(e - x[1], n - x[0]) if far else quat.yaw_of(x[6:10])  # type: ignore[arg-type]
        self.hold = ((n, e, d), yaw_rad)
        self.hold_speed_m_s = speed_m_s if speed_m_s > 0 else None

    def start_orbit(self, radius: float, speed: float, yaw_behaviour: float, center_ne: tuple[float, float],
                    d_m: float, x: State) -> None:
        """DO_ORBIT parameters, at the vehicle's state ``x``."""
        self._orbit = Orbit.from_command(radius, speed, yaw_behaviour, center_ne, d_m, x[0:3],  # type: ignore[arg-type]
                                         quat.yaw_of(x[6:10]), self.params["MPC_ACC_HOR"])  # type: ignore[arg-type]

    def auto_target(self, mode: Mode, x: State, landed: bool, takeoff_d: float) -> AutoTarget | None:
        """The set-point of a non-offboard mode, or None for motors at idle on the ground."""
        p, ((hn, he, hd), yaw) = x[0:3], self.hold
        if mode is Mode.TAKEOFF:
            return AutoTarget((hn, he, takeoff_d), (0.0, 0.0, 0.0), yaw, self.params["MPC_TKO_SPEED"])
        if mode is Mode.RTL and (self.phase is not RtlPhase.LAND or not landed):
            return self.rtl(p, yaw)  # type: ignore[arg-type]
        if landed:
            return None
        if mode is Mode.ORBIT and self._orbit is not None:
            return self.orbit(self._orbit, p, quat.yaw_of(x[6:10]))  # type: ignore[arg-type]
        if mode is Mode.LAND:
            return self.land(p, (hn, he), yaw)  # type: ignore[arg-type]
        return self.move(p, (hn, he), hd, yaw, speed_m_s=self.hold_speed_m_s)  # type: ignore[arg-type]

    def ramped(self, v_ne: tuple[float, float]) -> tuple[float, float]:
        """``v_ne`` approached from the last step's set-point at no more than MPC_ACC_HOR (that rate of change
        is the acceleration feed-forward of the next ``AutoTarget``)."""
        dvn, dve = v_ne[0] - self._v_ne[0], v_ne[1] - self._v_ne[1]
        dv, step = math.hypot(dvn, dve), self.params["MPC_ACC_HOR"] * self.dt_s
        if dv > step:
            dvn, dve = dvn * step / dv, dve * step / dv
        self._v_ne = (self._v_ne[0] + dvn, self._v_ne[1] + dve)
        self._a_ne = (dvn / self.dt_s, dve / self.dt_s)
        return self._v_ne

    def start_rtl(self, p: Vec3, landed: bool) -> None:
        """On entering Return: the return altitude and the first phase (PX4 stays landed when landed)."""
        dist, height = math.hypot(p[0], p[1]), -p[2]
        self._rtl_alt_m = return_altitude(dist, height, self.params)
        self._climb_ne = (p[0], p[1])
        if landed:
            self.phase = RtlPhase.LAND
        elif height < self.params["RTL_RETURN_ALT"]:
            self.phase = RtlPhase.CLIMB
        else:
            self.phase = RtlPhase.RETURN

    def move(self, p: Vec3, target_ne: tuple[float, float], d_sp: float, yaw: float, v_down: float = NAN,
             speed_m_s: float | None = None, climb_max: float | None = None) -> AutoTarget:
        """Fly horizontally to ``target_ne`` (braking there) holding ``d_sp``, or descending at ``v_down``."""
        g = self.params
        vn, ve = self.ramped(approach_velocity(p, target_ne, self.speed_limit(speed_m_s), g["MPC_ACC_HOR"],
                                                g["MPC_XY_P"]))
        acc = (self._a_ne[0], self._a_ne[1], NAN)
        if math.isfinite(v_down):
            return AutoTarget((NAN, NAN, NAN), (vn, ve, v_down), yaw, a_ned_m_s2=acc)
        return AutoTarget((NAN, NAN, d_sp), (vn, ve, 0.0), yaw, climb_max, acc)

    def rtl(self, p: Vec3, yaw: float) -> AutoTarget:
        """The Return set-point for the current phase (advancing the phase when one is done)."""
        if self.phase is RtlPhase.CLIMB and -p[2] >= self._rtl_alt_m - REACHED_M:
            self.phase = RtlPhase.RETURN
        if self.phase is RtlPhase.RETURN and math.hypot(p[0], p[1]) < RETURN_ACCEPT_M:
            self.phase = RtlPhase.LAND
        if self.phase is RtlPhase.CLIMB:
            return self.move(p, self._climb_ne, -self._rtl_alt_m, yaw, climb_max=self.params["MPC_Z_V_AUTO_UP"])
        if self.phase is RtlPhase.RETURN:
            return self.move(p, (0.0, 0.0), -self._rtl_alt_m, yaw)
        return self.land(p, (0.0, 0.0), yaw)

    def orbit(self, orbit: Orbit, p: Vec3, yaw: float) -> AutoTarget:
        """Circle as ``orbit`` says (an uncontrolled yaw keeps ``yaw``, the current heading)."""
        v, acc, yaw_sp = orbit.setpoint(p, self.params["MPC_XY_P"])
        vn, ve = self.ramped(v)
        return AutoTarget((NAN, NAN, orbit.d_m), (vn, ve, 0.0), yaw_sp if math.isfinite(yaw_sp) else yaw,
                          a_ned_m_s2=(acc[0], acc[1], NAN))

    def land(self, p: Vec3, target_ne: tuple[float, float], yaw: float) -> AutoTarget:
        """Descend at PX4's landing speed for the height while staying over ``target_ne``."""
        return self.move(p, target_ne, NAN, yaw, v_down=descent_speed(-p[2], self.params))
