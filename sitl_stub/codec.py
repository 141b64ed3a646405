"""Sans-I/O MAVLink codec of the stub: parse MAVLink 1 and 2, send MAVLink 2, optional signing.

The parser is reset before every datagram, so a truncated frame cannot swallow the next datagram.
With a signing key, every outgoing frame is signed, and incoming frames that are unsigned, badly
signed or replayed are dropped and counted (except PX4's unsigned whitelist, see ``UNSIGNED_OK``).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink2

# HEARTBEAT (link discovery, PX4 2026), RADIO_STATUS, ADSB_VEHICLE, COLLISION are accepted unsigned.
UNSIGNED_OK = frozenset({0, 109, 246, 247})
SIGNING_EPOCH_UNIX_S = 1420070400  # 2015-01-01T00:00:00Z; signing timestamps count 10 us from here


@dataclass
class CodecStats:
    """Counters of received frames."""

    datagrams: int = 0
    frames: int = 0
    bad_frames: int = 0  # bad prefix, CRC, length, flags
    unknown: int = 0  # unknown message ids (including garbage that parsed as a header)
    signature_rejects: int = 0  # unsigned, badly signed or replayed while signing is on


def signing_timestamp(unix_s: float) -> int:
    """MAVLink 2 signing timestamp (10 us units since 2015) for a Unix time."""
    return max(0, int((unix_s - SIGNING_EPOCH_UNIX_S) * 100_000))


def read_signing_key(path: str | Path) -> bytes:
    """A 32-byte key from a file: 32 raw bytes, 64 hex digits, or a passphrase (SHA-256, as MAVProxy)."""
    data = Path(path).read_bytes()
    if len(data) == 32:
        return data
    text = data.decode("utf-8", errors="replace").strip()
    try:
        key = bytes.fromhex(text)
        if len(key) == 32:
            return key
    except ValueError:
        pass
    return hashlib.sha256(text.encode()).digest()


class Codec:
    """One pymavlink ``MAVLink`` object for both directions (sequence numbers, signing state)."""

    def __init__(self, sysid: int = 1, compid: int = 1) -> None:
        self.mav = mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self.mav.robust_parsing = True
        self.stats = CodecStats()

    @property
    def signing(self) -> bool:
        return self.mav.signing.secret_key is not None

    def enable_signing(self, key: bytes, timestamp: int, link_id: int = 0) -> None:
        """Sign output with ``key`` and require signed input (whitelist aside)."""
        s = self.mav.signing
        s.secret_key = bytes(key)
        s.timestamp = timestamp
        s.link_id = link_id
        s.sign_outgoing = True
        s.allow_unsigned_callback = lambda _mav, msg_id: msg_id in UNSIGNED_OK

    def disable_signing(self) -> None:
        s = self.mav.signing
        s.secret_key = None
        s.sign_outgoing = False
        s.allow_unsigned_callback = None

    def decode(self, datagram: bytes) -> list:
        """All valid messages in one datagram; bad frames are counted, never raised."""
        mav = self.mav
        mav.buf = bytearray()
        mav.buf_index = 0
        mav.expected_length = mavlink2.HEADER_LEN_V1 + 2
        mav.have_prefix_error = False
        self.stats.datagrams += 1
        try:
            msgs = mav.parse_buffer(datagram) or []
        except Exception:  # robust parsing should not raise; never let garbage stop the stub
            self.stats.bad_frames += 1
            return []
        good = []
        for m in msgs:
            msg_id = m.get_msgId()
            if msg_id == mavlink2.MAVLINK_MSG_ID_BAD_DATA:
                if "signature" in str(getattr(m, "reason", "")).lower():
                    self.stats.signature_rejects += 1
                else:
                    self.stats.bad_frames += 1
            elif msg_id < 0:
                self.stats.unknown += 1
            else:
                self.stats.frames += 1
                good.append(m)
        return good

    def encode(self, msg) -> bytes:
        """Frame ``msg`` as MAVLink 2 (signed when signing is on) and advance the sequence number."""
        buf = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256
        return buf
