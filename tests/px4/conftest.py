"""A real PX4 v1.14 SITL for the tests (``../shared/px4-sitl``, or ``$DDPI_PX4_SITL``), skipped where absent;
instance numbers and speed: px4_tier.py."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import pytest

from px4_tier import PARAMS, SPEED, worker_instances
from tools.px4_sitl import SITL_DIR, Px4Sitl, px4_process, runnable


@pytest.fixture(scope="session")
def px4_sitl(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The PX4 SITL folder to start (``run``), a repaired copy where its command links were lost; or skip."""
    if os.environ.get("DDPI_PX4_TIER") != "1":
        pytest.skip("the real-PX4 tier is opt-in (DDPI_PX4_TIER=1) until it is reliable on the shared 2-core machine: "
                    "2 failures in 6 runs (a stalled stream hit PX4's offboard failsafe; learned 2.9x the PD, not 3x)")
    if not (SITL_DIR / "run").is_file() or not (SITL_DIR / "bin" / "px4").is_file():
        pytest.skip(f"PX4 SITL not found at {SITL_DIR} (a clone without ../shared; set DDPI_PX4_SITL)")
    return runnable(SITL_DIR, tmp_path_factory.mktemp("px4_sitl_copy"))


@pytest.fixture(scope="module")
def px4(px4_sitl: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Px4Sitl]:
    """A fresh PX4 (default airframe, fresh working directory) shared by a module's tests, stopped by its pid."""
    with px4_process(px4_sitl, worker_instances(), tmp_path_factory.mktemp("px4"), speed=SPEED,
                     params=PARAMS) as vehicle:
        yield vehicle

