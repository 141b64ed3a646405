"""Ready to arm: PX4's pre-arm state as the vehicle reports it (pure: messages in, a verdict out).

PX4 sets ``MAV_SYS_STATUS_PREARM_CHECK`` (0x10000000) in SYS_STATUS ``onboard_control_sensors_health``
once its pre-arm checks pass for the current mode (``streams/SYS_STATUS.hpp``); PX4 v1.14 SITL does
*not* set it in ``onboard_control_sensors_present`` (measured: present 0x0220000D, health 0x2220003F
before and 0x3220003F after ready), so the bit counts for a PX4 autopilot (HEARTBEAT ``autopilot`` 12)
or any vehicle that marks it present. Any other vehicle is taken as ready when its HEARTBEAT
``system_status`` is MAV_STATE_STANDBY (3). Arming retries are bounded by
:data:`ARM_RETRIES` with :data:`ARM_RETRY_WALL_S` wall seconds between them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

PREARM_CHECK_BIT = 0x10000000  # MAV_SYS_STATUS_PREARM_CHECK
MAV_STATE_STANDBY = 3
MAV_AUTOPILOT_PX4 = 12
ARM_RETRIES = 5  # further arm attempts after a TEMPORARILY_REJECTED, once the vehicle reports ready
ARM_RETRY_WALL_S = 1.0
PREFLIGHT_PREFIXES = ("preflight fail", "arming denied")


@dataclass(frozen=True)
class Readiness:
    """The vehicle's pre-arm verdict and, when not ready, what is waited for (one phrase)."""

    ready: bool
    waiting_for: str


def readiness(sys_status: Any | None, system_status: int | None, armed: bool, autopilot: int | None = None) -> Readiness:
    """Ready to arm from the last SYS_STATUS (None if none yet) and HEARTBEAT ``system_status``/``autopilot``."""
    if armed:
        return Readiness(True, "")
    if autopilot == MAV_AUTOPILOT_PX4 and sys_status is None:
        return Readiness(False, "PX4's SYS_STATUS (pre-arm check bit)")
    bit_reported = sys_status is not None and (autopilot == MAV_AUTOPILOT_PX4
                                               or int(sys_status.onboard_control_sensors_present) & PREARM_CHECK_BIT)
    if bit_reported:
        ok = bool(int(sys_status.onboard_control_sensors_health) & PREARM_CHECK_BIT)
        return Readiness(ok, "" if ok else "the pre-arm checks to pass (SYS_STATUS PREARM_CHECK health bit clear)")
    if system_status == MAV_STATE_STANDBY:
        return Readiness(True, "")
    shown = "none yet" if system_status is None else str(system_status)
    return Readiness(False, f"HEARTBEAT system_status STANDBY (3) (now {shown}; no SYS_STATUS pre-arm bit)")


def preflight_text(statustext: str) -> str:
    """``statustext`` if it is a pre-arm complaint ("Preflight Fail: ...", "Arming denied: ..."), else ``""``."""
    return statustext if statustext.strip().lower().startswith(PREFLIGHT_PREFIXES) else ""


def waiting_line(what: str, statustext: str, waited_s: float, timeout_s: float) -> str:
    """The once-a-second line while waiting: what for, PX4's latest preflight text, the time left."""
    text = preflight_text(statustext)
    extra = f"; vehicle says: {text}" if text else ""
    return f"waiting for {what}{extra} ({waited_s:.0f} of {timeout_s:g} s)"


def not_ready_detail(what: str, statustext: str, timeout_s: float) -> str:
    """The NOT_READY stop detail (one line): what was not ready after ``timeout_s`` and PX4's text."""
    text = preflight_text(statustext)
    extra = f": {text}" if text else ""
    return f"not ready to arm after {timeout_s:g} s (waited for {what}){extra}"
