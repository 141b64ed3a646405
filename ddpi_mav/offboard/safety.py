"""Pure safety logic of the streamer: saturation, stop reasons, watchdog, geofence.

Nothing here reads a clock or a socket: ages and modes come in as values.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ddpi_mav.errors import ConfigError
from ddpi_mav.quad.cascade import GRAVITY_M_S2

FloatArray = NDArray[np.float64]
Vec3 = tuple[float, float, float]


class StopReason(enum.Enum):
    """Why a flight ended (logged by name in the last ``/ddpi/event``)."""

    DURATION_ELAPSED = "duration elapsed"
    LINK_LOST = "no heartbeat from the autopilot"
    STALE_STATE = "telemetry stopped or fell behind"
    OFFBOARD_REJECTED = "the autopilot refused OFFBOARD"
    OFFBOARD_LEFT = "the vehicle left OFFBOARD (pilot or failsafe took over)"
    USER_ABORT = "stopped by the user"
    GEOFENCE = "the vehicle left the geofence box"
    ARM_REJECTED = "the autopilot refused to arm"
    NOT_READY = "the vehicle did not report ready to arm (pre-arm checks) within the timeout"
    LOW_BATTERY = "the battery fell below the threshold"
    PILOT_TAKEOVER = "the pilot took over (RC mode switch to a manual mode)"
    ERROR = "an unexpected error in the companion (the vehicle was told to stop)"


@dataclass(frozen=True)
class Limits:
    """Set-point limits: tilt (rad), thrust range (0..1), |torque| per axis (normalised)."""

    tilt_max_rad: float = math.radians(35.0)
    thrust_min: float = 0.0
    thrust_max: float = 1.0
    torque_max: Vec3 = (1.0, 1.0, 1.0)
    min_vertical_fraction: float = 0.2  # keep at least this fraction of g of upward specific thrust

    def __post_init__(self) -> None:
        if not 0.0 < self.tilt_max_rad <= math.pi / 2:
            raise ConfigError(f"tilt limit must be in (0, 90] deg, got {math.degrees(self.tilt_max_rad):g} deg")
        if not 0.0 <= self.thrust_min < self.thrust_max <= 1.0:
            raise ConfigError(f"thrust limits must satisfy 0 <= min < max <= 1, got {self.thrust_min}, {self.thrust_max}")
        if any(not 0.0 < t <= 1.0 for t in self.torque_max):
            raise ConfigError(f"torque limits must be in (0, 1], got {self.torque_max}")

    def describe(self) -> dict:
        return {
            "tilt_max_deg": math.degrees(self.tilt_max_rad),
            "thrust_min": self.thrust_min,
            "thrust_max": self.thrust_max,
            "torque_max": list(self.torque_max),
        }


def limit_tilt(u_p_ned_m_s2: ArrayLike, limits: Limits, gravity_m_s2: float = GRAVITY_M_S2) -> FloatArray:
    """``u_p`` (…, 3) changed as little as needed so the thrust axis tilts at most ``tilt_max_rad``.

    The vertical part has priority (as in PX4's position controller): the upward specific
    thrust ``g - u_d`` is kept at least ``min_vertical_fraction * g``, then the horizontal part is
    scaled down to ``tan(tilt_max) * (g - u_d)``.
    """
    u = np.array(u_p_ned_m_s2, dtype=float)
    spec_z = np.maximum(gravity_m_s2 - u[..., 2], limits.min_vertical_fraction * gravity_m_s2)
    horiz = np.linalg.norm(u[..., :2], axis=-1)
    max_h = math.tan(min(limits.tilt_max_rad, math.radians(89.9))) * spec_z
    scale = np.where(horiz > max_h, max_h / np.where(horiz > 0, horiz, 1.0), 1.0)
    u[..., :2] *= scale[..., None]
    u[..., 2] = gravity_m_s2 - spec_z
    return u


def clip_thrust(thrust: ArrayLike, limits: Limits) -> FloatArray:
    """Normalised thrust clipped to ``[thrust_min, thrust_max]``."""
    return np.clip(np.asarray(thrust, dtype=float), limits.thrust_min, limits.thrust_max)


def clip_torque(torque: ArrayLike, limits: Limits) -> FloatArray:
    """Normalised torques (…, 3) clipped per axis to ``±torque_max``."""
    cap = np.asarray(limits.torque_max, dtype=float)
    return np.clip(np.asarray(torque, dtype=float), -cap, cap)


@dataclass(frozen=True)
class Watchdog:
    """Link and telemetry thresholds (s). ``link_loss_s`` and ``stale_wall_s`` are wall time."""

    link_loss_s: float = 1.5
    stale_wall_s: float = 0.5
    stale_vehicle_s: float = 0.5
    max_latency_s: float = 0.5

    def check(
        self, heartbeat_age_s: float, telemetry_age_wall_s: float, state_age_vehicle_s: float,
        latency_s: float = 0.0,
    ) -> StopReason | None:
        """LINK_LOST, STALE_STATE or None.

        Telemetry that stops together with the heartbeats is a lost link, not stale state: it is
        STALE_STATE only if a heartbeat arrived after the last telemetry (the autopilot is alive
        but not streaming), if the state lags the vehicle clock by more than ``stale_vehicle_s``,
        or if set-points take effect more than ``max_latency_s`` (vehicle time) after the state
        they were computed from (the companion fell behind the vehicle).
        """
        if heartbeat_age_s > self.link_loss_s:
            return StopReason.LINK_LOST
        if telemetry_age_wall_s > self.stale_wall_s and heartbeat_age_s < telemetry_age_wall_s:
            return StopReason.STALE_STATE
        if state_age_vehicle_s > self.stale_vehicle_s or latency_s > self.max_latency_s:
            return StopReason.STALE_STATE
        return None

    def describe(self) -> dict:
        return {"link_loss_s": self.link_loss_s, "stale_wall_s": self.stale_wall_s,
                "stale_vehicle_s": self.stale_vehicle_s, "max_latency_s": self.max_latency_s}


#: PX4 modes a pilot selects (RC switch, a ground station's mode button); the companion never requests them
PILOT_MODES = frozenset({"MANUAL", "ALTCTL", "POSCTL", "STABILIZED", "ACRO", "RATTITUDE"})
MAV_STATE_CRITICAL = 5  # PX4's HEARTBEAT system_status while a failsafe is active


def check_mode(offboard_engaged: bool, mode: str | None, armed: bool | None,
               system_status: int | None = None) -> StopReason | None:
    """Once OFFBOARD was seen: PILOT_TAKEOVER for a pilot's mode (:data:`PILOT_MODES`) while armed and
    no failsafe is active, OFFBOARD_LEFT for any other mode, a failsafe's switch (PX4's offboard-loss
    failsafe selects POSCTL by default, ``COM_OBL_RC_ACT`` = 0; ``system_status`` CRITICAL) or disarmed."""
    if not offboard_engaged or (mode == "OFFBOARD" and armed is not False):
        return None
    if mode in PILOT_MODES and armed is not False and system_status != MAV_STATE_CRITICAL:
        return StopReason.PILOT_TAKEOVER
    return StopReason.OFFBOARD_LEFT


@dataclass(frozen=True)
class BatteryLimits:
    """Stop below ``min_remaining_pct`` (%, 0 = off) or ``min_voltage_v`` (V, total pack; 0 = off)."""

    min_remaining_pct: float = 15.0
    min_voltage_v: float = 0.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.min_remaining_pct < 100.0:
            raise ConfigError(f"battery threshold must be in [0, 100) %, got {self.min_remaining_pct:g}")
        if not (self.min_voltage_v >= 0.0 and math.isfinite(self.min_voltage_v)):
            raise ConfigError(f"battery voltage threshold must be >= 0 V, got {self.min_voltage_v:g}")

    def check(self, remaining_pct: float | None, voltage_v: float | None) -> str | None:
        """The LOW_BATTERY detail, or None; an unknown value (None) is not checked."""
        if remaining_pct is not None and remaining_pct < self.min_remaining_pct:
            return f"battery {remaining_pct:.0f} % remaining, below {self.min_remaining_pct:g} %"
        if voltage_v is not None and voltage_v < self.min_voltage_v:
            return f"battery {voltage_v:.2f} V, below {self.min_voltage_v:g} V"
        return None

    def describe(self) -> dict:
        return {"min_remaining_pct": self.min_remaining_pct, "min_voltage_v": self.min_voltage_v}


def battery_reading(battery_status: object | None, sys_status: object | None) -> tuple[float | None, float | None]:
    """(remaining %, pack voltage V) from BATTERY_STATUS (remaining) and SYS_STATUS; None where unknown.

    MAVLink's "unknown": remaining -1, voltage_battery UINT16_MAX (mV). BATTERY_STATUS wins for the
    remaining charge (PX4 fills SYS_STATUS from the same battery).
    """
    remaining = None
    for msg in (battery_status, sys_status):
        value = getattr(msg, "battery_remaining", -1) if msg is not None else -1
        if value is not None and value >= 0:
            remaining = float(value)
            break
    mv = getattr(sys_status, "voltage_battery", 0xFFFF) if sys_status is not None else 0xFFFF
    voltage = None if mv in (0xFFFF, None) or mv <= 0 else mv / 1000.0
    return remaining, voltage


@dataclass(frozen=True)
class Geofence:
    """Axis-aligned NED box (m); positions outside it stop the flight with GEOFENCE."""

    min_ned_m: Vec3
    max_ned_m: Vec3

    def __post_init__(self) -> None:
        if any(lo >= hi for lo, hi in zip(self.min_ned_m, self.max_ned_m)):
            raise ConfigError(f"geofence box is empty: min {self.min_ned_m}, max {self.max_ned_m}")

    def contains(self, p_ned_m: ArrayLike) -> bool:
        p = np.asarray(p_ned_m, dtype=float)
        return bool(np.all(p >= self.min_ned_m) and np.all(p <= self.max_ned_m))

    @classmethod
    def around(cls, points_ned_m: ArrayLike, margin_m: float) -> "Geofence":
        """The bounding box of ``points_ned_m`` (N, 3) grown by ``margin_m`` on every side."""
        pts = np.asarray(points_ned_m, dtype=float).reshape(-1, 3)
        lo, hi = pts.min(axis=0) - margin_m, pts.max(axis=0) + margin_m
        return cls(tuple(float(x) for x in lo), tuple(float(x) for x in hi))

    def describe(self) -> dict:
        return {"min_ned_m": list(self.min_ned_m), "max_ned_m": list(self.max_ned_m)}
