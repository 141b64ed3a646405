"""Record the real sitl_stub (subprocess, speed x5: 10 s of vehicle time in ~2 s of wall time).

A counting relay in the test process sits between stub and recorder and counts, with its own
pymavlink parser, every message the stub sent; the log must hold the same per topic (+-2 %).
"""

import json
import select
import signal
import socket
import subprocess
import sys
import threading
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from pymavlink.dialects.v20 import common as mavlink2

from ddpi_mav.flightlog import read_flight_log
from ddpi_mav.flightlog.schema import vehicle_topic
from tools.bench_hostile import free_port, wait_bound

pytestmark = pytest.mark.timeout(240)
ROOT = Path(__file__).resolve().parents[2]
SPEED = 5.0
VEHICLE_SECONDS = 10.0


class CountingRelay:
    """Forwards stub <-> recorder datagrams on one socket, counting the stub's messages by type."""

    def __init__(self, recorder_port):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.port = self.sock.getsockname()[1]
        self.recorder = ("127.0.0.1", recorder_port)
        self.stub = None
        self.counts = Counter()
        self.parser = mavlink2.MAVLink(None)
        self.parser.robust_parsing = True
        self.first_seen = None
        self.vehicle_time_s = 0.0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self):
        while not self._stop.is_set():
            if not select.select([self.sock], [], [], 0.05)[0]:
                continue
            data, addr = self.sock.recvfrom(65536)
            if addr == self.recorder:
                if self.stub is not None:
                    self.sock.sendto(data, self.stub)
                continue
            self.stub = addr
            self.first_seen = self.first_seen or time.monotonic()
            for msg in self.parser.parse_buffer(data) or []:
                if msg.get_type() not in ("BAD_DATA",) and msg.get_srcSystem() == 1 and msg.get_srcComponent() == 1:
                    self.counts[msg.get_type()] += 1
                    self.vehicle_time_s = max(self.vehicle_time_s, getattr(msg, "time_boot_ms", 0) * 1e-3)
            self.sock.sendto(data, self.recorder)

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join(timeout=5)
        self.sock.close()


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    out = tmp_path_factory.mktemp("stub") / "stub.mcap"
    port = free_port()
    recorder = subprocess.Popen(
        [sys.executable, "-m", "ddpi_mav.cli", "record", "--connect", f"udpin://127.0.0.1:{port}", "-o", str(out),
         "--message-rate-hz", "ATTITUDE=200"], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        wait_bound(port, recorder)
        with CountingRelay(port) as relay:
            stub = subprocess.Popen([sys.executable, "-m", "sitl_stub", "--bind", "127.0.0.1:0", "--gcs",
                                     f"127.0.0.1:{relay.port}", "--speed", str(SPEED)], cwd=ROOT,
                                    stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            deadline = time.monotonic() + 20
            while relay.first_seen is None and time.monotonic() < deadline:
                time.sleep(0.01)
            assert relay.first_seen is not None, "the stub sent nothing"
            deadline = time.monotonic() + 60.0  # a bound: the stub may run much slower than x5 on a busy machine
            while relay.vehicle_time_s < VEHICLE_SECONDS + 0.1 and time.monotonic() < deadline:
                time.sleep(0.01)
            stub.send_signal(signal.SIGINT)
            stub_out = stub.communicate(timeout=60)  # hang bounds: > 20 s seen once under load
            time.sleep(0.5)  # let the last datagrams through
            counts = dict(relay.counts)
        recorder.send_signal(signal.SIGINT)
        stdout, stderr = recorder.communicate(timeout=60)
    finally:
        for p in (recorder,):
            if p.poll() is None:
                p.kill()
    assert recorder.returncode == 0, stderr
    return {"path": out, "sent": counts, "stdout": stdout, "stub": stub_out}


def test_stock_mcap_reader_sees_json_topics(recording):
    with open(recording["path"], "rb") as f:
        summary = make_reader(f).get_summary()
    topics = {c.topic: c for c in summary.channels.values()}
    assert {"/vehicle/heartbeat", "/vehicle/attitude", "/vehicle/local_position"} <= set(topics)
    assert {vehicle_topic(name) for name in recording["sent"]} <= set(topics)
    assert {c.message_encoding for c in topics.values()} == {"json"}
    assert {s.encoding for s in summary.schemas.values()} == {"jsonschema"}


def test_counts_match_what_the_stub_sent(recording):
    log = read_flight_log(recording["path"])
    diffs = {}
    for name, sent in recording["sent"].items():
        got = len(log.topic(vehicle_topic(name)))
        diffs[name] = got - sent
        assert abs(got - sent) <= 0.02 * sent, (name, got, sent)
    print("recorded - sent per type:", diffs)
    att = log.topic("/vehicle/attitude")
    assert len(att) > 100 * VEHICLE_SECONDS * 0.9  # at least PX4's onboard 100 Hz
    print("stub sent:", json.dumps(recording["sent"], sort_keys=True))


def test_vehicle_timestamps_monotonic_per_topic(recording):
    log = read_flight_log(recording["path"])
    for name, data in log.topics.items():
        if not name.startswith("/vehicle/"):
            continue
        t = data["t_boot_s"]
        t = t[np.isfinite(t)]
        assert (np.diff(t) >= 0).all(), name
    span = log.topic("/vehicle/attitude")["t_boot_s"]
    assert span[-1] - span[0] >= VEHICLE_SECONDS * 0.9


def test_requested_rate_is_in_the_log(recording):
    t = read_flight_log(recording["path"]).topic("/vehicle/attitude")["t_boot_s"]
    late = t[t > t[0] + 3.0]  # after the request took effect
    rate = (len(late) - 1) / (late[-1] - late[0])
    assert rate == pytest.approx(200.0, rel=0.05)
