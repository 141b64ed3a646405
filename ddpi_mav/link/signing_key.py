"""MAVLink 2 signing keys from files: raw, PX4's key file, hex or a passphrase (the codec takes the 32 bytes)."""

from __future__ import annotations

import hashlib
from pathlib import Path

from ddpi_mav.errors import ConfigError


def load_signing_key(path: str | Path) -> bytes:
    """Read a 32-byte signing key from a file.

    Accepted: 32 raw bytes; PX4's 40-byte ``mavlink-signing-key.bin`` (key + 8-byte timestamp);
    64 hex digits; or any other text, taken as a passphrase and hashed with SHA-256 (as
    MAVProxy's ``signing setup PASSPHRASE``).
    """
    try:
        raw = Path(path).read_bytes()
    except OSError as error:
        raise ConfigError(f"cannot read signing key file {str(path)!r}: {error.strerror or error}") from None
    if len(raw) in (32, 40):
        return raw[:32]
    text = raw.decode("utf-8", errors="strict").strip() if _is_text(raw) else ""
    if len(text) == 64 and all(c in "0123456789abcdefABCDEF" for c in text):
        return bytes.fromhex(text)
    if text:
        return hashlib.sha256(text.encode()).digest()
    raise ConfigError(f"signing key file {str(path)!r} holds {len(raw)} bytes; expected 32 raw bytes, "
                      "64 hex digits or a passphrase")


def _is_text(raw: bytes) -> bool:
    try:
        raw.decode("utf-8")
    except UnicodeDecodeError:
        return False
    return True
