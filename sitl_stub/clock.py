"""Pacing of simulated time against wall time (pure: the caller passes wall-clock readings).

Real time is ``speed = 1``; ``speed = F`` runs simulated time F times faster. Step k (state at
t_k = k dt) is due once ``F (wall - wall_0) >= t_k - t_0``. Steps run at most ``max_burst`` at a time
(so input and heartbeats are served in between); a lag of up to ``max_lag_wall_s`` of wall time
(a scheduling hiccup) is caught up. Beyond that (CPU-bound) the pacer re-anchors: simulated time
slips, so the achieved factor is lower than asked (see ``slips``).
"""

from __future__ import annotations

import math


class Pacer:
    """Maps wall time to the number of physics steps due."""

    def __init__(self, dt_s: float, speed: float, max_burst: int = 50, max_lag_wall_s: float = 0.05) -> None:
        if not (speed > 0 and math.isfinite(speed)):
            raise ValueError(f"speed must be a finite number > 0, got {speed}")
        self.dt_s = dt_s
        self.speed = speed
        self.max_burst = max_burst
        self.max_lag = max(max_burst, int(max_lag_wall_s * speed / dt_s))
        self.slips = 0
        self._wall0 = 0.0
        self._step0 = 0

    def start(self, wall_s: float, step_index: int) -> None:
        """Anchor: the state at ``step_index`` corresponds to ``wall_s``."""
        self._wall0, self._step0 = wall_s, step_index

    def due(self, wall_s: float, step_index: int) -> int:
        """Steps to run now to catch up with wall time (at most ``max_burst``)."""
        target = self._step0 + int(math.floor((wall_s - self._wall0) * self.speed / self.dt_s + 1e-9))
        n = target - step_index
        if n > self.max_lag:
            self.slips += 1
            self.start(wall_s, step_index + self.max_burst)
            return self.max_burst
        return min(max(n, 0), self.max_burst)

    def wall_of(self, step_index: int) -> float:
        """Wall time at which the state of ``step_index`` is due."""
        return self._wall0 + (step_index - self._step0) * self.dt_s / self.speed
