"""The stub's byte-stream links: frames cut out of a stream, a real pty pair and TCP loopback, bad paths."""

import os
import socket
import time
import tty

from sitl_stub.__main__ import main
from sitl_stub.codec import Codec
from sitl_stub.stream_link import SerialLink, TcpListenLink, split_frames


def _frames(n):
    codec = Codec(sysid=7, compid=1)
    return [codec.encode(codec.mav.heartbeat_encode(6, 8, 0, 0, 4)) for _ in range(n)]


def test_split_frames_keeps_a_partial_frame_and_skips_garbage():
    a, b, c = _frames(3)
    whole, rest = split_frames(b"\x00\x01" + a + b + c[:5])
    assert whole == a + b and rest == c[:5]
    whole, rest = split_frames(rest + c[5:])
    assert whole == c and rest == b""


def test_serial_link_on_a_pty_pair_reads_frames_split_across_writes():
    master, slave = os.openpty()
    tty.setraw(slave)
    link = SerialLink(os.ttyname(slave))
    try:
        a, b = _frames(2)
        os.write(master, a + b[:4])
        time.sleep(0.05)
        first = link.recv()
        os.write(master, b[4:])
        time.sleep(0.05)
        assert first == [(a, (os.ttyname(slave), 0))] and link.recv()[0][0] == b
        link.send([a], 0.0)
        assert os.read(master, 100) == a
    finally:
        link.close()
        os.close(master)
        os.close(slave)


def test_tcp_link_serves_one_client_then_the_next():
    link = TcpListenLink(("127.0.0.1", 0))
    try:
        first = socket.create_connection(link.address)
        link.poll(0.0)
        second = socket.create_connection(link.address)   # waits in the backlog
        link.poll(0.0)
        (a,) = _frames(1)
        link.send([a], 0.0)
        assert first.recv(100) == a
        first.close()
        time.sleep(0.05)
        assert link.recv() == [] and link.conn is None     # EOF: the first client left
        link.poll(0.0)
        link.send([a], 0.0)
        assert second.recv(100) == a and link.connects == 2
        second.close()
    finally:
        link.close()


def test_a_missing_serial_device_exits_2_in_one_line(capsys):
    assert main(["--bind", "127.0.0.1:0", "--serial", "/dev/ttyNOPE9"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot open serial device /dev/ttyNOPE9" in err[0]
