"""Settings of the real-PX4 tier, from the environment: which PX4 instances this xdist worker takes and PX4's speed.

``$DDPI_PX4_INSTANCE`` (default 1) plus the worker's index is the first instance tried; a number another PX4
holds is skipped for the next one. ``$DDPI_PX4_SPEED`` (default 1) is PX4's simulated-time factor: the companion
takes ~0.37 s of CPU per vehicle second at PX4's default streams (~750 MAVLink messages), so a factor the
machine cannot follow lowers the set-point rate and degrades the flights: on the loaded 2-core machine x2 lost
the link in a collect (the companion fell seconds behind its socket), x1 flew at 50-90 Hz.
"""

from __future__ import annotations

import os

INSTANCE_BASE = int(os.environ.get("DDPI_PX4_INSTANCE", "1"))
SPEED = float(os.environ.get("DDPI_PX4_SPEED", "1"))


def worker_instances() -> range:
    """This worker's PX4 instance numbers, first choice first (``gw1``: base + 1, ...)."""
    worker = os.environ.get("PYTEST_XDIST_WORKER", "gw0")
    index = int(worker[2:]) if worker[2:].isdigit() else 0
    return range(INSTANCE_BASE + index, INSTANCE_BASE + index + 32)

#: PX4's offboard-loss timeout as on a real vehicle (1 s, PX4's default): its SITL start-up script halves it to
#: 0.5 s of simulated time, and a 2-core machine running the rest of the suite beside PX4 stalled the companion's
#: stream that long in 1 of 4 whole-suite runs (PX4's failsafe then switched to POSCTL: OFFBOARD_LEFT)
PARAMS = {"COM_OF_LOSS_T": 1.0}
