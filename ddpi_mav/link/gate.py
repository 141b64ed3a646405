"""Which frames are the vehicle's: system-id pinning, reply-address pinning, trust, per-sender counts (pure).

Rules (docs/link.md):

* The vehicle is the first autopilot HEARTBEAT (not a GCS/companion/camera...) matching
  ``sysid``/``compid`` when given; every autopilot heard is listed (:attr:`Gate.autopilots`).
* Frames of other systems are counted (``foreign_frames``) and go nowhere else.
* With a signing key only frames whose signature verified are trusted; unsigned whitelisted frames
  (HEARTBEAT, RADIO_STATUS...) are counted (``unsigned_ignored``) and change nothing, not even
  which vehicle is pinned.
* The reply address is the one the vehicle's trusted, CRC-checked frames come from. Another address
  takes over only after the current one has sent none of them for ``switch_after_s``.
* Sequence numbers count for every well-framed frame of a sender already known from a decoded one
  (so undecoded development-dialect messages are not counted as lost); at most ``max_senders`` are
  tracked, the rest lumped together in ``untracked_frames``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from ddpi_mav.link.codec import Frame, dialect
from ddpi_mav.link.seqstats import SenderStats, SequenceTracker
from ddpi_mav.link import telemetry as tm

_HEARTBEAT = dialect.MAVLINK_MSG_ID_HEARTBEAT

DROP, VEHICLE, CANDIDATE = 0, 1, 2  #: :meth:`Gate.accept` verdicts


@dataclass
class Gate:
    """Decides, frame by frame, what belongs to the vehicle (see the module docstring)."""

    sysid: int | None = None           #: wanted system id (None: the first autopilot heard)
    compid: int | None = None          #: wanted component id (None: the first autopilot of that system)
    require_signed: bool = False
    switch_after_s: float = 2.0
    max_senders: int = 32
    own: tuple[int, int] | None = None   #: our ids: frames carrying them are echoes of ours, dropped
    pinned: tuple[int, int] | None = None
    address: tuple | None = None
    autopilots: dict[tuple[int, int], int] = field(default_factory=dict)   #: heartbeats per autopilot heard
    unsigned_autopilots: set[tuple[int, int]] = field(default_factory=set)
    foreign_frames: int = 0
    unsigned_ignored: int = 0
    untracked_frames: int = 0
    address_changes: int = 0
    own_echoes: int = 0
    seq: SequenceTracker = field(default_factory=SequenceTracker)
    _address_t: float = -1e18

    def accept(self, frame: Frame, addr: tuple, t_s: float) -> int:
        """DROP (duplicate, foreign, untrusted), VEHICLE (the pinned system), CANDIDATE (before pinning)."""
        msg = frame.msg
        if (frame.sysid, frame.compid) == self.own:
            self.own_echoes += 1
            return DROP
        if self.require_signed and not frame.signed:
            self.unsigned_ignored += 1
            if msg is not None and frame.msgid == _HEARTBEAT and tm.is_autopilot_heartbeat(msg):
                self.unsigned_autopilots.add((frame.sysid, frame.compid))
            return DROP
        if msg is not None and frame.msgid == _HEARTBEAT and tm.is_autopilot_heartbeat(msg):
            self._heard_autopilot(frame, addr, t_s)
        pinned = self.pinned
        if pinned is not None and frame.sysid != pinned[0]:
            self.foreign_frames += 1
            self._count(frame, t_s)  # for the per-sender statistics only
            return DROP
        if not self._count(frame, t_s) or msg is None:
            return DROP
        if pinned is None:
            return CANDIDATE
        self._note_address(addr, t_s)
        return VEHICLE

    def _heard_autopilot(self, frame: Frame, addr: tuple, t_s: float) -> None:
        src = (frame.sysid, frame.compid)
        self.autopilots[src] = self.autopilots.get(src, 0) + 1
        if self.pinned is None and self.sysid in (None, src[0]) and self.compid in (None, src[1]):
            self.pinned = src
            self.address, self._address_t = addr, t_s

    def _count(self, frame: Frame, t_s: float) -> bool:
        """Sequence accounting; False for an exact re-send (or an untracked undecoded frame)."""
        src = (frame.sysid, frame.compid)
        senders = self.seq.senders
        if src not in senders and (frame.msg is None or len(senders) >= self.max_senders):
            self.untracked_frames += 1
            return frame.msg is not None
        return self.seq.update(src[0], src[1], frame.seq, t_s, frame.key)

    def _note_address(self, addr: tuple, t_s: float) -> None:
        if addr == self.address:
            self._address_t = t_s
        elif self.address is None or t_s - self._address_t > self.switch_after_s:
            self.address_changes += self.address is not None
            self.address, self._address_t = addr, t_s

    # -- statistics --------------------------------------------------------------------------
    def vehicle_stats(self) -> SenderStats:
        """Counters of the vehicle's system (all its components), summed."""
        return _sum(s for (sysid, _c), s in self.seq.senders.items() if self.pinned and sysid == self.pinned[0])

    def other_stats(self) -> SenderStats:
        """Counters of every other sender, summed."""
        return _sum(s for (sysid, _c), s in self.seq.senders.items() if not self.pinned or sysid != self.pinned[0])

    def other_autopilots(self) -> list[tuple[int, int]]:
        """Autopilots heard besides the pinned one."""
        return sorted(src for src in self.autopilots if src != self.pinned)

    def autopilots_warning(self, url: str) -> str:
        """The warning naming every autopilot heard when there is more than one and none was asked for."""
        if self.sysid is not None or self.pinned is None or not self.other_autopilots():
            return ""
        return (f"more than one autopilot heard on {url}: {_ids(self.autopilots)}; "
                f"using {self.pinned[0]}/{self.pinned[1]} (the first heard); choose with --sysid")

    def discovery_hint(self) -> str:
        """What was heard, for the "no autopilot heartbeat" error."""
        hint = f"; autopilots heard: {_ids(self.autopilots)}" if self.autopilots else ""
        if self.unsigned_autopilots:
            hint += f"; unsigned heartbeats (ignored with a signing key) from {_ids(self.unsigned_autopilots)}"
        return hint

    def stats(self, bad_frames: int, unknown_frames: int, signing: dict | None, socket: dict) -> dict[str, Any]:
        """``Vehicle.loss_stats()``: per sender, all senders, the vehicle's system, the others, the socket."""
        senders = {f"{s}/{c}": st.as_dict() for (s, c), st in sorted(self.seq.senders.items())}
        others = {**self.other_stats().as_dict(), "frames_foreign": self.foreign_frames,
                  "datagrams_other_address": socket.get("from_others", 0), "unsigned_ignored": self.unsigned_ignored,
                  "untracked_frames": self.untracked_frames, "own_echoes": self.own_echoes, "autopilots": [f"{s}/{c}" for s, c in self.other_autopilots()]}
        address = None if self.address is None else f"{self.address[0]}:{self.address[1]}"
        return {"senders": senders, "total": self.seq.totals().as_dict(), "bad_frames": bad_frames,
                "unknown_frames": unknown_frames, "datagrams": socket.get("datagrams", 0),
                "vehicle": self.vehicle_stats().as_dict(), "others": others, "socket": socket,
                "reply_address": address, "reply_address_changes": self.address_changes, "signing": signing}


def _ids(sources) -> str:
    return ", ".join(f"{s}/{c}" for s, c in sorted(sources))


def _sum(stats) -> SenderStats:
    total = SenderStats()
    for s in stats:
        total.received += s.received
        total.lost += s.lost
        total.duplicates += s.duplicates
        total.reordered += s.reordered
    return total
