"""Signing keys from files: raw bytes, PX4's key file, hex digits, a passphrase; a missing file is a ConfigError."""

import hashlib

import pytest

from ddpi_mav.errors import ConfigError
from ddpi_mav.link.signing_key import load_signing_key


def test_load_signing_key_formats(tmp_path):
    raw = bytes(range(32))
    (tmp_path / "raw").write_bytes(raw)
    (tmp_path / "px4").write_bytes(raw + b"\x00" * 8)
    (tmp_path / "hex").write_text(raw.hex() + "\n")
    (tmp_path / "pass").write_text("secret passphrase\n")
    assert load_signing_key(tmp_path / "raw") == raw
    assert load_signing_key(tmp_path / "px4") == raw
    assert load_signing_key(tmp_path / "hex") == raw
    assert load_signing_key(tmp_path / "pass") == hashlib.sha256(b"secret passphrase").digest()
    with pytest.raises(ConfigError):
        load_signing_key(tmp_path / "missing")
