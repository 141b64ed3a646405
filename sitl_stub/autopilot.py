"""PX4-like mode machine of the stub: modes, arming, failsafes, and which onboard control law runs
(``onboard_control``); pure: state, times and values in, values out.

Times are simulated boot seconds. ``update(x, landed, t)`` runs once per physics step and returns the
``Actuation`` for the step starting at ``t``; a set-point received before it takes effect in that step.
Mode/arming changes and status texts are queued in ``events`` for the server to send.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

from sitl_stub import quat
from sitl_stub.control import Vec3
from sitl_stub.dynamics import REST_STATE, State
from sitl_stub.modes import (ACCEPTED, LANDED_IN_AIR, LANDED_ON_GROUND, LANDED_TAKEOFF, LANDING,
                             SEVERITY_CRITICAL, SEVERITY_INFO, TEMPORARILY_REJECTED, Mode)
from sitl_stub.navigator import Navigator, RtlPhase
from sitl_stub.onboard_control import (Actuation, actuator_actuation, attitude_actuation, position_actuation,
                                       stub_controllers)
from sitl_stub.preflight import FAIL_TEXT, Preflight
from sitl_stub.px4params import ParamTable
from sitl_stub.setpoints import ActuatorTarget, Applied, AttitudeTarget, PositionTarget, Target, normalise_target

TAKEOFF_ACCEPT_M = 0.1  # altitude error at which TAKEOFF completes and switches to HOLD


@dataclass(frozen=True)
class StatusText:
    severity: int
    text: str


HEARTBEAT = "heartbeat"  # event: send a heartbeat now


@dataclass
class _Flight:
    """Book-keeping of the current arming: times in simulated seconds."""

    armed_at_s: float = 0.0
    took_off: bool = False
    landed_since_s: float | None = None


class Autopilot:
    """Modes, arming, offboard proof of life and failsafe, and the onboard controllers."""

    def __init__(self, params: ParamTable, gravity_m_s2: float, dt_s: float,
                 controllers: Callable[[ParamTable, float, float], tuple[Any, Any]] | None = None,
                 preflight: Preflight | None = None) -> None:
        """``dt_s`` is the controllers' period; ``controllers(params, g, dt_s) -> (attitude, position)`` builds
        them (default: the stub's own ``control`` classes; the px4 profile passes PX4's); ``preflight``: the
        pre-arm delay and the battery."""
        self.preflight = preflight or Preflight()
        self._t_s = 0.0
        self._make = controllers or stub_controllers
        self.params = params
        self.gravity_m_s2 = gravity_m_s2
        self.dt_s = dt_s
        self.mode = Mode.HOLD
        self.armed = False
        self.failsafe = False
        self.events: list[object] = []
        self._x: State = REST_STATE
        self._landed = True
        self._flight = _Flight()
        self._last_sp_s = -math.inf
        self._latest: Target | None = None
        self._pending: Target | None = None
        self._active: Target | None = None
        self._takeoff_d = 0.0
        self.nav = Navigator(params, dt_s)
        self._param_version = -1
        self._refresh_params()

    # --- state --------------------------------------------------------------------------------
    @property
    def system_status(self) -> int:
        """MAV_STATE: STANDBY (3) disarmed, ACTIVE (4) armed, CRITICAL (5) armed in failsafe."""
        return (5 if self.failsafe else 4) if self.armed else 3

    @property
    def prearm_ok(self) -> bool:
        """PX4's SYS_STATUS PREARM_CHECK health: the pre-arm checks pass now."""
        return self.preflight.ready(self._t_s)

    @property
    def base_mode(self) -> int:
        return 1 | self.mode.mode_flags | (128 if self.armed else 0)

    def landed_state(self, landed: bool) -> int:
        """MAV_LANDED_STATE for EXTENDED_SYS_STATE."""
        if self.armed and self.mode is Mode.TAKEOFF:
            return LANDED_TAKEOFF
        if landed:
            return LANDED_ON_GROUND
        if self.armed and (self.mode is Mode.LAND or (self.mode is Mode.RTL and self.nav.phase is RtlPhase.LAND)):
            return LANDING
        return LANDED_IN_AIR

    @property
    def active_target(self) -> Target | None:
        """The offboard set-point last applied (acting while in OFFBOARD)."""
        return self._active

    def offboard_signal_ok(self, t: float) -> bool:
        """Proof of life: a set-point younger than COM_OF_LOSS_T."""
        return t - self._last_sp_s <= self.params["COM_OF_LOSS_T"]

    def _refresh_params(self) -> None:
        if self.params.version != self._param_version:
            self._param_version = self.params.version
            self.att, self.pos = self._make(self.params, self.gravity_m_s2, self.dt_s)

    def _text(self, severity: int, text: str) -> None:
        self.events.append(StatusText(severity, text))

    # --- commands -----------------------------------------------------------------------------
    def arm(self, t: float, force: bool = False) -> int:
        """COMPONENT_ARM_DISARM p1 = 1."""
        if self.armed:
            return ACCEPTED
        reason = None
        if not self.preflight.ready(t) and not force:
            self._text(SEVERITY_CRITICAL, FAIL_TEXT)
            return TEMPORARILY_REJECTED
        if not self._landed:
            reason = "vehicle in air"
        elif self.mode in (Mode.LAND, Mode.RTL):
            reason = f"not possible in {self.mode.name}"
        elif self.mode is Mode.OFFBOARD and not self.offboard_signal_ok(t):
            reason = "no offboard signal"
        if reason and not force:
            self._text(SEVERITY_CRITICAL, f"Arming denied: {reason}")
            return TEMPORARILY_REJECTED
        self.armed = True
        self._flight = _Flight(armed_at_s=t)
        self.att.reset()
        self.pos.reset()
        self.nav.latch(self._x, (0.0, 0.0))
        self.events.append(HEARTBEAT)
        self._text(SEVERITY_INFO, "Armed by external command")
        return ACCEPTED

    def disarm(self, t: float, force: bool = False, reason: str = "external command") -> int:
        """COMPONENT_ARM_DISARM p1 = 0 (refused in the air unless forced), or an auto-disarm."""
        if not self.armed:
            return ACCEPTED
        if not self._landed and not force:
            self._text(SEVERITY_CRITICAL, "Disarming denied: not landed")
            return TEMPORARILY_REJECTED
        self.armed = False
        self._active = None
        if self.mode in (Mode.LAND, Mode.RTL, Mode.TAKEOFF):
            self.mode = Mode.HOLD
        self.failsafe = False
        self.events.append(HEARTBEAT)
        self._text(SEVERITY_INFO, f"Disarmed by {reason}")
        return ACCEPTED

    def set_mode(self, mode: Mode | None, t: float) -> int:
        """DO_SET_MODE / SET_MODE. Modes needing RC or a mission are refused (TEMPORARILY_REJECTED)."""
        if mode is None or mode in (Mode.MANUAL, Mode.STABILIZED, Mode.ACRO, Mode.MISSION, Mode.READY):
            what = mode.name if mode else "unknown mode"
            self._text(SEVERITY_CRITICAL, f"Switching to {what} is currently not available")
            return TEMPORARILY_REJECTED
        if mode is Mode.OFFBOARD and not self.offboard_signal_ok(t):
            self._text(SEVERITY_CRITICAL, "Switching to Offboard is currently not available: no offboard signal")
            return TEMPORARILY_REJECTED
        if mode is Mode.TAKEOFF:
            return self.takeoff(math.nan, 0.0, t)
        self._enter(mode)
        return ACCEPTED

    def takeoff(self, alt_amsl_m: float, home_alt_m: float, t: float) -> int:
        """NAV_TAKEOFF: climb to ``alt_amsl_m`` at MPC_TKO_SPEED, then HOLD. As PX4, an altitude that is NaN or
        lower than MIS_TAKEOFF_ALT above home is raised to MIS_TAKEOFF_ALT."""
        rel = self.params["MIS_TAKEOFF_ALT"]
        if math.isfinite(alt_amsl_m):
            rel = max(rel, alt_amsl_m - home_alt_m)
        self._takeoff_d = min(self._x[2], 0.0) - rel if self._landed else -rel
        self._enter(Mode.TAKEOFF)
        return ACCEPTED

    def _enter(self, mode: Mode) -> None:
        self.failsafe = False
        if mode is self.mode:
            return
        self.mode = mode
        self.pos.reset()
        self.nav.latch(self._x, (self._x[3], self._x[4]))
        if mode is Mode.RTL:
            self.nav.start_rtl(self._x[0:3], self._landed)  # type: ignore[arg-type]
        if mode is Mode.OFFBOARD:
            self._pending = self._latest
        self.events.append(HEARTBEAT)

    def orbit(self, radius: float, speed: float, yaw_behaviour: float, center_ne: tuple[float, float], d_m: float,
              t: float) -> int:
        """DO_ORBIT: PX4 switches a multicopter to ORBIT (``sitl_stub.orbit``); NaN centre/altitude: here."""
        self.nav.start_orbit(radius, speed, yaw_behaviour, center_ne, d_m, self._x)
        self._enter(Mode.ORBIT)
        return ACCEPTED

    def reposition(self, p_ned_m: Vec3, yaw_rad: float, speed_m_s: float, change_mode: bool, t: float) -> int:
        """DO_REPOSITION: PX4's commander switches to Hold if asked; the navigator moves there only while armed
        (``Navigator.reposition``)."""
        if change_mode:
            self._enter(Mode.HOLD)
        if self.armed and self.mode is Mode.HOLD:
            self.nav.reposition(p_ned_m, yaw_rad, speed_m_s, self._x)
        return ACCEPTED

    # --- set-points ---------------------------------------------------------------------------
    def setpoint(self, target: Target, t: float) -> None:
        """Record an offboard set-point received at ``t``: proof of life; applied from the next step in OFFBOARD."""
        self._last_sp_s = t
        self._latest = target
        self._pending = target

    # --- per step -----------------------------------------------------------------------------
    def update(self, x: State, landed: bool, t: float) -> Actuation:
        """Run timers, failsafes and controllers for the step starting at ``t``."""
        self._x, self._landed, self._t_s = x, landed, t
        self.preflight.advance(t, self.armed)
        self._refresh_params()
        self._timers(x, landed, t)
        if not self.armed:
            self.att.reset()
            self.pos.reset()
            return Actuation()
        applied = None
        if self.mode is Mode.OFFBOARD and self._pending is not None:
            prev = self._active.thrust if isinstance(self._active, AttitudeTarget) else self.params["MPC_THR_HOVER"]
            self._active = normalise_target(self._pending, prev)  # type: ignore[arg-type]
            self._pending = None
            applied = Applied(t, self._active)
        out = self._control(x, landed)
        out.applied = applied
        return out

    def _timers(self, x: State, landed: bool, t: float) -> None:
        f = self._flight
        if self.armed:
            if not landed:
                f.took_off, f.landed_since_s = True, None
            elif f.landed_since_s is None:
                f.landed_since_s = t
        if self.mode is Mode.OFFBOARD and not self.offboard_signal_ok(t):
            self._offboard_lost()
        if self.armed and landed:
            prflt, land = self.params["COM_DISARM_PRFLT"], self.params["COM_DISARM_LAND"]
            if not f.took_off and prflt > 0 and t - f.armed_at_s >= prflt:
                self.disarm(t, reason="auto preflight disarming")
            elif f.took_off and land > 0 and f.landed_since_s is not None and t - f.landed_since_s >= land:
                self.disarm(t, reason="auto disarm on land")
        accept = self.params.get("NAV_MC_ALT_RAD")  # PX4's altitude acceptance, where the table has it
        accept_m = accept.value if accept is not None else TAKEOFF_ACCEPT_M
        if self.mode is Mode.TAKEOFF and self.armed and abs(x[2] - self._takeoff_d) < accept_m:
            self._enter(Mode.HOLD)
            self.nav.hold = ((self.nav.hold[0][0], self.nav.hold[0][1], self._takeoff_d), self.nav.hold[1])

    def _offboard_lost(self) -> None:
        action = int(self.params["COM_OBL_RC_ACT"])
        if action < 0:
            return
        self._text(SEVERITY_CRITICAL, "Failsafe activated: no offboard signal")
        if action in (6, 7):
            self._enter(Mode.HOLD)
            self.disarm(0.0, force=True, reason="offboard loss failsafe")
        else:
            self._enter({3: Mode.RTL, 4: Mode.LAND}.get(action, Mode.HOLD))
        self.failsafe = self.armed

    def _control(self, x: State, landed: bool) -> Actuation:
        mode, target = self.mode, self._active
        if mode is Mode.OFFBOARD and isinstance(target, AttitudeTarget):
            return attitude_actuation(self.att, x, target)
        if mode is Mode.OFFBOARD and isinstance(target, ActuatorTarget):
            return actuator_actuation(target)
        if mode is Mode.OFFBOARD and isinstance(target, PositionTarget):
            # PX4 PositionControl: an ignored yaw is the current yaw (no heading error; the rate loop holds
            # it), so a yaw rate set-point turns the vehicle at that rate (feed-forward only)
            yaw = target.yaw_rad if math.isfinite(target.yaw_rad) else quat.yaw_of(x[6:10])  # type: ignore[arg-type]
            return self._position_control(x, target.p_ned_m, target.v_ned_m_s, target.a_ned_m_s2, yaw,
                                          target.yaw_rate_rad_s)
        target = self.nav.auto_target(mode, x, landed, self._takeoff_d)
        if target is None:
            self.pos.reset()
            return Actuation()  # on the ground: motors at idle
        return self._position_control(x, target.p_ned_m, target.v_ned_m_s, target.a_ned_m_s2, target.yaw_rad,
                                      climb_max=target.climb_max_m_s)

    def _position_control(self, x: State, p_sp: Vec3, v_ff: Vec3, a_ff: Vec3, yaw_sp: float,
                          yaw_rate: float = math.nan, climb_max: float | None = None) -> Actuation:
        """``position_actuation`` with an unset yaw (NaN) held at the navigator's hold yaw."""
        yaw = yaw_sp if math.isfinite(yaw_sp) else self.nav.hold[1]
        return position_actuation(self.att, self.pos, x, p_sp, v_ff, a_ff, yaw, yaw_rate, climb_max)
