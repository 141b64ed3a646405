"""STATUSTEXT reassembly (pure): MAVLink 2 splits a text longer than 50 bytes into chunks.

PX4 sends each chunk with the text's ``id`` (non-zero) and ``chunk_seq`` 0, 1, ...; a chunk
shorter than 50 bytes (or a NUL inside it) ends the text. ``id == 0`` is a whole text in one
message (MAVLink 1 and short texts).
"""

from __future__ import annotations

from typing import Any

CHUNK_BYTES = 50
#: a text that never ends is given up after this many chunks (PX4 texts are at most 126 chars)
MAX_CHUNKS = 8


class StatusTextJoiner:
    """Join STATUSTEXT chunks per ``(sender, id)``; :meth:`feed` returns a whole text or None."""

    def __init__(self) -> None:
        self._parts: dict[tuple[Any, int], list[str]] = {}

    def feed(self, msg: Any, sender: Any = None) -> str | None:
        """One STATUSTEXT message in; the complete text once its last chunk has arrived."""
        text = str(msg.text)
        text_id = int(getattr(msg, "id", 0) or 0)
        if not text_id:
            return text
        key = (sender, text_id)
        parts = self._parts.setdefault(key, [])
        parts.append(text)
        if len(text.encode()) >= CHUNK_BYTES and len(parts) < MAX_CHUNKS:
            return None
        return "".join(self._parts.pop(key))
