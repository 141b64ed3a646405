"""COMMAND_LONG with ACK matching and retries, as MAVSDK does against PX4 (PX4_CONTRACT §2.3).

A command is sent up to ``1 + retries`` times, ``timeout_s`` apart (default 0.5 s x 4 sends,
about 2 s in all). An ACK matches when its ``command`` is ours, it comes from the target
(any component of the target system when the target component is 0), and its
``target_system``/``target_component`` are 0 or our own ids. ``MAV_RESULT_IN_PROGRESS``
stretches the wait to ``in_progress_timeout_s``. Commands with the same id are serialised.
"""

from __future__ import annotations

import asyncio
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from ddpi_mav.errors import CommandError
from ddpi_mav.link.codec import dialect

MAV_RESULT_NAMES = {k: v.name.replace("MAV_RESULT_", "") for k, v in dialect.enums["MAV_RESULT"].items()}
IN_PROGRESS = dialect.MAV_RESULT_IN_PROGRESS


def result_name(result: int) -> str:
    """``"ACCEPTED"``, ``"DENIED"``, ... for a MAV_RESULT value."""
    return MAV_RESULT_NAMES.get(result, f"RESULT_{result}")


def command_name(command: int) -> str:
    """``"MAV_CMD_DO_SET_MODE"`` (or the number) for a MAV_CMD value."""
    entry = dialect.enums["MAV_CMD"].get(command)
    return entry.name if entry is not None else f"MAV_CMD_{command}"


@dataclass
class _Pending:
    command: int
    target: tuple[int, int]
    future: asyncio.Future
    progress: list[int] = field(default_factory=list)


class CommandSender:
    """Sends COMMAND_LONGs through ``send(msg)`` and resolves them from COMMAND_ACKs fed to :meth:`on_ack`."""

    def __init__(self, mav: Any, send: Callable[[Any], None], own_ids: tuple[int, int]) -> None:
        self._mav = mav
        self._send = send
        self._own = own_ids
        self._pending: list[_Pending] = []
        self._locks: dict[int, asyncio.Lock] = {}
        self.sent = 0
        self.acks = 0

    def set_own_ids(self, own_ids: tuple[int, int]) -> None:
        """Our (sysid, compid) as ACKs address them (an onboard controller takes the vehicle's sysid)."""
        self._own = own_ids

    def on_ack(self, msg: Any, src: tuple[int, int]) -> None:
        """Feed a COMMAND_ACK received from ``src`` (sysid, compid)."""
        self.acks += 1
        ts, tc = getattr(msg, "target_system", 0), getattr(msg, "target_component", 0)
        if ts not in (0, self._own[0]) or tc not in (0, self._own[1]):
            return
        for p in self._pending:
            if p.command != msg.command or p.future.done():
                continue
            if src[0] != p.target[0] or (p.target[1] != 0 and src[1] != p.target[1]):
                continue
            if msg.result == IN_PROGRESS:
                p.progress.append(getattr(msg, "progress", 0))
            else:
                p.future.set_result(int(msg.result))
            return

    async def command_long(self, target: tuple[int, int], command: int, params: tuple[float, ...], *,
                           retries: int = 3, timeout_s: float = 0.5, in_progress_timeout_s: float = 3.0) -> int:
        """Send a command until ACKed; the final MAV_RESULT, or CommandError after the last timeout."""
        p = list(params) + [math.nan] * (7 - len(params))
        if len(p) > 7:
            raise CommandError(f"{command_name(command)} takes at most 7 params, got {len(params)}")
        lock = self._locks.setdefault(command, asyncio.Lock())
        async with lock:
            pending = _Pending(command, target, asyncio.get_running_loop().create_future())
            self._pending.append(pending)
            try:
                return await self._attempts(pending, p, retries, timeout_s, in_progress_timeout_s)
            finally:
                self._pending.remove(pending)

    async def _attempts(self, pending: _Pending, p: list[float], retries: int, timeout_s: float,
                        in_progress_timeout_s: float) -> int:
        for confirmation in range(retries + 1):
            self._send(self._mav.command_long_encode(pending.target[0], pending.target[1], pending.command,
                                                     min(confirmation, 255), *p))
            self.sent += 1
            wait = timeout_s
            while True:
                seen = len(pending.progress)
                try:
                    return await asyncio.wait_for(asyncio.shield(pending.future), wait)
                except asyncio.TimeoutError:
                    if len(pending.progress) > seen:
                        wait = in_progress_timeout_s  # still working on it: keep waiting
                        continue
                    break
        raise CommandError(f"{command_name(pending.command)} to {pending.target[0]}/{pending.target[1]} "
                           f"not acknowledged after {retries + 1} sends {timeout_s:g} s apart")
