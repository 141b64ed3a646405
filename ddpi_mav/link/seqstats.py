"""Packet loss per sender from MAVLink sequence numbers and arrival times (pure).

Each sender (sysid, compid) numbers its frames 0..255 cyclically. For every well-framed frame
(decoded or not) :meth:`SequenceTracker.update` is told the sender, the number, the arrival time
(s, any monotonic clock) and a *key*, the frame's bytes (or a hash of them):

* a **duplicate** is only an exact re-send: a key seen among the sender's last
  :data:`DUPLICATE_WINDOW` frames. It is the only frame ever reported as "drop it";
* a frame whose number is up to 127 behind the newest, and whose number was counted lost, is a
  **late** (reordered) frame: it takes back one lost frame;
* anything else is a step forward. A step of ``d`` (mod 256) means ``d - 1`` frames lost, plus
  256 for each whole cycle the outage hid: the number of cycles is the one that best matches the
  silence times the sender's recent frame rate. So a burst of 127..254 lost frames (which the
  numbers alone cannot tell from a reorder) and outages longer than a cycle are counted right.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Hashable
from dataclasses import dataclass, field

_HALF = 128
DUPLICATE_WINDOW = 64     #: frames of a sender among which an identical frame is a re-send
_RATE_SPAN_S = 0.5        #: arrival time over which the sender's frame rate is measured


@dataclass
class SenderStats:
    """Counters of one sender (frames: received, lost, duplicates, reordered)."""

    received: int = 0
    lost: int = 0
    duplicates: int = 0
    reordered: int = 0
    last_seq: int = -1
    rate_hz: float = 0.0          #: the sender's recent frame rate (0 until measured)
    _last_t: float | None = field(default=None, repr=False)
    _missing: bytearray = field(default_factory=lambda: bytearray(256), repr=False)
    _keys: deque = field(default_factory=deque, repr=False)
    _key_set: dict = field(default_factory=dict, repr=False)
    _anchor: tuple[float, int] | None = field(default=None, repr=False)

    @property
    def loss_ratio(self) -> float:
        """lost / (received + lost), 0 when nothing was expected."""
        expected = self.received + self.lost
        return self.lost / expected if expected else 0.0

    def as_dict(self) -> dict[str, float | int]:
        """Plain counters for reports and logs."""
        return {"received": self.received, "lost": self.lost, "duplicates": self.duplicates,
                "reordered": self.reordered, "loss_pct": round(100.0 * self.loss_ratio, 3)}

    # -- internals ---------------------------------------------------------------------------
    def _remember(self, key: Hashable) -> bool:
        """Record ``key``; False if it is among the recent keys (an exact re-send)."""
        keys, counts = self._keys, self._key_set
        if key in counts:
            return False
        keys.append(key)
        counts[key] = 1
        if len(keys) > DUPLICATE_WINDOW:
            del counts[keys.popleft()]
        return True

    def _step(self, seq: int, t_s: float | None) -> None:
        """A step forward to ``seq``: count the frames skipped (whole cycles from the silence)."""
        ahead = (seq - self.last_seq) & 0xFF or 256
        if t_s is not None and self._last_t is not None and self.rate_hz > 0:
            expected = (t_s - self._last_t) * self.rate_hz
            ahead += 256 * max(0, round((expected - ahead) / 256))
        missing = self._missing
        for j in range(1, min(ahead, 256)):
            missing[(seq - j) & 0xFF] = 1
        if ahead > 256:
            missing[:] = b"\x01" * 256
        missing[seq] = 0
        self.lost += ahead - 1
        self.last_seq = seq
        self._measure_rate(t_s, gap=ahead > 1)

    def _measure_rate(self, t_s: float | None, gap: bool) -> None:
        if t_s is None:
            return
        self._last_t = t_s
        position = self.received + self.lost
        if self._anchor is None or gap and self.rate_hz == 0:
            self._anchor = (t_s, position)
            return
        t0, p0 = self._anchor
        if t_s - t0 >= _RATE_SPAN_S:
            self.rate_hz = (position - p0) / (t_s - t0)
            self._anchor = (t_s, position)


class SequenceTracker:
    """Per-sender loss, duplicate and reorder counts; :meth:`update` says whether to keep a frame."""

    def __init__(self) -> None:
        self.senders: dict[tuple[int, int], SenderStats] = {}

    def update(self, sysid: int, compid: int, seq: int, t_s: float | None = None,
               key: Hashable | None = None) -> bool:
        """Account for one well-framed frame; False only for an exact re-send (drop it).

        ``t_s`` is the arrival time (s); ``key`` the frame's bytes or hash (without one, the
        sequence number stands for the content, and outages of 128..254 frames read as re-sends).
        """
        stats = self.senders.get((sysid, compid))
        if stats is None:
            stats = self.senders[(sysid, compid)] = SenderStats()
        if not stats._remember(seq if key is None else key):
            stats.duplicates += 1
            return False
        stats.received += 1
        if stats.last_seq < 0:
            stats.last_seq = seq
            stats._measure_rate(t_s, gap=False)
            return True
        if seq == (stats.last_seq + 1) & 0xFF and (t_s is None or stats._last_t is None
                                                   or (t_s - stats._last_t) * stats.rate_hz < _HALF):
            stats._missing[seq] = 0   # the common case: the next frame, no silence worth a cycle
            stats.last_seq = seq
            stats._measure_rate(t_s, gap=False)
            return True
        behind = (stats.last_seq - seq) & 0xFF
        if 0 < behind < _HALF and stats._missing[seq] and not _long_silence(stats, t_s):
            stats._missing[seq] = 0
            stats.reordered += 1
            stats.lost -= 1
            return True
        stats._step(seq, t_s)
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


def _long_silence(stats: SenderStats, t_s: float | None) -> bool:
    """True when the silence before this frame held more than half a cycle of the sender's frames."""
    if t_s is None or stats._last_t is None or stats.rate_hz <= 0:
        return False
    return (t_s - stats._last_t) * stats.rate_hz > _HALF
