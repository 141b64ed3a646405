"""Commands of a :class:`~ddpi_mav.link.vehicle.Vehicle`: COMMAND_LONG, arming, PX4 modes, message rates.

A mixin: it needs the vehicle's ``sysid``/``compid``, ``commands`` (a CommandSender), ``armed``,
``mode`` and ``last_statustext``. Each state-changing command returns once the autopilot's
heartbeat shows the new state (PX4 sends one at once after every mode or arming change).
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable
from typing import Any

from ddpi_mav.errors import CommandError, LinkError, TemporarilyRejectedError
from ddpi_mav.link.codec import dialect, message_id
from ddpi_mav.link.command import result_name
from ddpi_mav.link.px4_modes import canonical_mode_name, main_sub_of

ACCEPTED = dialect.MAV_RESULT_ACCEPTED
TEMPORARILY_REJECTED = dialect.MAV_RESULT_TEMPORARILY_REJECTED
FORCE_MAGIC = 21196.0  # PX4: COMPONENT_ARM_DISARM p2 that skips the checks


class VehicleActions:
    """Command methods shared by :class:`~ddpi_mav.link.vehicle.Vehicle`."""

    sysid: int | None
    compid: int | None
    commands: Any
    last_statustext: str
    endpoint: Any
    armed: bool
    mode: str

    def _target(self, compid: int | None = None) -> tuple[int, int]:
        if self.sysid is None:
            raise LinkError(f"no autopilot heard on {self.endpoint.url} yet")
        return self.sysid, self.compid if compid is None else compid

    async def command_long(self, command: int, *params: float, retries: int = 3, timeout_s: float = 0.5,
                           target_component: int | None = None) -> int:
        """Send COMMAND_LONG (unset params NaN) until ACKed; the MAV_RESULT. CommandError on timeout."""
        return await self.commands.command_long(self._target(target_component), command, params,
                                                retries=retries, timeout_s=timeout_s)

    async def _checked(self, what: str, command: int, *params: float) -> None:
        result = await self.command_long(command, *params)
        if result != ACCEPTED:
            extra = f" ({self.last_statustext})" if self.last_statustext else ""
            error = TemporarilyRejectedError if result == TEMPORARILY_REJECTED else CommandError
            raise error(f"{what} rejected by the vehicle: {result_name(result)}{extra}")

    async def arm(self, force: bool = False, confirm_timeout_s: float = 3.0) -> None:
        """Arm (``force`` skips pre-arm checks: p2 = 21196); waits for the heartbeat to show it."""
        await self._checked("arming", dialect.MAV_CMD_COMPONENT_ARM_DISARM, 1.0, FORCE_MAGIC if force else 0.0)
        await self._confirm(lambda: self.armed, "armed", confirm_timeout_s)

    async def disarm(self, force: bool = False, confirm_timeout_s: float = 3.0) -> None:
        """Disarm (``force`` also in flight); waits for the heartbeat to show it."""
        await self._checked("disarming", dialect.MAV_CMD_COMPONENT_ARM_DISARM, 0.0, FORCE_MAGIC if force else 0.0)
        await self._confirm(lambda: not self.armed, "disarmed", confirm_timeout_s)

    async def set_mode(self, mode: str, confirm_timeout_s: float = 3.0) -> None:
        """Switch PX4 mode (DO_SET_MODE, p1 = 1 | 128 if armed); waits for the heartbeat to show it."""
        name = canonical_mode_name(mode)
        main, sub = main_sub_of(name)
        base = float(dialect.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (dialect.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0))
        await self._checked(f"mode {name}", dialect.MAV_CMD_DO_SET_MODE, base, float(main), float(sub))
        await self._confirm(lambda: self.mode == name, f"in mode {name}", confirm_timeout_s)

    async def _confirm(self, check: Callable[[], bool], what: str, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while not check():
            if time.monotonic() > deadline:
                raise CommandError(f"command ACKed but the vehicle's heartbeat does not show it {what} "
                                   f"after {timeout_s:g} s (mode {self.mode or '?'}, armed {self.armed})")
            await asyncio.sleep(0.01)

    async def request_message_interval(self, msg: int | str, rate_hz: float) -> int:
        """SET_MESSAGE_INTERVAL for a message id or name (rate <= 0 disables it); the MAV_RESULT."""
        msg_id = msg if isinstance(msg, int) else message_id(msg)
        interval_us = 1e6 / rate_hz if rate_hz > 0 else -1.0
        return await self.command_long(dialect.MAV_CMD_SET_MESSAGE_INTERVAL, float(msg_id), interval_us)

