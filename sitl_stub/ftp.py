"""MAVLink FTP (FILE_TRANSFER_PROTOCOL) as PX4 answers it for a vehicle with no files (pure: bytes in, bytes out).

PX4 (``mavlink_ftp.cpp``) replies to every request at once with ``seq + 1``, ``req_opcode`` = the request's
opcode and ACK or NAK; a NAK carries one error byte (two for ``FailErrno``: the errno). The stub serves an
empty, read-only file system: opening, listing or removing anything is ``FileNotFound`` (so MAVProxy's
``@PARAM/param.pck`` download fails at once and it falls back to the parameter protocol, as against PX4);
reads and writes have no session (``InvalidSession``); creating is ``FailErrno`` EROFS; the root lists empty
(``EOF``); ResetSessions and None are ACKed; unknown opcodes are ``UnknownCommand``.
"""

from __future__ import annotations

import struct

HEADER = struct.Struct("<HBBBBBBI")  # seq, session, opcode, size, req_opcode, burst_complete, padding, offset
PAYLOAD_BYTES = 251
ACK, NAK = 128, 129
ERR_FAIL_ERRNO, ERR_INVALID_SESSION, ERR_EOF, ERR_UNKNOWN_COMMAND, ERR_FILE_NOT_FOUND = 2, 4, 6, 7, 10
EROFS = 30
NONE, TERMINATE, RESET, LIST, OPEN_RO, READ, CREATE, WRITE, REMOVE, MKDIR, RMDIR, OPEN_WO, TRUNCATE, RENAME, \
    CRC32, BURST_READ = range(16)

_ERRORS: dict[int, bytes] = {
    TERMINATE: bytes([ERR_INVALID_SESSION]), READ: bytes([ERR_INVALID_SESSION]),
    WRITE: bytes([ERR_INVALID_SESSION]), BURST_READ: bytes([ERR_INVALID_SESSION]),
    OPEN_RO: bytes([ERR_FILE_NOT_FOUND]), REMOVE: bytes([ERR_FILE_NOT_FOUND]), RMDIR: bytes([ERR_FILE_NOT_FOUND]),
    CRC32: bytes([ERR_FILE_NOT_FOUND]),
    CREATE: bytes([ERR_FAIL_ERRNO, EROFS]), OPEN_WO: bytes([ERR_FAIL_ERRNO, EROFS]),
    MKDIR: bytes([ERR_FAIL_ERRNO, EROFS]), TRUNCATE: bytes([ERR_FAIL_ERRNO, EROFS]),
    RENAME: bytes([ERR_FAIL_ERRNO, EROFS]),
}
_ROOTS = (b"", b"/", b".")


def _error(opcode: int, data: bytes) -> bytes | None:
    """The NAK data for a request, or None to ACK it."""
    if opcode in (NONE, RESET):
        return None
    if opcode == LIST:
        return bytes([ERR_EOF if data.split(b"\0", 1)[0] in _ROOTS else ERR_FILE_NOT_FOUND])
    return _ERRORS.get(opcode, bytes([ERR_UNKNOWN_COMMAND]))


def reply(payload: bytes) -> bytes | None:
    """The reply payload (251 bytes) for a request payload, or None if it is too short to hold a header."""
    if len(payload) < HEADER.size:
        return None
    seq, session, opcode, size, _req, _burst, _pad, offset = HEADER.unpack_from(payload)
    data = bytes(payload[HEADER.size:HEADER.size + size])
    err = _error(opcode, data)
    out_op, out_data = (ACK, b"") if err is None else (NAK, err)
    head = HEADER.pack((seq + 1) & 0xFFFF, session, out_op, len(out_data), opcode, 0, 0, offset)
    return (head + out_data).ljust(PAYLOAD_BYTES, b"\0")
