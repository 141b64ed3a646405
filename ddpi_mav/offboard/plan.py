"""Flight configuration, planning against the vehicle's first state, and the flight result.

:class:`StreamConfig` holds every streamer setting; :func:`plan_flight` waits for telemetry and
resolves the reference origin, the climb into the reference and the geofence; a flight ends
with a :class:`FlightResult`.
"""

from __future__ import annotations

import asyncio
import math
import time
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ddpi_mav.errors import CommandError, FlightError
from ddpi_mav.offboard.safety import BatteryLimits, Geofence, Limits, StopReason, Watchdog
from ddpi_mav.quad.reference import Reference, transition_to
from ddpi_mav.samples import SetpointSample

#: telemetry requested before streaming (Hz); a set-point echo faster than the set-points = one per set-point.
#: Only the echo of the inner mode flown is requested (the other one would stream the onboard controller).
DEFAULT_TELEMETRY_RATES_HZ: dict[str, float] = {
    "ATTITUDE": 250.0, "LOCAL_POSITION_NED": 250.0, "ATTITUDE_TARGET": 1000.0, "ACTUATOR_CONTROL_TARGET": 1000.0,
}
ECHO_OF_INNER = {"autopilot": "ATTITUDE_TARGET", "torque": "ACTUATOR_CONTROL_TARGET"}


def telemetry_requests(config: "StreamConfig") -> dict[str, float]:
    """The rates to request for a flight: the configured ones minus the echo of the other inner mode.

    A position-target flight (``inner="position"``) asks for no ACTUATOR_CONTROL_TARGET and for the
    autopilot's ATTITUDE_TARGET (its position controller's output) at most at the set-point rate.
    """
    if config.inner == "position":
        rates = {k: v for k, v in config.telemetry_rates_hz.items() if k != ECHO_OF_INNER["torque"]}
        if "ATTITUDE_TARGET" in rates:
            rates["ATTITUDE_TARGET"] = min(rates["ATTITUDE_TARGET"], config.rate_hz)
        return rates
    other = ECHO_OF_INNER["torque" if config.inner == "autopilot" else "autopilot"]
    return {k: v for k, v in config.telemetry_rates_hz.items() if k != other}
#: time-stamped streams that show how far the vehicle clock has got (PING, TIMESYNC excluded: they echo
#: the sender's clock)
CLOCK_STREAMS = ("ATTITUDE", "LOCAL_POSITION_NED", "ATTITUDE_QUATERNION", "GLOBAL_POSITION_INT",
                 "ATTITUDE_TARGET", "ACTUATOR_CONTROL_TARGET", "HIGHRES_IMU")


def newest_stream_time(vehicle: Any) -> float:
    """The newest vehicle boot time (s) carried by the autopilot's telemetry streams (-inf if none)."""
    newest = -math.inf
    for name in CLOCK_STREAMS:
        entry = vehicle.latest(name)
        if entry is not None:
            msg = entry[0]
            t = msg.time_boot_ms * 1e-3 if hasattr(msg, "time_boot_ms") else msg.time_usec * 1e-6
            newest = max(newest, t)
    return newest


_WAIT_S = 0.1  # wall seconds between watchdog checks while waiting for telemetry


@dataclass(frozen=True)
class StreamConfig:
    """Streamer settings. Times are vehicle seconds unless named ``*_wall_s``."""

    rate_hz: float = 100.0
    inner: str = "autopilot"  # "autopilot" | "torque" (CascadeController) | "position" (PositionTargetController)
    limits: Limits = field(default_factory=Limits)
    watchdog: Watchdog = field(default_factory=Watchdog)
    prestream_s: float = 1.0
    takeoff: bool = True
    climb_speed_m_s: float = 1.0
    origin_relative: bool = True  # the reference origin is relative to where the vehicle starts
    stop_mode: str = "HOLD"
    telemetry_rates_hz: dict[str, float] = field(default_factory=lambda: dict(DEFAULT_TELEMETRY_RATES_HZ))
    geofence: Geofence | None = None  # None: the flight's path grown by geofence_margin_m
    geofence_margin_m: float = 5.0
    engage_timeout_wall_s: float = 10.0
    ready_timeout_wall_s: float = 60.0  # wait this long for the vehicle to report ready to arm
    battery: BatteryLimits = field(default_factory=BatteryLimits)
    stop_timeout_wall_s: float = 5.0
    first_state_timeout_wall_s: float = 5.0
    progress_period_wall_s: float = 1.0
    fallback_wall_s: float = 0.02  # wait this long for the due state, then use any newer one

    def state_rate_hz(self) -> float:
        """The slower of the ATTITUDE and LOCAL_POSITION_NED rates requested."""
        rates = [self.telemetry_rates_hz.get(k, 0.0) for k in ("ATTITUDE", "LOCAL_POSITION_NED")]
        return min(rates) if min(rates) > 0 else self.rate_hz

    def describe(self) -> dict:
        return {
            "rate_hz": self.rate_hz, "inner": self.inner, "limits": self.limits.describe(),
            "watchdog": self.watchdog.describe(), "prestream_s": self.prestream_s, "takeoff": self.takeoff,
            "climb_speed_m_s": self.climb_speed_m_s, "origin_relative": self.origin_relative,
            "stop_mode": self.stop_mode, "telemetry_rates_hz": dict(self.telemetry_rates_hz),
            "ready_timeout_wall_s": self.ready_timeout_wall_s, "battery": self.battery.describe(),
        }


