"""What the message handlers and the command table see of the engine: its parts, its identity, the simulated
time, the stream schedule, the counters and the outbox. The engine satisfies ``HandlerContext``; handlers and
commands depend on this interface, never on the engine module.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

from pymavlink.dialects.v20 import common as mavlink2

from sitl_stub.autopilot import Autopilot
from sitl_stub.codec import Codec
from sitl_stub.dynamics import Quadrotor
from sitl_stub.px4params import ParamTable
from sitl_stub.telemetry import Home


@dataclass
class Stream:
    """One message stream's schedule on the boot clock (seconds)."""

    interval_s: float | None  # None = off
    next_due_s: float = 0.0
    last_sent_s: float = -math.inf


@dataclass
class EngineStats:
    """Counters: physics steps, accepted set-points, set-point echoes, frames sent, commands by id."""

    steps: int = 0
    setpoints: int = 0
    echoes: int = 0
    sent: int = 0
    commands: dict[int, int] = field(default_factory=dict)


class HandlerContext(Protocol):
    """The engine as a handler uses it."""

    sysid: int
    compid: int
    home: Home
    params: ParamTable
    plant: Quadrotor
    autopilot: Autopilot
    codec: Codec
    mav: mavlink2.MAVLink
    stats: EngineStats
    streams: dict[int, Stream]

    @property
    def t_s(self) -> float:
        """Simulated boot time (s)."""
        ...

    def send(self, msg) -> None:
        """Encode ``msg`` into the outbox."""
        ...

    def heartbeat_msg(self):
        """A HEARTBEAT for the current state."""
        ...

    def build(self, msg_id: int):
        """A message of ``msg_id`` for the current time, or None."""
        ...

    def set_interval(self, msg_id: int, interval_us: float) -> bool:
        """SET_MESSAGE_INTERVAL semantics; False if the stream is unknown or the interval invalid."""
        ...
