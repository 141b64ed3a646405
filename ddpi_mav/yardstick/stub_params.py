"""The stub's TRUE parameters, for the yardstick: its vehicle, PX4 parameter overrides and physics rate.

The learner never reads these; ``ddpi-mav train --compare-stub`` and the tools do. ConfigError (one line)
on a bad stub TOML.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

from ddpi_mav.errors import ConfigError


def load_stub_params(path: str | os.PathLike | None = None) -> Any:
    """The stub's vehicle parameters: defaults, or the ``[vehicle]`` table of a stub TOML file."""
    try:
        from sitl_stub.params import ConfigError as StubConfigError
        from sitl_stub.params import VehicleParams
    except ImportError as error:  # pragma: no cover - the stub ships with the package
        raise ConfigError(f"--compare-stub needs the sitl_stub package: {error}") from None
    try:
        return VehicleParams() if path is None else VehicleParams.from_toml(path)
    except StubConfigError as error:
        raise ConfigError(f"--compare-stub {path}: {error}") from None


@dataclass(frozen=True)
class StubModel:
    """The stub's true model: vehicle parameters, PX4 parameter overrides (``[params]``) and physics rate."""

    vehicle: Any
    overrides: dict[str, float]
    physics_rate_hz: float = 500.0


def load_stub_model(compare_stub: Any) -> StubModel:
    """``True`` (the stub's defaults), a stub TOML path (``[vehicle]``, ``[params]``, ``[server]``) or
    ``VehicleParams``; ConfigError on a bad file."""
    if compare_stub is True or isinstance(compare_stub, str):
        vehicle = load_stub_params(None if compare_stub is True else compare_stub)
        if compare_stub is True:
            return StubModel(vehicle, {})
        from sitl_stub.params import ConfigError as StubConfigError
        from sitl_stub.params import read_toml

        try:
            doc = read_toml(compare_stub)
        except StubConfigError as error:
            raise ConfigError(f"--compare-stub {compare_stub}: {error}") from None
        overrides = {str(k).upper(): float(v) for k, v in doc.get("params", {}).items()}
        return StubModel(vehicle, overrides, float(doc.get("server", {}).get("physics_rate_hz", 500.0)))
    return StubModel(compare_stub, {})
