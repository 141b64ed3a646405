"""Sans-I/O MAVLink codec: bytes in, pymavlink message objects out; messages in, bytes out.

The only module of ``ddpi_mav`` that imports pymavlink (its generated v2 ``development``
dialect: ``common`` plus the messages still in development that PX4 sends; never ``mavutil``).
Parsing is robust: bad CRCs, bad prefixes, truncated frames and bad signatures are counted in
:attr:`MavlinkCodec.bad_frames` and dropped, never raised. The parse work per datagram is bounded:
after :data:`MAX_FALSE_STARTS` bad frames the rest of the datagram is dropped (one 65,000-byte
random datagram used to cost ~425 false frame starts). MAVLink 1 and 2 frames are both accepted;
output is MAVLink 2 (signed when a key is set).

Signing (a key set): a signed frame is accepted only if its signature verifies (a wrong key or a
replay is rejected, HEARTBEAT included); an unsigned frame only if its id is in the unsigned
whitelist, and it comes back marked ``signed=False`` so that the caller can keep it from changing
any state (see docs/link.md).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from typing import Any, NamedTuple

from pymavlink.dialects.v20 import development as dialect

from ddpi_mav.errors import ConfigError

MAVLinkMessage = dialect.MAVLink_message
_BAD = dialect.MAVLink_bad_data
_UNKNOWN = dialect.MAVLink_unknown
_V1, _V2 = dialect.PROTOCOL_MARKER_V1, dialect.PROTOCOL_MARKER_V2
_FRAME_V1, _FRAME_V2 = dialect.HEADER_LEN_V1 + 2, dialect.HEADER_LEN_V2 + 2  # header + CRC, without payload
_SIG_LEN, _SIGNED = dialect.MAVLINK_SIGNATURE_BLOCK_LEN, dialect.MAVLINK_IFLAG_SIGNED
MAX_FALSE_STARTS = 16  #: bad frames after which the rest of a datagram is not parsed
_SIGNING_EPOCH_S = 1420070400  # 2015-01-01T00:00:00Z, MAVLink 2 signing epoch
#: PX4's unsigned whitelist (newest PX4 also lets HEARTBEAT through unsigned; PX4_CONTRACT §7)
PX4_UNSIGNED_WHITELIST = frozenset({dialect.MAVLINK_MSG_ID_HEARTBEAT, dialect.MAVLINK_MSG_ID_RADIO_STATUS,
                                    dialect.MAVLINK_MSG_ID_ADSB_VEHICLE, dialect.MAVLINK_MSG_ID_COLLISION})


class Frame(NamedTuple):
    """One well-framed frame of a datagram: the decoded message (None for an id the dialect does not
    know, whose CRC cannot be checked), its header, its raw bytes (``key``: identity for duplicate
    detection) and whether its signature verified."""

    msg: Any
    sysid: int
    compid: int
    seq: int
    msgid: int
    key: bytes
    signed: bool


class MavlinkCodec:
    """MAVLink 2 framing for one local identity (``src_system``/``src_component``).

    Parameters
    ----------
    src_system, src_component : int
        Our ids in outgoing frames (245/190 = a MAVSDK-like ground station).
    signing_key : bytes, optional
        32-byte MAVLink 2 secret key; outgoing frames are signed and incoming ones checked.
    allow_unsigned : iterable of int, optional
        Message ids accepted unsigned when a key is set (default: PX4's whitelist).
    link_id : int
        Signing link id (0..255).
    """

    def __init__(self, src_system: int = 245, src_component: int = 190, *, signing_key: bytes | None = None,
                 allow_unsigned: Iterable[int] | None = None, link_id: int = 0) -> None:
        self.mav = dialect.MAVLink(None, srcSystem=src_system, srcComponent=src_component)
        self.mav.robust_parsing = True
        self.bad_frames = 0          #: frames dropped: bad CRC/prefix/length/signature, truncated
        self.unknown_frames = 0      #: well-formed frames of message ids this dialect does not know
        self.frames_received = 0     #: good frames decoded
        self.bytes_received = 0
        self.last_bad_reason = ""
        self._keyed = False
        self._stream = b""           # start of a frame split across stream reads (feed_stream)
        if signing_key is not None:
            self.enable_signing(signing_key, allow_unsigned=allow_unsigned, link_id=link_id)

    # -- receiving ---------------------------------------------------------------------------
    def feed(self, data: bytes, datagram: bool = False) -> list[Any]:
        """Parse ``data``; return the good messages (bad and unknown frames only counted).

        With ``datagram=True`` ``data`` is one UDP datagram (see :meth:`feed_frames`); otherwise a
        byte stream for pymavlink's parser.
        """
        if datagram:
            return [f.msg for f in self.feed_frames(data) if f.msg is not None]
        self.bytes_received += len(data)
        parsed = self.mav.parse_buffer(data)
        if not parsed:
            return []
        good = []
        for msg in parsed:
            if isinstance(msg, _BAD):
                self._bad(msg.reason)
            elif isinstance(msg, _UNKNOWN):
                self.unknown_frames += 1
            elif self._signature_failed(msg):
                self._bad("bad signature")
            else:
                good.append(msg)
        self.frames_received += len(good)
        return good

    def feed_frames(self, data: bytes) -> list[Frame]:
        """The well-framed frames of one UDP datagram: decoded ones and, with ``msg=None``, those of ids
        the dialect does not know (so their sequence numbers still count).

        Frames never span datagrams, so each is cut out by its header and decoded directly; a frame
        left incomplete at the end is dropped and counted instead of being spliced with the next
        datagram. An unknown-id frame counts as well-framed only if it ends the datagram or another
        frame start follows it. After MAX_FALSE_STARTS bad frames the rest is dropped.
        """
        self.bytes_received += len(data)
        frames: list[Frame] = []
        n, pos, bad0 = len(data), 0, self.bad_frames
        while pos < n:
            if self.bad_frames - bad0 >= MAX_FALSE_STARTS:
                self._bad(f"datagram abandoned after {MAX_FALSE_STARTS} bad frames ({n - pos} bytes left)")
                break
            end, flags = _frame_end(data, pos, n)
            if end < 0:
                skip = _next_start(data, pos + 1, n) if end == -1 else n
                self._bad("bad prefix" if end == -1 else "truncated frame at end of datagram")
                pos = skip
                continue
            frame = self._frame(data, pos, end, flags)
            pos = end
            if frame is not None:
                frames.append(frame)
        self.frames_received += sum(1 for f in frames if f.msg is not None)
        return frames

    def feed_stream(self, data: bytes) -> list[Frame]:
        """The complete frames of a byte stream (TCP, serial) so far, as :meth:`feed_frames` gives them.

        A frame may be split across reads (its start is kept for the next call, at most one frame of
        280 bytes) and one read may hold several. A frame that fails its CRC resynchronises on the next
        frame start after its first byte (line noise can fake a start byte; a frame with a good CRC and a
        bad signature is skipped whole); a run of bytes before a
        frame start counts as one bad frame. :meth:`reset_stream` forgets a partial frame (reconnect).
        """
        buf = self._stream + data if self._stream else data
        self.bytes_received += len(data)
        frames: list[Frame] = []
        n, pos = len(buf), 0
        while pos < n:
            end, flags = _frame_end(buf, pos, n)
            if end == -1:
                self._bad("bad prefix")
                pos = _next_start(buf, pos + 1, n)
                continue
            if end == -2:
                break
            bad = self.bad_frames
            frame = self._frame(buf, pos, end, flags, stream=True)
            if frame is None and self.bad_frames != bad and "signature" not in self.last_bad_reason.lower():
                pos = _next_start(buf, pos + 1, n)
                continue
            pos = end
            if frame is not None:
                frames.append(frame)
        self._stream = bytes(buf[pos:])
        self.frames_received += sum(1 for f in frames if f.msg is not None)
        return frames

    def reset_stream(self) -> None:
        """Drop a partial frame kept by :meth:`feed_stream` (the byte stream was reconnected)."""
        self._stream = b""

    def _frame(self, data: bytes, pos: int, end: int, flags: int, stream: bool = False) -> Frame | None:
        raw = data if pos == 0 and end == len(data) else bytes(data[pos:end])
        if flags & ~_SIGNED:
            self._bad(f"invalid incompat_flags 0x{flags:x}")
            return None
        try:
            msg = self.mav.decode(bytearray(raw))
        except dialect.MAVError as error:
            self._bad(error.message)
            return None
        if raw[0] == _V2:
            seq, sysid, compid, msgid = raw[4], raw[5], raw[6], raw[7] | raw[8] << 8 | raw[9] << 16
        else:
            seq, sysid, compid, msgid = raw[2], raw[3], raw[4], raw[5]
        if isinstance(msg, _UNKNOWN):
            if not stream and end < len(data) and data[end] not in (_V1, _V2):
                self._bad(f"unknown message id {msgid} not followed by a frame")
                return None
            self.unknown_frames += 1
            return Frame(None, sysid, compid, seq, msgid, raw, False)
        if self._signature_failed(msg):
            self._bad("bad signature")
            return None
        return Frame(msg, sysid, compid, seq, msgid, raw, bool(getattr(msg, "_signed", False)))

    def _signature_failed(self, msg: Any) -> bool:
        """True for a frame that carries a signature which did not verify (wrong key, replay)."""
        return (self._keyed and bool(msg._header.incompat_flags & _SIGNED)
                and not getattr(msg, "_signed", False))

    def _bad(self, reason: str) -> None:
        self.bad_frames += 1
        self.last_bad_reason = reason

    # -- sending -----------------------------------------------------------------------------
    def encode(self, msg: Any, force_mavlink1: bool = False) -> bytes:
        """Frame ``msg`` (built with ``self.mav.*_encode``) with our ids and the next sequence number."""
        buf = msg.pack(self.mav, force_mavlink1=force_mavlink1)
        self.mav.seq = (self.mav.seq + 1) % 256
        self.mav.total_packets_sent += 1
        return buf

    # -- signing -----------------------------------------------------------------------------
    def enable_signing(self, key: bytes, *, allow_unsigned: Iterable[int] | None = None, link_id: int = 0,
                       sign_outgoing: bool = True) -> None:
        """Sign outgoing frames with ``key`` and accept only signed frames (plus ``allow_unsigned`` ids)."""
        if len(key) != 32:
            raise ConfigError(f"a MAVLink signing key has 32 bytes, got {len(key)}")
        allowed = PX4_UNSIGNED_WHITELIST if allow_unsigned is None else frozenset(allow_unsigned)
        signing = self.mav.signing
        signing.secret_key = bytes(key)
        signing.sign_outgoing = sign_outgoing
        signing.link_id = int(link_id) & 0xFF
        signing.timestamp = int((time.time() - _SIGNING_EPOCH_S) * 1e5)
        signing.allow_unsigned_callback = _allow_ids(allowed)
        self._keyed = True

    def signing_stats(self) -> dict[str, int]:
        """Counters of the signing layer (good/bad signatures, unsigned accepted/rejected)."""
        s = self.mav.signing
        return {"signed": s.sig_count, "good": s.goodsig_count, "bad": s.badsig_count,
                "unsigned_accepted": s.unsigned_count, "rejected": s.reject_count}


def _frame_end(data: bytes, pos: int, n: int) -> tuple[int, int]:
    """(end, incompat_flags) of the frame starting at ``pos``; end -1 = no frame start, -2 = truncated."""
    magic = data[pos]
    if magic == _V2:
        if pos + 3 > n:
            return -2, 0
        flags = data[pos + 2]
        end = pos + _FRAME_V2 + data[pos + 1] + (_SIG_LEN if flags & _SIGNED else 0)
    elif magic == _V1:
        if pos + 2 > n:
            return -2, 0
        flags, end = 0, pos + _FRAME_V1 + data[pos + 1]
    else:
        return -1, 0
    return (end, flags) if end <= n else (-2, 0)


def _next_start(data: bytes, pos: int, n: int) -> int:
    """Index of the next possible frame start at or after ``pos`` (``n`` if none)."""
    v2, v1 = data.find(bytes([_V2]), pos), data.find(bytes([_V1]), pos)
    starts = [i for i in (v1, v2) if i >= 0]
    return min(starts) if starts else n


def _allow_ids(allowed: frozenset[int]) -> Callable[[Any, int], bool]:
    def allow(_mav: Any, msg_id: int) -> bool:
        return msg_id in allowed
    return allow


# -- dialect lookup ------------------------------------------------------------------------
def message_class(name_or_id: str | int) -> type:
    """The pymavlink message class of a name (``"ATTITUDE"``) or id; ConfigError if unknown."""
    if isinstance(name_or_id, int):
        cls = dialect.mavlink_map.get(name_or_id)
    else:
        cls = getattr(dialect, f"MAVLink_{name_or_id.lower()}_message", None)
    if cls is None:
        raise ConfigError(f"unknown MAVLink message {name_or_id!r}")
    return cls


def message_id(name: str) -> int:
    """MAVLink message id of a message name; ConfigError if unknown."""
    return int(message_class(name).id)
