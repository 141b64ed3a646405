"""What ground stations ask of the stub beyond flight (issue 13 points 16, 17), over real UDP on loopback with
pymavlink's codec: long STATUSTEXTs in MAVLink 2 chunks as PX4 sends them, MAVLink FTP answered as PX4 does when
it has no such file (so MAVProxy falls back to the parameter protocol at once)."""

from __future__ import annotations

import struct

import pytest

from tests.integration.test_stub_rawclient import connected

pytestmark = pytest.mark.timeout(30)
FTP_HEADER = struct.Struct("<HBBBBBBI")  # seq, session, opcode, size, req_opcode, burst_complete, padding, offset
OPEN_FILE_RO, READ_FILE, RESET_SESSIONS, TERMINATE, ACK, NAK = 4, 5, 2, 1, 128, 129
ERR_INVALID_SESSION, ERR_FILE_NOT_FOUND, ERR_UNKNOWN_COMMAND = 4, 10, 7


def _reassemble(chunks) -> str:
    """STATUSTEXT chunks of one id joined in chunk_seq order; all but the last fill their 50 bytes."""
    ordered = sorted(chunks, key=lambda m: m.chunk_seq)
    assert [m.chunk_seq for m in ordered] == list(range(len(ordered)))
    assert all(len(m.text) == 50 for m in ordered[:-1]) and len(ordered[-1].text) < 50
    return "".join(m.text for m in ordered)


def test_a_long_status_text_arrives_whole_in_chunks_sharing_an_id():
    with connected(speed=5.0) as (client, _stub):
        client.heartbeat()
        mark = client.mark()
        ack = client.command(176, 1, 6, 0)  # OFFBOARD without a set-point: refused with a long reason
        assert ack.result == 1
        client.wait("STATUSTEXT", lambda m: m.chunk_seq == 1, after=mark)
        texts = client.since(mark, "STATUSTEXT")
        ids = {m.id for m in texts}
        assert len(ids) == 1 and 0 not in ids  # id 0 would mean "single chunk" to a receiver
        whole = _reassemble(texts)
        assert whole == "Switching to Offboard is currently not available: no offboard signal"
        assert all(m.severity == 2 for m in texts) and len(texts) == 2
        mark = client.mark()
        assert client.command(400, 1).result == 0
        short = client.wait("STATUSTEXT", after=mark)
        assert short.text == "Armed by external command" and short.id not in ids  # one id per message


def _ftp(client, seq, opcode, session=0, offset=0, data=b""):
    payload = FTP_HEADER.pack(seq, session, opcode, len(data), 0, 0, 0, offset) + data
    mark = client.mark()
    client.send(client.mav.file_transfer_protocol_encode(0, 1, 1, list(payload.ljust(251, b"\0"))))
    reply = client.wait("FILE_TRANSFER_PROTOCOL", after=mark, timeout=2.0)
    assert (reply.target_network, reply.target_system, reply.target_component) == (0, 245, 190)
    head = FTP_HEADER.unpack(bytes(reply.payload[:FTP_HEADER.size]))
    body = bytes(reply.payload[FTP_HEADER.size:FTP_HEADER.size + head[3]])
    return head, body


def test_ftp_answers_at_once_with_px4_naks_so_mavproxy_falls_back_to_the_param_protocol():
    with connected(speed=5.0) as (client, _stub):
        client.heartbeat()
        (seq, _session, opcode, size, req, *_), body = _ftp(client, 7, OPEN_FILE_RO,
                                                            data=b"@PARAM/param.pck?withdefaults=1")
        assert (seq, opcode, req, size, body) == (8, NAK, OPEN_FILE_RO, 1, bytes([ERR_FILE_NOT_FOUND]))
        (seq, _s, opcode, _n, req, *_), body = _ftp(client, 9, READ_FILE, session=3)
        assert (seq, opcode, req, body) == (10, NAK, READ_FILE, bytes([ERR_INVALID_SESSION]))
        (seq, _s, opcode, _n, req, *_), _ = _ftp(client, 11, RESET_SESSIONS)
        assert (seq, opcode, req) == (12, ACK, RESET_SESSIONS)
        (_, _s, opcode, _n, req, *_), body = _ftp(client, 13, 77)
        assert (opcode, req, body) == (NAK, 77, bytes([ERR_UNKNOWN_COMMAND]))
