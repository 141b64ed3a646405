"""Fixtures shared by the whole suite: the project's read-only reference data in ``../shared``.

A user's clone has no ``../shared``; CI and the developers' machines do. Tests that need it take
the fixture below and are skipped, with the reason, where it is absent.
"""

from __future__ import annotations

from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]
SHARED_DIR = REPO_ROOT.parent / "shared"
PX4_SITL_DIR = SHARED_DIR / "data" / "px4-sitl"


@pytest.fixture(scope="session")
def px4_sitl_dir() -> Path:
    """``../shared/data/px4-sitl`` (real PX4 v1.14 SITL logs), or skip where it is absent."""
    if not (PX4_SITL_DIR / "collect.mcap").is_file():
        pytest.skip(f"PX4 SITL logs not found at {PX4_SITL_DIR} (a clone without ../shared)")
    return PX4_SITL_DIR
