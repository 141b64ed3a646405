"""An independent raw MAVLink client for the stub tests (pymavlink dialect codec over a plain UDP socket),
and the identity/heartbeat/arming/offboard-switch acceptance checks of issue 3.

The client shares no code with sitl_stub: it frames and parses with pymavlink's generated dialect only.
"""

from __future__ import annotations

import contextlib
import math
import select
import socket
import threading
import time

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from sitl_stub.server import StubConfig, StubServer

pytestmark = pytest.mark.timeout(60)
HOVER = 2.0 * 9.80665 / 39.2
OFFBOARD = 6 << 16
HOLD = (4 << 16) | (3 << 24)


class RawClient:
    """Receives in a thread, keeps every message with its wall receive time; helpers wait with bounds."""

    def __init__(self, stub_addr=None, sysid=245, compid=190, mavlink1=False):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.port = self.sock.getsockname()[1]
        self.stub_addr = stub_addr
        self.mav = mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self.mav.robust_parsing = True
        self.mavlink1 = mavlink1
        self.msgs: list[tuple[float, object]] = []
        self.cond = threading.Condition()
        self._stop = threading.Event()
        self._stream: threading.Thread | None = None
        self._stream_stop = threading.Event()
        self._thread = threading.Thread(target=self._rx, daemon=True)
        self._thread.start()

    def _rx(self):
        parser = mavlink2.MAVLink(None)
        parser.robust_parsing = True
        while not self._stop.is_set():
            if not select.select([self.sock], [], [], 0.05)[0]:
                continue
            try:
                data, addr = self.sock.recvfrom(65535)
            except OSError:
                continue
            if self.stub_addr is None:
                self.stub_addr = addr
            now = time.monotonic()
            got = [m for m in (parser.parse_buffer(data) or []) if m.get_msgId() >= 0]
            with self.cond:
                self.msgs.extend((now, m) for m in got)
                self.cond.notify_all()

    # --- sending ----------------------------------------------------------------------------
    def send_bytes(self, data: bytes):
        self.sock.sendto(data, self.stub_addr)

    def send(self, msg):
        buf = msg.pack(self.mav, force_mavlink1=self.mavlink1)
        self.mav.seq = (self.mav.seq + 1) % 256
        self.send_bytes(buf)

    def heartbeat(self):
        self.send(self.mav.heartbeat_encode(6, 8, 0, 0, 0))

    def command(self, cmd, *params, target=(1, 1), timeout=2.0):
        """COMMAND_LONG and its COMMAND_ACK."""
        p = list(params) + [0.0] * (7 - len(params))
        mark = self.mark()
        self.send(self.mav.command_long_encode(target[0], target[1], cmd, 0, *p))
        return self.wait("COMMAND_ACK", lambda m: m.command == cmd, timeout=timeout, after=mark)

    def set_interval(self, msg_id, hz):
        ack = self.command(511, msg_id, 1e6 / hz)
        assert ack.result == 0

    def attitude_setpoint(self, thrust, q=(1.0, 0.0, 0.0, 0.0), mask=7):
        self.send(self.mav.set_attitude_target_encode(0, 1, 1, mask, list(q), 0, 0, 0, thrust))

    def actuator_setpoint(self, roll, pitch, yaw, thrust):
        self.send(self.mav.set_actuator_control_target_encode(0, 0, 1, 1, [roll, pitch, yaw, thrust, 0, 0, 0, 0]))

    def param(self, name, timeout=2.0):
        mark = self.mark()
        self.send(self.mav.param_request_read_encode(1, 1, name.encode(), -1))
        return self.wait("PARAM_VALUE", lambda m: m.param_id == name, timeout=timeout, after=mark).param_value

    def start_stream(self, make, period_s=0.02):
        """Call ``make()`` every ``period_s`` of wall time in a thread until stop_stream()."""
        self.stop_stream()
        self._stream_stop.clear()

        def loop():
            while not self._stream_stop.wait(period_s):
                make()

        make()
        self._stream = threading.Thread(target=loop, daemon=True)
        self._stream.start()

    def stop_stream(self):
        if self._stream is not None:
            self._stream_stop.set()
            self._stream.join(timeout=2)
            self._stream = None

    # --- receiving --------------------------------------------------------------------------
    def mark(self) -> int:
        with self.cond:
            return len(self.msgs)

    def since(self, mark, mtype=None):
        with self.cond:
            return [m for _, m in self.msgs[mark:] if mtype is None or m.get_type() == mtype]

    def index_of(self, msg) -> int:
        """Position of a received message (to look at what came after it)."""
        with self.cond:
            return next(i for i, (_, m) in enumerate(self.msgs) if m is msg)

    def timed_since(self, mark, mtype):
        with self.cond:
            return [(t, m) for t, m in self.msgs[mark:] if m.get_type() == mtype]

    def wait(self, mtype, pred=None, timeout=5.0, after=None):
        """First message of ``mtype`` (after index ``after``, default: now) satisfying ``pred``."""
        start = self.mark() if after is None else after
        deadline = time.monotonic() + timeout
        with self.cond:
            i = start
            while True:
                while i < len(self.msgs):
                    m = self.msgs[i][1]
                    i += 1
                    if m.get_type() == mtype and (pred is None or pred(m)):
                        return m
                left = deadline - time.monotonic()
                if left <= 0:
                    raise AssertionError(f"no {mtype} within {timeout} s")
                self.cond.wait(left)

    def wait_vehicle_time(self, t_boot_s, timeout=10.0):
        """Wait until telemetry stamped at or after ``t_boot_s`` arrives; returns that ATTITUDE."""
        return self.wait("ATTITUDE", lambda m: m.time_boot_ms >= round(t_boot_s * 1000), timeout=timeout)

    def close(self):
        self.stop_stream()
        self._stop.set()
        self._thread.join(timeout=2)
        self.sock.close()