@dataclass(frozen=True)
class Progress:
    """What the streamer reports about once per ``progress_period_wall_s``."""

    phase: str
    elapsed_s: float  # vehicle seconds into the current phase (prestream, engage, climb or track)
    error_m: float  # current position error (NaN before tracking)
    rms_error_m: float
    rate_hz: float  # set-points per vehicle second over the last report interval
    waiting: str = ""  # what the engage phase waits for (ready to arm), "" when nothing


@dataclass(frozen=True)
class FlightPlan:
    """A flight resolved against the vehicle's starting state (see :func:`plan_flight`)."""

    start_ned_m: tuple[float, float, float]
    reference: Reference
    climb: Reference | None
    duration_s: float
    geofence: Geofence

    def describe(self) -> dict:
        return {"start_ned_m": list(self.start_ned_m), "reference": self.reference.params(),
                "climb": None if self.climb is None else self.climb.params(), "duration_s": self.duration_s,
                "geofence": self.geofence.describe()}


@dataclass(frozen=True)
class FlightResult:
    """How a flight ended, its tracking errors (tracking phase, vehicle time) and loop timing."""

    stop_reason: StopReason
    detail: str
    engaged: bool
    phase: str
    tracking_t_s: np.ndarray
    tracking_error_m: np.ndarray
    timing: dict
    log_path: str | None = None
    t_stop_ns: int = 0  # host time the stop reason was decided (before HOLD/LAND was requested)

    def rms_error_m(self, last_s: float | None = None) -> float:
        """RMS position error over the tracking phase, or over its last ``last_s`` seconds."""
        t, e = self.tracking_t_s, self.tracking_error_m
        if last_s is not None and t.size:
            e = e[t >= t[-1] - last_s]
        return float(np.sqrt(np.mean(e**2))) if e.size else math.nan

    @property
    def tracking_s(self) -> float:
        return float(self.tracking_t_s[-1]) if self.tracking_t_s.size else 0.0


async def request_telemetry(vehicle: Any, rates_hz: dict[str, float]) -> dict[str, int]:
    """SET_MESSAGE_INTERVAL for each message; the MAV_RESULT per name (failures are not fatal)."""
    results = {}
    for name, rate in rates_hz.items():
        try:
            results[name] = await vehicle.request_message_interval(name, rate)
        except CommandError:
            results[name] = -1
    return results


def idle_setpoint(inner: str) -> SetpointSample:
    """Level, zero-thrust set-point of the inner mode's kind (sent only while waiting for telemetry);
    for a position-target flight a zero-velocity target (position and yaw ignored)."""
    if inner == "position":
        return SetpointSample(0.0, time.time_ns(), "position", None, math.nan, v_ned_m_s=(0.0, 0.0, 0.0))
    if inner == "autopilot":
        return SetpointSample(0.0, time.time_ns(), "attitude", (1.0, 0.0, 0.0, 0.0), 0.0)
    return SetpointSample(0.0, time.time_ns(), "actuator", None, 0.0, (0.0, 0.0, 0.0))


async def plan_flight(vehicle: Any, reference: Reference, duration_s: float, config: StreamConfig,
                      commander: Any = None) -> FlightPlan:
    """Wait for the first state and resolve the reference, climb and geofence against it.

    With a ``commander``, idle set-points go out every 0.1 s once 0.3 s passed without telemetry:
    a lockstep vehicle only advances (and sends telemetry) when set-points arrive; any other
    vehicle ignores them (disarmed, not in OFFBOARD).
    """
    start = time.monotonic()
    # an autopilot that beats but sends no attitude or position yet is still starting its estimator (PX4 in its
    # first seconds, before EKF2 has a position): part of getting ready, so it gets the ready timeout too
    wait_s = max(config.first_state_timeout_wall_s, config.ready_timeout_wall_s)
    while vehicle.attitude is None or vehicle.position is None:
        if time.monotonic() - start > wait_s:
            missing = " and ".join(name for name, value in (("ATTITUDE", vehicle.attitude),
                                                            ("LOCAL_POSITION_NED", vehicle.position)) if value is None)
            raise FlightError(f"no {missing} from the vehicle within {wait_s:g} s (its estimator is not running or "
                              "has no position yet: not ready); nothing was armed")
        if commander is not None and time.monotonic() - start > 0.3:
            await commander.send_setpoint(idle_setpoint(config.inner))
        await asyncio.sleep(0.1)
    start = tuple(float(x) for x in vehicle.position.p_ned_m)
    if config.origin_relative:
        reference = replace(reference, origin_ned_m=tuple(a + b for a, b in zip(reference.origin_ned_m, start)))
    climb = transition_to(start, reference, config.climb_speed_m_s) if config.takeoff else None
    fence = config.geofence
    if fence is None:
        t = np.linspace(0.0, duration_s, max(2, int(duration_s * 20)))
        points = [reference(t).p_ned_m, np.array([start])]
        if climb is not None:
            points.append(climb(np.linspace(0.0, climb.duration_s, 50)).p_ned_m)
        fence = Geofence.around(np.concatenate(points), config.geofence_margin_m)
    return FlightPlan(start, reference, climb, float(duration_s), fence)
