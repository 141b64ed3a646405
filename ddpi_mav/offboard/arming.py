"""Arming for the streamer: wait until the vehicle reports ready to arm, then arm, retrying a
TEMPORARILY_REJECTED answer (:mod:`ddpi_mav.offboard.readiness` decides "ready"). Wall-clock timeouts.

Works through any commander (``commander.arm()``); the vehicle supplies SYS_STATUS, HEARTBEAT and
the last STATUSTEXT. ``waiting`` is the line the progress reports show while it waits.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable
from typing import Any

from ddpi_mav.errors import DdpiError, TemporarilyRejectedError
from ddpi_mav.offboard.readiness import (ARM_RETRIES, ARM_RETRY_WALL_S, Readiness, not_ready_detail, preflight_text,
                                         readiness, waiting_line)
from ddpi_mav.offboard.safety import StopReason

STATUSTEXT_WAIT_WALL_S = 0.3  # wall seconds to wait for the STATUSTEXT that explains a refused arm
POLL_WALL_S = 0.05
Failure = tuple[StopReason, str]


class Arming:
    """``await Arming(...).run()``: None once armed, else (NOT_READY | ARM_REJECTED, one-line detail)."""

    def __init__(self, vehicle: Any, commander: Any, ready_timeout_wall_s: float,
                 event: Callable[..., None]) -> None:
        self.vehicle, self.commander, self.timeout_s, self.event = vehicle, commander, ready_timeout_wall_s, event
        self.waiting = ""

    def _message(self, name: str) -> Any | None:
        latest = self.vehicle.latest(name)
        return latest[0] if latest is not None else None

    def readiness(self) -> Readiness:
        v, heartbeat = self.vehicle, self._message("HEARTBEAT")
        return readiness(self._message("SYS_STATUS"), v.heartbeat.system_status if v.heartbeat else None, v.armed,
                         getattr(heartbeat, "autopilot", None))

    async def run(self) -> Failure | None:
        armed, failure = await self._wait_ready()
        if armed or failure is not None:
            return failure
        return await self._arm()

    async def _wait_ready(self) -> tuple[bool, Failure | None]:
        """(armed already, failure): wait ``ready_timeout_wall_s`` for ready, then one last arm request."""
        t0 = time.monotonic()
        state = self.readiness()
        if state.ready:
            return False, None
        self.event("waiting_ready", waiting_for=state.waiting_for)
        while not state.ready:
            waited_s = time.monotonic() - t0
            if waited_s > self.timeout_s:
                return await self._last_arm_request(state.waiting_for)
            self.waiting = waiting_line(state.waiting_for, self.vehicle.last_statustext, waited_s, self.timeout_s)
            await asyncio.sleep(POLL_WALL_S)
            state = self.readiness()
        self.waiting = ""
        self.event("ready", waited_wall_s=round(time.monotonic() - t0, 3))
        return False, None

    async def _last_arm_request(self, waiting_for: str) -> tuple[bool, Failure | None]:
        """After the timeout: one arm request, since PX4 names its failing checks ("Preflight Fail: ...")
        only in answer to one; armed if the vehicle accepts it after all, else NOT_READY with its text."""
        self.waiting = ""
        try:
            await self.commander.arm()
            return True, None
        except DdpiError:
            await asyncio.sleep(STATUSTEXT_WAIT_WALL_S)  # the STATUSTEXT may follow the ACK
        return False, (StopReason.NOT_READY, not_ready_detail(waiting_for, self.vehicle.last_statustext, self.timeout_s))

    async def _arm(self) -> Failure | None:
        """Arm; an arm answered TEMPORARILY_REJECTED is retried ``ARM_RETRIES`` times, a second apart."""
        for attempt in range(ARM_RETRIES + 1):
            try:
                await self.commander.arm()
                self.waiting = ""
                return None
            except TemporarilyRejectedError as error:
                said = preflight_text(self.vehicle.last_statustext)
                detail = f"{error}" + (f" ({said})" if said and said not in str(error) else "")
                if attempt == ARM_RETRIES:
                    self.waiting = ""
                    return StopReason.ARM_REJECTED, f"{detail}, {ARM_RETRIES} retries"
                self.waiting = f"arming temporarily rejected, retry {attempt + 1} of {ARM_RETRIES}: {detail}"
                await asyncio.sleep(ARM_RETRY_WALL_S)
            except DdpiError as error:
                return StopReason.ARM_REJECTED, str(error)
        return None
