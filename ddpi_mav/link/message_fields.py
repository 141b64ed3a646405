"""What a MAVLink message class says about itself (pure): its fields in XML order with C type, array length
and units (for the flight log schema), and which field, if any, is the sender's own boot time (s)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class FieldSpec:
    """One MAVLink field: name, C type (``float``, ``uint32_t``, ``char``...), array length (0 = scalar), units."""

    name: str
    c_type: str
    array_length: int
    units: str


def message_fields(cls_or_msg: Any) -> list[FieldSpec]:
    """The fields of a message class (or instance) in MAVLink XML order."""
    cls = cls_or_msg if isinstance(cls_or_msg, type) else type(cls_or_msg)
    units = cls.fieldunits_by_name
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths))  # array_lengths is in wire order
    return [FieldSpec(n, t, lengths[n], units.get(n, "")) for n, t in zip(cls.fieldnames, cls.fieldtypes)]


def boot_time_getter(msg_cls: type) -> Callable[[Any], float | None]:
    """A function returning a message's own vehicle boot time in s (None if it carries none).

    ``time_boot_ms`` counts; ``time_usec`` counts when it looks like boot time (below ~31.7
    years; larger values are UNIX time, as the MAVLink field docs allow). PING carries the
    pinger's clock (a reply echoes the sender's ``time_usec``), so it never counts.
    """
    names = msg_cls.fieldnames
    if getattr(msg_cls, "msgname", "") in _FOREIGN_CLOCK_MESSAGES:
        return _no_boot_time
    if "time_boot_ms" in names:
        return lambda m: m.time_boot_ms * 1e-3
    if "time_usec" in names:
        return lambda m: m.time_usec * 1e-6 if m.time_usec < 1_000_000_000_000_000 else None
    return _no_boot_time


#: messages whose time field is not the sender's own boot clock
_FOREIGN_CLOCK_MESSAGES = frozenset({"PING"})


def _no_boot_time(_msg: Any) -> None:
    return None