def start_stub(client: RawClient, **kw) -> StubServer:
    """In-process stub on an ephemeral port sending to the client's port."""
    stub = StubServer(StubConfig(bind=("127.0.0.1", 0), gcs=("127.0.0.1", client.port), **kw)).start()
    client.stub_addr = stub.address
    return stub


@contextlib.contextmanager
def connected(mavlink1: bool = False, **stub_kw):
    """(client, stub) on loopback; both closed on exit."""
    client = RawClient(mavlink1=mavlink1)
    stub = start_stub(client, **stub_kw)
    try:
        yield client, stub
    finally:
        client.close()
        stub.stop()


@pytest.fixture
def pair():
    with connected(speed=5.0) as (client, stub):
        client.heartbeat()
        yield client, stub


def _sent_with(client: RawClient, ack, hb) -> bool:
    """True if ``hb`` came in the stub's reply to the command of ``ack``: nothing but its status texts in between
    (no telemetry of a later step), however late a busy machine runs either thread."""
    between = client.since(client.index_of(ack) + 1)[:client.index_of(hb) - client.index_of(ack) - 1]
    return all(m.get_type() == "STATUSTEXT" for m in between)


def test_heartbeat_identity_and_one_hz_of_wall_time(pair):
    client, stub = pair
    mark = client.mark()
    time.sleep(3.2)
    beats = [(t, m) for t, m in client.timed_since(mark, "HEARTBEAT")]
    # at most one per second of wall time (paced on vehicle time at speed 5 they would be 16), and they keep
    # coming; the gaps are not checked: the stub thread may be late for one on a busy machine
    assert 2 <= len(beats) <= 5, [t for t, _ in beats]
    t, hb = beats[-1]
    assert (hb.type, hb.autopilot, hb.mavlink_version) == (2, 12, 3)
    assert hb.get_srcSystem() == 1 and hb.get_srcComponent() == 1
    assert hb.base_mode & 1 and hb.base_mode == 29  # disarmed Hold: CUSTOM_MODE | AUTO | GUIDED | STABILIZE
    assert hb.custom_mode == HOLD and hb.custom_mode & 0xFFFF == 0
    assert hb.system_status == 3


