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


#: modules whose tests take 30-80 s each on the 2-core machine (pytest --durations)
LONGEST_FIRST = {"test_px4_sitl", "test_quad_pipeline", "test_demo", "test_train_cli", "test_px4_logs", "test_train_noisy", "test_collect"}


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """With pytest-xdist ``--dist loadgroup``: the tests of a module with module- or session-scoped
    fixtures (a flight, a collect, the demo) stay on one worker, so each such fixture is built once;
    every other test is handed out on its own."""
    shared: dict[str, bool] = {}
    for item in items:
        path = str(item.path)
        if path not in shared:
            source = item.path.read_text() if item.path.suffix == ".py" else ""
            shared[path] = 'scope="module"' in source or 'scope="session"' in source
        if shared[path]:
            item.add_marker(pytest.mark.xdist_group(item.path.stem))
    # longest first: xdist hands tests out in this order, so the long end-to-end modules start at once on
    # both workers instead of one of them finishing alone (330 s vs about 270 s of work per worker)
    items.sort(key=lambda item: item.path.stem not in LONGEST_FIRST)
