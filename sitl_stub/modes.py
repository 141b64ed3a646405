"""PX4 modes and MAVLink result/state codes used by the stub (PX4_CONTRACT.md sections 1.1, 1.2, 5)."""

from __future__ import annotations

from enum import Enum

ACCEPTED, TEMPORARILY_REJECTED, DENIED, UNSUPPORTED, FAILED = 0, 1, 2, 3, 4  # MAV_RESULT
LANDED_ON_GROUND, LANDED_IN_AIR, LANDED_TAKEOFF, LANDING = 1, 2, 3, 4  # MAV_LANDED_STATE
SEVERITY_CRITICAL, SEVERITY_WARNING, SEVERITY_INFO = 2, 4, 6  # MAV_SEVERITY


class Mode(Enum):
    """PX4 (main, sub) modes; ``custom_mode`` = main << 16 | sub << 24."""

    MANUAL = (1, 0)
    ALTCTL = (2, 0)
    POSCTL = (3, 0)
    ORBIT = (3, 1)  # POSCTL sub-mode ORBIT: entered by DO_ORBIT only
    READY = (4, 1)
    TAKEOFF = (4, 2)
    HOLD = (4, 3)
    MISSION = (4, 4)
    RTL = (4, 5)
    LAND = (4, 6)
    ACRO = (5, 0)
    OFFBOARD = (6, 0)
    STABILIZED = (7, 0)

    @property
    def custom_mode(self) -> int:
        return self.value[0] << 16 | self.value[1] << 24

    @property
    def mode_flags(self) -> int:
        """MAV_MODE_FLAG bits PX4 adds for this mode (besides CUSTOM_MODE_ENABLED and SAFETY_ARMED)."""
        if self.value[0] in (4, 6):
            return 4 | 8 | 16  # AUTO | GUIDED | STABILIZE
        if self is Mode.ORBIT:
            return 16  # attitude controlled, no manual input, not auto
        return 64 if self is Mode.ACRO else 64 | 16  # MANUAL_INPUT (| STABILIZE)

    @classmethod
    def from_px4(cls, main: int, sub: int) -> "Mode | None":
        """Mode for a DO_SET_MODE main/sub pair (AUTO sub 0 means MISSION; non-AUTO subs ignored)."""
        if main == 4:
            sub = sub or 4
        else:
            sub = 0
        return next((m for m in cls if m.value == (main, sub)), None)
