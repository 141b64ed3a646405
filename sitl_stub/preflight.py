"""PX4-like pre-arm state and battery of the stub (pure: simulated seconds in, values out).

Pre-arm: not ready for ``prearm_delay_s`` simulated seconds after boot (PX4 SITL: 8-10 s while EKF2
aligns; a negative delay = never ready); meanwhile SYS_STATUS has MAV_SYS_STATUS_PREARM_CHECK present
but not healthy and ARM is refused with TEMPORARILY_REJECTED plus :data:`FAIL_TEXT`, as PX4 does.
Battery: 100 % at boot, draining ``drain_pct_per_min`` while armed; the pack voltage falls linearly
from :data:`FULL_MV` to :data:`EMPTY_MV`.
"""

from __future__ import annotations

from dataclasses import dataclass

FAIL_TEXT = "Preflight Fail: ekf2 missing data"
FULL_MV, EMPTY_MV = 16200, 14000  # 4S pack, mV


@dataclass
class Preflight:
    """Pre-arm delay (s, negative = never ready) and battery drain (% per armed minute)."""

    prearm_delay_s: float = 0.0
    drain_pct_per_min: float = 0.0
    used_pct: float = 0.0
    _t_last_s: float = 0.0

    def ready(self, t_s: float) -> bool:
        """Pre-arm checks pass at simulated time ``t_s``."""
        return 0.0 <= self.prearm_delay_s <= t_s

    def advance(self, t_s: float, armed: bool) -> None:
        """Drain the battery for the time since the last call if ``armed``."""
        if armed:
            self.used_pct = min(100.0, self.used_pct + self.drain_pct_per_min * max(0.0, t_s - self._t_last_s) / 60.0)
        self._t_last_s = t_s

    @property
    def remaining_pct(self) -> int:
        """Remaining charge, % (BATTERY_STATUS / SYS_STATUS ``battery_remaining``)."""
        return int(round(100.0 - self.used_pct))

    @property
    def voltage_mv(self) -> int:
        return int(round(EMPTY_MV + (FULL_MV - EMPTY_MV) * (100.0 - self.used_pct) / 100.0))
