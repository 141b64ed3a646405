"""Packet loss per sender from MAVLink sequence numbers (pure).

Each sender (sysid, compid) numbers its frames 0..255 cyclically. A jump forward of ``d``
counts ``d - 1`` frames lost; a frame behind the newest one is either a *duplicate* (its
number was already seen in the last 128) or a *late* (reordered) frame, which takes back one
of the frames counted lost. Jumps of 128 or more are ambiguous modulo 256 and are read as
"behind"; a sender that restarts (big backwards jump) simply continues from the new number.
"""

from __future__ import annotations

from dataclasses import dataclass, field

_WINDOW = 128


@dataclass
class SenderStats:
    """Counters of one sender."""

    received: int = 0
    lost: int = 0
    duplicates: int = 0
    reordered: int = 0
    last_seq: int = -1
    _seen: bytearray = field(default_factory=lambda: bytearray(256), repr=False)

    @property
    def loss_ratio(self) -> float:
        """lost / (received + lost), 0 when nothing was expected."""
        expected = self.received + self.lost
        return self.lost / expected if expected else 0.0

    def as_dict(self) -> dict[str, float | int]:
        """Plain counters for reports and logs."""
        return {"received": self.received, "lost": self.lost, "duplicates": self.duplicates,
                "reordered": self.reordered, "loss_pct": round(100.0 * self.loss_ratio, 3)}


class SequenceTracker:
    """Per-sender loss, duplicate and reorder counts; :meth:`update` says whether to keep a frame."""

    def __init__(self) -> None:
        self.senders: dict[tuple[int, int], SenderStats] = {}

    def update(self, sysid: int, compid: int, seq: int) -> bool:
        """Account for one good frame; False if it is a duplicate (drop it), else True."""
        stats = self.senders.get((sysid, compid))
        if stats is None:
            stats = self.senders[(sysid, compid)] = SenderStats()
        seen = stats._seen
        if stats.last_seq < 0:
            stats.last_seq = seq
            seen[seq] = 1
            stats.received += 1
            return True
        ahead = (seq - stats.last_seq) & 0xFF
        if 0 < ahead < _WINDOW:
            for k in range(1, ahead + 1):
                seen[(stats.last_seq + k) & 0xFF] = 0
            seen[seq] = 1
            stats.lost += ahead - 1
            stats.last_seq = seq
            stats.received += 1
            return True
        if seen[seq]:
            stats.duplicates += 1
            return False
        seen[seq] = 1
        stats.reordered += 1
        stats.received += 1
        if stats.lost:
            stats.lost -= 1
        return True

    def totals(self) -> SenderStats:
        """Counters summed over all senders."""
        total = SenderStats()
        for s in self.senders.values():
            total.received += s.received
            total.lost += s.lost
            total.duplicates += s.duplicates
            total.reordered += s.reordered
        return total
