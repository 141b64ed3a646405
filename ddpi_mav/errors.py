"""Every error the package raises on purpose.

Each specific error also subclasses the builtin it resembles, so callers can catch either.
The CLI prints ``str(error)`` on one line and exits 1 for any :class:`DdpiError`.
"""

from __future__ import annotations


class DdpiError(Exception):
    """Base of all ddpi-mav errors: a user-facing problem, not a bug."""


class InsufficientExcitationError(DdpiError, ValueError):
    """The data do not determine the policy (rank, window count or conditioning)."""


class DataError(DdpiError, ValueError):
    """Samples or trajectories are malformed (NaN, wrong shapes, time not increasing)."""


class LogFormatError(DdpiError, ValueError):
    """A file is not a readable ddpi-mav flight log (not MCAP, truncated beyond use, wrong topics)."""


class LawsFormatError(DdpiError, ValueError):
    """A laws file has an unknown format or version, or inconsistent shapes."""


class ConfigError(DdpiError, ValueError):
    """A configuration value (CLI flag, TOML file, URL) is invalid."""


class LinkError(DdpiError, ConnectionError):
    """The MAVLink link failed (cannot bind, link lost)."""


class NoHeartbeatError(LinkError, TimeoutError):
    """No autopilot heartbeat was heard within the timeout."""


class CommandError(DdpiError, RuntimeError):
    """The autopilot rejected a command or did not acknowledge it."""


class TemporarilyRejectedError(CommandError):
    """The autopilot answered TEMPORARILY_REJECTED (PX4: e.g. arming before its pre-arm checks pass): retry later."""


class FlightError(DdpiError, RuntimeError):
    """A flight could not start or had to stop for a reason the user must see."""