def test_arm_is_acked_and_sets_the_armed_bit_at_once(pair):
    client, _stub = pair
    ack = client.command(400, 1)
    assert ack.result == 0 and (ack.target_system, ack.target_component) == (245, 190)
    hb = client.wait("HEARTBEAT", lambda m: m.base_mode & 128, after=client.index_of(ack))
    assert _sent_with(client, ack, hb)  # sent at once with the ACK, not at the next 1 Hz tick
    assert hb.base_mode == 157 and hb.system_status == 4


def test_offboard_needs_fresh_setpoints_then_heartbeat_shows_it(pair):
    client, stub = pair
    assert client.command(400, 1).result == 0
    assert client.command(176, 1, 6, 0).result == 1  # TEMPORARILY_REJECTED without set-points
    client.start_stream(lambda: client.attitude_setpoint(HOVER), 0.02)
    t0 = stub.sim_time_s
    deadline = time.monotonic() + 5
    while stub.sim_time_s < t0 + 1.0 and time.monotonic() < deadline:  # >= 1 s of vehicle time
        time.sleep(0.01)
    ack = client.command(176, 1 | 128, 6, 0)
    assert ack.result == 0
    hb = client.wait("HEARTBEAT", lambda m: m.custom_mode == OFFBOARD, after=client.index_of(ack))
    assert _sent_with(client, ack, hb) and hb.base_mode & 128
    assert stub.truth().mode == "OFFBOARD"


def test_unknown_command_is_unsupported_and_commands_for_others_are_ignored(pair):
    client, _stub = pair
    assert client.command(31000).result == 3  # MAV_RESULT_UNSUPPORTED, never silence
    with pytest.raises(AssertionError):
        client.command(400, 1, target=(7, 1), timeout=0.5)
    assert client.command(400, 1, target=(1, 0)).result == 0  # pymavlink scripts address compid 0


def test_mavlink1_client_is_understood():
    with connected(mavlink1=True, speed=5.0) as (client, stub):
        client.heartbeat()
        mark = client.mark()
        ack = client.command(512, 148)
        assert ack.result == 0
        version = client.wait("AUTOPILOT_VERSION", after=mark, timeout=1.0)
        assert version.capabilities & mavlink2.MAV_PROTOCOL_CAPABILITY_MAVLINK2
        assert stub.stats()["bad_frames"] == 0


def test_sends_to_gcs_until_heard_then_replies_to_every_peer():
    gcs = RawClient()
    stub = start_stub(gcs, speed=5.0)
    other = RawClient(stub_addr=stub.address)
    try:
        gcs.wait("HEARTBEAT", timeout=3)  # nobody heard yet: telemetry goes to --gcs
        other.heartbeat()
        other.wait("ATTITUDE", timeout=2)
        gcs.heartbeat()
        mark_g, mark_o = gcs.mark(), other.mark()
        gcs.wait("ATTITUDE", after=mark_g), other.wait("ATTITUDE", after=mark_o)  # both served (bounded waits)
        assert stub.stats()["peers"] == 2
    finally:
        gcs.close()
        other.close()
        stub.stop()


def test_request_message_home_and_version_from_compid_1(pair):
    client, _stub = pair
    mark = client.mark()
    assert client.command(512, 242).result == 0
    home = client.wait("HOME_POSITION", after=mark, timeout=1)
    assert home.get_srcComponent() == 1 and abs(home.latitude * 1e-7 - 47.397742) < 1e-6
    assert client.command(512, 9999).result == 2  # DENIED: cannot produce it
    assert math.isclose(client.param("MIS_TAKEOFF_ALT"), 2.5)
