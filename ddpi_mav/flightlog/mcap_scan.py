"""Tolerant MCAP record scanner (pure): reads what a file holds, up to where it is truncated.

Unlike ``mcap.reader`` it needs no footer or summary: it walks the data section record by
record and stops at the first incomplete record, salvaging the complete messages of a
partially written last chunk (streaming decompression). Used by the flight-log reader.
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass, field
from io import BytesIO

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import Channel, Metadata, Schema

MAGIC = b"\x89MCAP0\r\n"
_REC = struct.Struct("<BQ")
_MSG = struct.Struct("<HIQQ")
_CHUNK_HEAD = struct.Struct("<QQQII")


@dataclass
class ScanResult:
    """Everything recovered from one MCAP byte string."""

    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    #: (channel_id, log_time, publish_time, data) in file order
    messages: list[tuple[int, int, int, bytes]] = field(default_factory=list)
    metadata: list[Metadata] = field(default_factory=list)
    footer_found: bool = False
    end_offset: int = 0            #: end of the last complete record
    salvaged_messages: int = 0     #: complete messages recovered from an incomplete last chunk
    lost_chunk_bytes: int = 0      #: uncompressed bytes of the incomplete chunk not recovered
    damaged_chunks: int = 0        #: complete chunks that failed CRC or decompression
    statistics_message_count: int | None = None


def _records(buf: bytes | memoryview, start: int) -> tuple[list[tuple[int, memoryview]], int]:
    """Complete ``(opcode, body)`` records from ``start``; and the offset where parsing stopped."""
    view = memoryview(buf)
    out = []
    pos, n = start, len(view)
    while pos + 9 <= n:
        opcode, length = _REC.unpack_from(view, pos)
        end = pos + 9 + length
        if end > n:
            break
        out.append((opcode, view[pos + 9:end]))
        pos = end
        if opcode == Opcode.FOOTER:
            break
    return out, pos


def _stream(body: memoryview) -> ReadDataStream:
    return ReadDataStream(BytesIO(bytes(body)))


def _decompress(compression: str, data: bytes, size: int, partial: bool) -> bytes:
    if compression == "":
        return data
    if compression == "zstd":
        import zstandard
        if not partial:
            return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
        return zstandard.ZstdDecompressor().decompressobj().decompress(data)
    if compression == "lz4":
        import lz4.frame
        if not partial:
            return lz4.frame.decompress(data)
        return lz4.frame.LZ4FrameDecompressor().decompress(data)
    raise ValueError(f"unsupported chunk compression {compression!r}")


def _inner(result: ScanResult, records: list[tuple[int, memoryview]]) -> int:
    count = 0
    for opcode, body in records:
        if opcode == Opcode.MESSAGE:
            channel_id, _seq, log_time, publish_time = _MSG.unpack_from(body, 0)
            result.messages.append((channel_id, log_time, publish_time, bytes(body[22:])))
            count += 1
        elif opcode == Opcode.SCHEMA:
            schema = Schema.read(_stream(body))
            result.schemas[schema.id] = schema
        elif opcode == Opcode.CHANNEL:
            channel = Channel.read(_stream(body))
            result.channels[channel.id] = channel
    return count


def _chunk(result: ScanResult, body: memoryview, partial: bool) -> None:
    """Unpack one chunk record body (complete, or truncated when ``partial``)."""
    if len(body) < _CHUNK_HEAD.size:
        return
    _start, _end, size, crc, clen = _CHUNK_HEAD.unpack_from(body, 0)
    pos = _CHUNK_HEAD.size
    compression = str(body[pos:pos + clen], "utf-8", errors="replace")
    pos += clen + 8
    data = bytes(body[pos:])
    try:
        raw = _decompress(compression, data, size, partial)
    except Exception:  # noqa: BLE001 - any codec failure means the chunk is damaged
        if partial:
            result.lost_chunk_bytes += size
        else:
            result.damaged_chunks += 1
        return
    if not partial and crc and zlib.crc32(raw) != crc:
        result.damaged_chunks += 1
        return
    records, stop = _records(raw, 0)
    count = _inner(result, records)
    if partial:
        result.salvaged_messages += count
        result.lost_chunk_bytes += max(size - stop, 0)


def scan(buf: bytes) -> ScanResult:
    """Recover schemas, channels, messages and metadata from MCAP bytes (``buf`` starts with the magic)."""
    result = ScanResult()
    records, stop = _records(buf, len(MAGIC))
    for opcode, body in records:
        if opcode == Opcode.CHUNK:
            _chunk(result, body, partial=False)
        elif opcode in (Opcode.MESSAGE, Opcode.SCHEMA, Opcode.CHANNEL):
            _inner(result, [(opcode, body)])
        elif opcode == Opcode.METADATA:
            result.metadata.append(Metadata.read(_stream(body)))
        elif opcode == Opcode.STATISTICS:
            result.statistics_message_count = struct.unpack_from("<Q", body, 0)[0]
        elif opcode == Opcode.FOOTER:
            result.footer_found = True
    result.end_offset = stop
    if not result.footer_found and stop + 9 <= len(buf):
        opcode, _length = _REC.unpack_from(buf, stop)
        if opcode == Opcode.CHUNK:
            _chunk(result, memoryview(buf)[stop + 9:], partial=True)
    return result
