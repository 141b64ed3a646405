"""The offboard streamer: a fixed-rate set-point loop paced on the vehicle clock, with a watchdog.

Sequence (all set-points computed by one :class:`~ddpi_mav.offboard.control.CascadeController`):

1. ``prestream``: hold the start position, stream for ``prestream_s`` of vehicle time;
2. ``engage``: keep streaming while arming and requesting OFFBOARD (a background task) until
   the heartbeat shows OFFBOARD;
3. ``climb`` (``takeoff=True``): a quintic transition from the start position into the
   reference's initial state;
4. ``track``: the reference for ``duration_s`` with exploration (if any);

then on any :class:`~ddpi_mav.offboard.safety.StopReason`: stop streaming, request HOLD (or
LAND), log the reason as the last ``/ddpi/event``. Tick ``k`` is computed as soon as both an
ATTITUDE and a LOCAL_POSITION_NED stamped at or after its due vehicle time have arrived, so
real-time, accelerated and lockstep vehicles all work; every set-point carries ``t_boot_s`` =
the vehicle time of the state it came from and ``t_send_ns`` = host time just before sending.
"""

from __future__ import annotations

import asyncio
import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from ddpi_mav.errors import DdpiError, LinkError
from ddpi_mav.link.vehicle import TelemetryTimeout
from ddpi_mav.offboard.control import CascadeController, VehicleState, echo_values, setpoint_from
from ddpi_mav.offboard.plan import FlightPlan, FlightResult, Progress, StreamConfig, newest_stream_time
from ddpi_mav.offboard.arming import Arming
from ddpi_mav.offboard.safety import StopReason, battery_reading, check_mode
from ddpi_mav.offboard.step_log import write_step
from ddpi_mav.offboard.stopping import disarm_if_grounded, request_stop
from ddpi_mav.offboard.timing import EchoLatency, LoopStats, TickSchedule
from ddpi_mav.quad.reference import Hover, ReferencePoint
from ddpi_mav.samples import SetpointSample


