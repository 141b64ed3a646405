"""PX4 flight modes <-> HEARTBEAT ``custom_mode`` (pure).

PX4 packs ``union {uint16 reserved; uint8 main_mode; uint8 sub_mode}`` little-endian, so
``custom_mode = main << 16 | sub << 24`` (PX4_CONTRACT.md §1.2). Names are PX4's short names
as MAVSDK/QGC show them (``HOLD`` is AUTO.LOITER).
"""

from __future__ import annotations

from ddpi_mav.errors import ConfigError

MAIN_MANUAL, MAIN_ALTCTL, MAIN_POSCTL, MAIN_AUTO, MAIN_ACRO, MAIN_OFFBOARD, MAIN_STABILIZED = 1, 2, 3, 4, 5, 6, 7
MAIN_RATTITUDE, MAIN_SIMPLE, MAIN_TERMINATION = 8, 9, 10

#: mode name -> (main_mode, sub_mode)
PX4_MODES: dict[str, tuple[int, int]] = {
    "MANUAL": (MAIN_MANUAL, 0),
    "ALTCTL": (MAIN_ALTCTL, 0),
    "POSCTL": (MAIN_POSCTL, 0),
    "ORBIT": (MAIN_POSCTL, 1),
    "READY": (MAIN_AUTO, 1),
    "TAKEOFF": (MAIN_AUTO, 2),
    "HOLD": (MAIN_AUTO, 3),
    "MISSION": (MAIN_AUTO, 4),
    "RTL": (MAIN_AUTO, 5),
    "LAND": (MAIN_AUTO, 6),
    "FOLLOW_TARGET": (MAIN_AUTO, 8),
    "PRECLAND": (MAIN_AUTO, 9),
    "ACRO": (MAIN_ACRO, 0),
    "OFFBOARD": (MAIN_OFFBOARD, 0),
    "STABILIZED": (MAIN_STABILIZED, 0),
    "RATTITUDE": (MAIN_RATTITUDE, 0),
    "TERMINATION": (MAIN_TERMINATION, 0),
}
_BY_MAIN_SUB = {v: k for k, v in PX4_MODES.items()}
_ALIASES = {"LOITER": "HOLD", "AUTO.LOITER": "HOLD", "POSITION": "POSCTL", "ALTITUDE": "ALTCTL",
            "AUTO.LAND": "LAND", "AUTO.TAKEOFF": "TAKEOFF", "AUTO.RTL": "RTL", "AUTO.MISSION": "MISSION",
            "RETURN_TO_LAUNCH": "RTL", "STABILIZE": "STABILIZED"}


def split_custom_mode(custom_mode: int) -> tuple[int, int]:
    """``(main_mode, sub_mode)`` of a PX4 ``custom_mode``."""
    return (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF


def encode_custom_mode(mode: str) -> int:
    """PX4 ``custom_mode`` of a mode name (``"OFFBOARD"`` -> 393216); ConfigError if unknown."""
    main, sub = main_sub_of(mode)
    return main << 16 | sub << 24


def main_sub_of(mode: str) -> tuple[int, int]:
    """``(main_mode, sub_mode)`` of a mode name, case-insensitive, with common aliases."""
    name = canonical_mode_name(mode)
    return PX4_MODES[name]


def canonical_mode_name(mode: str) -> str:
    """The canonical PX4 short name of ``mode`` (``"loiter"`` -> ``"HOLD"``); ConfigError if unknown."""
    name = mode.strip().upper()
    name = _ALIASES.get(name, name)
    if name not in PX4_MODES:
        raise ConfigError(f"unknown PX4 mode {mode!r}; known: {', '.join(PX4_MODES)}")
    return name


def decode_custom_mode(custom_mode: int) -> str:
    """Mode name of a PX4 ``custom_mode``; AUTO sub 0 is MISSION (as PX4), else ``"UNKNOWN(main,sub)"``."""
    main, sub = split_custom_mode(custom_mode)
    if main == MAIN_AUTO and sub == 0:
        return "MISSION"
    if main != MAIN_AUTO and (main, sub) not in _BY_MAIN_SUB:
        sub = 0
    return _BY_MAIN_SUB.get((main, sub), f"UNKNOWN({main},{sub})")
