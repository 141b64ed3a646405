"""STATUSTEXT as PX4 sends it: texts longer than one 50-byte field go out as MAVLink 2 chunks.

PX4's STATUSTEXT stream (``streams/STATUSTEXT.hpp``) splits a log text of up to 126 characters into
50-byte chunks sharing one ``id`` with ``chunk_seq`` 0, 1, ...; the last chunk is zero-padded (a text
that fills its last chunk exactly gets no terminator, as in PX4). PX4 increments ``id`` for every text;
the stub starts at 1 and skips 0 on wrap-around, since ``id`` 0 means "the only chunk" to receivers
(MAVProxy), and PX4's own boot messages have used id 0 long before a ground station listens.
"""

from __future__ import annotations

from dataclasses import dataclass

CHUNK_BYTES = 50  # STATUSTEXT.text
MAX_TEXT_BYTES = 126  # PX4 mavlink_log_s.text is char[127]


@dataclass(frozen=True)
class Chunk:
    """One STATUSTEXT frame's fields."""

    severity: int
    text: bytes  # up to 50 bytes (zero-padded by the encoder)
    id: int
    chunk_seq: int


def split(severity: int, text: str, text_id: int) -> list[Chunk]:
    """The chunks of one status text (UTF-8, cut at PX4's 126-byte limit)."""
    raw = text.encode()[:MAX_TEXT_BYTES]
    parts = [raw[k:k + CHUNK_BYTES] for k in range(0, len(raw), CHUNK_BYTES)] or [b""]
    return [Chunk(severity, part, text_id, seq) for seq, part in enumerate(parts)]


class TextIds:
    """PX4's per-link STATUSTEXT id counter (uint16), never 0."""

    def __init__(self) -> None:
        self._next = 1

    def take(self) -> int:
        text_id = self._next
        self._next = self._next % 0xFFFF + 1
        return text_id