class Streamer:
    """One flight; build it and ``await streamer.run()``. See the module docstring."""

    def __init__(self, vehicle: Any, commander: Any, controller: CascadeController, plan: FlightPlan,
                 config: StreamConfig, log: Any = None, abort: asyncio.Event | None = None,
                 progress: Callable[[Progress], None] | None = None) -> None:
        self.vehicle, self.commander, self.controller, self.plan = vehicle, commander, controller, plan
        self.config, self.log, self.abort, self.on_progress = config, log, abort, progress
        self.kind = controller.kind
        self.stats = LoopStats(1.0 / config.rate_hz)
        self.latency = EchoLatency()
        self.resends = 0
        self._last_setpoint: SetpointSample | None = None
        self.phase = "prestream"
        self.engaged = False
        self.armed_here = False  # this flight armed the vehicle (it was disarmed before)
        self._armed_before: bool | None = None  # the vehicle's arming state when engaging began
        self._hold = Hover(origin_ned_m=plan.start_ned_m, yaw_rad=plan.reference.yaw_rad)
        self._t_phase0 = math.nan
        self._t_last = math.nan
        self._engage_task: asyncio.Task | None = None
        self._errors: list[tuple[float, float]] = []
        self._progress_next = 0.0
        self._progress_index = 0
        self._arming = Arming(vehicle, commander, config.ready_timeout_wall_s, self._event)

    # -- the loop ----------------------------------------------------------------------------------
    async def run(self) -> FlightResult:
        """Fly until a stop reason; always ends with the stop requested and the reason logged."""
        self._event("start", plan=self.plan.describe())
        error: BaseException | None = None
        self.vehicle.add_listener(self._on_echo)
        try:
            reason, detail = await self._loop()
        except asyncio.CancelledError:
            reason, detail = StopReason.USER_ABORT, "cancelled"
        except LinkError as exc:
            reason, detail = StopReason.LINK_LOST, str(exc)
        except Exception as exc:  # noqa: BLE001 - stop the vehicle safely, then re-raise
            reason, detail, error = StopReason.ERROR, f"{type(exc).__name__}: {exc}", exc
        finally:
            detected_ns = time.time_ns()
            self.vehicle.remove_listener(self._on_echo)
            if self._engage_task is not None and not self._engage_task.done():
                self._engage_task.cancel()
        stop_result = await self._request_stop(reason)
        disarm_result = await self._disarm_if_grounded(reason)
        self._event("stop", stop_reason=reason.name, detail=detail, stop_mode=self.config.stop_mode,
                    stop_result=stop_result, disarm_result=disarm_result, t_detected_ns=detected_ns,
                    timing=self.timing())
        if error is not None:
            raise error
        t, e = (np.array(v) for v in zip(*self._errors)) if self._errors else (np.zeros(0), np.zeros(0))
        return FlightResult(reason, detail, self.engaged, self.phase, t, e, self.timing(),
                            str(getattr(self.log, "path", "")) or None, detected_ns)

    async def _loop(self) -> tuple[StopReason, str]:
        v, period = self.vehicle, 1.0 / self.config.rate_hz
        t0 = min(v.attitude.t_boot_s, v.position.t_boot_s)
        schedule = TickSchedule(t0, period, tolerance_s=min(0.5 * period, 0.5 / self.config.state_rate_hz()))
        while True:
            stop = self._check()
            if stop is not None:
                return stop
            try:
                state = await self._state_at(self._wait_after(schedule))
            except TelemetryTimeout:
                state = self._newer_state()  # late or off-grid telemetry (lockstep): use what is new
                if state is None:
                    await self._resend()
                    continue
            if state.t_boot_s <= self._t_last:  # never the previous tick's state again (seen on PX4 SITL)
                await self._resend()  # proof of life, and the step a lockstep vehicle needs
                await asyncio.sleep(0.001)
                continue
            self.stats.overruns += schedule.consume(state.t_boot_s)
            stop = self._advance_phase(state.t_boot_s)
            if stop is not None:
                return stop
            await self._tick(state)

    def _wait_after(self, schedule: TickSchedule) -> float:
        """The vehicle time both samples of the next state must be later than: the tick's due time less the
        tolerance, and never before the previous tick's state (a log with a repeated state time is refused by
        ``train``: 3 of 5 collects on PX4 SITL on a loaded machine had one)."""
        after = schedule.due_s - schedule.tolerance_s
        return after if math.isnan(self._t_last) else max(after, self._t_last)

    async def _state_at(self, after_s: float) -> VehicleState:
        """The state once ATTITUDE and LOCAL_POSITION_NED stamped after ``after_s`` are in."""
        v, wait = self.vehicle, self.config.fallback_wall_s
        await v.wait_telemetry(after_s, wait, ("ATTITUDE",))
        await v.wait_telemetry(after_s, wait, ("LOCAL_POSITION_NED",))
        return VehicleState.from_samples(v.attitude, v.position)

    def _newer_state(self) -> VehicleState | None:
        """The latest state if both samples are newer than the last one used, else None."""
        v = self.vehicle
        if math.isnan(self._t_last) or min(v.attitude.t_boot_s, v.position.t_boot_s) > self._t_last:
            return VehicleState.from_samples(v.attitude, v.position)
        return None

    def _check(self) -> tuple[StopReason, str] | None:
        v, wd = self.vehicle, self.config.watchdog
        if self.abort is not None and self.abort.is_set():
            return StopReason.USER_ABORT, "abort requested"
        t_state = min(v.attitude.t_boot_s, v.position.t_boot_s)
        tel_age = (time.time_ns() - min(v.attitude.t_recv_ns, v.position.t_recv_ns)) / 1e9
        lag = max(0.0, newest_stream_time(v) - t_state)
        reason = wd.check(v.heartbeat_age_s(), tel_age, lag, self.latency.latest_s)
        if reason is not None:
            return reason, (f"heartbeat {v.heartbeat_age_s():.2f} s ago, telemetry {tel_age:.2f} s ago, "
                            f"state {lag:.3f} s behind the vehicle clock, last set-point applied "
                            f"{self.latency.latest_s:.3f} s after its state")
        reason = check_mode(self.engaged, v.mode, v.armed, v.heartbeat.system_status if v.heartbeat else None)
        if reason is StopReason.PILOT_TAKEOVER:
            return reason, f"the vehicle switched to {v.mode} (a pilot's mode), still armed"
        if reason is not None:
            failsafe = " (failsafe: system_status CRITICAL)" if v.heartbeat and v.heartbeat.system_status == 5 else ""
            return reason, f"mode {v.mode or '?'}, armed {v.armed}{failsafe}"
        low = self.config.battery.check(*battery_reading(self._message("BATTERY_STATUS"), self._message("SYS_STATUS")))
        if low is not None:
            return StopReason.LOW_BATTERY, low
        if self.engaged and not self.plan.geofence.contains(v.position.p_ned_m):
            p = ", ".join(f"{x:.2f}" for x in v.position.p_ned_m)
            return StopReason.GEOFENCE, f"position [{p}] m outside {self.plan.geofence.describe()}"
        if self._engage_task is not None and self._engage_task.done() and not self.engaged:
            failure = self._engage_task.result()
            if failure is not None:
                return failure
        return None

    def _message(self, name: str) -> Any | None:
        latest = self.vehicle.latest(name)
        return latest[0] if latest is not None else None

    def _advance_phase(self, t_s: float) -> tuple[StopReason, str] | None:
        """Phase changes at vehicle time ``t_s``; DURATION_ELAPSED when tracking is over."""
        if self.phase == "prestream" and math.isnan(self._t_phase0):
            self._t_phase0 = t_s
        if self.phase == "prestream" and t_s - self._t_phase0 >= self.config.prestream_s:
            self._set_phase("engage", t_s)
            self._engage_task = asyncio.get_running_loop().create_task(self._engage())
        if self.phase == "engage" and self._engage_task.done() and self._engage_task.result() is None:
            self.engaged = True
            self._set_phase("climb" if self.plan.climb is not None else "track", t_s)
        if self.phase == "climb" and t_s - self._t_phase0 >= self.plan.climb.duration_s:
            self._set_phase("track", self._t_phase0 + self.plan.climb.duration_s)
        if self.phase == "track" and t_s - self._t_phase0 >= self.plan.duration_s:
            return StopReason.DURATION_ELAPSED, f"tracked for {self.plan.duration_s:g} s"
        return None

    def _set_phase(self, phase: str, t_s: float) -> None:
        self.phase, self._t_phase0 = phase, t_s
        self._event(phase, t_boot_s=t_s)

    async def _engage(self) -> tuple[StopReason, str] | None:
        """Wait until ready to arm, arm, request OFFBOARD, wait for the heartbeat to show it; None on success."""
        self._armed_before = self.vehicle.armed
        failure = await self._arming.run()
        if failure is not None:
            return failure
        self.armed_here = not self._armed_before
        self._event("armed")
        try:
            await self.commander.start_offboard()
        except DdpiError as error:
            return StopReason.OFFBOARD_REJECTED, str(error)
        deadline = time.monotonic() + self.config.engage_timeout_wall_s
        while self.vehicle.mode != "OFFBOARD":
            if time.monotonic() > deadline:
                return StopReason.OFFBOARD_REJECTED, f"OFFBOARD accepted but the vehicle stays in {self.vehicle.mode}"
            await asyncio.sleep(0.01)
        self._event("offboard")
        return None

    # -- one step ----------------------------------------------------------------------------------
    def _reference(self, t_s: float) -> tuple[ReferencePoint, float | None]:
        if self.phase == "track":
            return self.plan.reference(t_s - self._t_phase0), t_s - self._t_phase0
        if self.phase == "climb":
            return self.plan.climb(t_s - self._t_phase0), None
        return self._hold(0.0), None

    async def _tick(self, state: VehicleState) -> None:
        ref, t_track = self._reference(state.t_boot_s)
        out = self.controller.step(state, ref, t_track)
        setpoint = setpoint_from(out, self.kind, state.t_boot_s, time.time_ns())
        await self.commander.send_setpoint(setpoint)
        self._last_setpoint = setpoint
        self.stats.record(setpoint.t_boot_s, setpoint.t_send_ns)
        echo = echo_values(setpoint)
        if echo is not None:
            self.latency.sent(echo, state.t_boot_s)
        self._t_last = state.t_boot_s
        if t_track is not None:
            self._errors.append((t_track, float(np.linalg.norm(state.p_ned_m - ref.p_ned_m))))
        if self.log is not None:
            v = self.vehicle
            write_step(self.log, self.phase, state, setpoint, ref, out, t_track, self.controller.exploration,
                       (v.attitude.t_boot_s, v.position.t_boot_s))
        self._report(state.t_boot_s)

    def _report(self, t_s: float) -> None:
        """Progress at vehicle time ``t_s``: the phase, the time into it, the tracking error, the rate."""
        now = time.monotonic()
        if self.on_progress is None or now < self._progress_next:
            return
        window = self.stats.t_boot_s[self._progress_index:]
        span = window[-1] - window[0] if len(window) > 1 else 0.0
        errors = np.array([e for _, e in self._errors]) if self._errors else np.zeros(0)
        self.on_progress(Progress(
            self.phase, max(0.0, t_s - self._t_phase0), float(errors[-1]) if errors.size else math.nan,
            float(np.sqrt(np.mean(errors**2))) if errors.size else math.nan,
            (len(window) - 1) / span if span > 0 else math.nan, self._arming.waiting))
        self._progress_next, self._progress_index = now + self.config.progress_period_wall_s, len(self.stats) - 1

    async def _resend(self) -> None:
        """Repeat the last set-point when no new state came within ``fallback_wall_s``.

        Proof of life for the autopilot, and the step a lockstep vehicle needs to advance if a
        set-point was lost. Counted in the timing summary, not logged again on /ddpi/setpoint.
        """
        if self._last_setpoint is not None:
            await self.commander.send_setpoint(self._last_setpoint)
            self.resends += 1

    def _on_echo(self, msg: Any, _t_recv_ns: int) -> None:
        name = msg.get_type()
        if name == "ATTITUDE_TARGET" and self.kind == "attitude":
            self.latency.echoed((*msg.q, msg.thrust), msg.time_boot_ms * 1e-3)
        elif name == "ACTUATOR_CONTROL_TARGET" and self.kind == "actuator":
            self.latency.echoed(msg.controls[:4], msg.time_usec * 1e-6)

    def timing(self) -> dict:
        """Loop timing plus the set-point latency seen in the vehicle's echoes."""
        return {**self.stats.summary(), "latency": self.latency.summary(), "resends": self.resends}

    # -- stopping ----------------------------------------------------------------------------------
    async def _request_stop(self, reason: StopReason) -> str:
        """Ask for HOLD/LAND (bounded; see ``stopping.request_stop``); the outcome as text."""
        return await request_stop(self.commander, self.config.stop_mode, self.vehicle.mode,
                                  self.config.stop_timeout_wall_s, reason)

    async def _disarm_if_grounded(self, reason: StopReason) -> str:
        """Disarm a vehicle this flight armed and never flew (``stopping.disarm_if_grounded``)."""
        armed_by_us = self._armed_before is False and (self.armed_here or self.vehicle.armed)  # also if cut short
        result = await disarm_if_grounded(self.commander, armed_by_us, self.engaged, self.config.stop_timeout_wall_s,
                                          reason)
        if result == "ok":
            self._event("disarmed")
        return result

    def _event(self, event: str, t_boot_s: float | None = None, **extra: Any) -> None:
        if self.log is None:
            return
        t = t_boot_s if t_boot_s is not None else (self._t_last if not math.isnan(self._t_last) else None)
        stop_reason = extra.pop("stop_reason", None)
        self.log.write_event(t, event, stop_reason=stop_reason, **extra)
