"""`ddpi-mav record` as a subprocess against the fake autopilot: counts, faults, kill -9, signals, errors."""

import json
import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from mcap.stream_reader import StreamReader

from ddpi_mav.flightlog import read_flight_log
from ddpi_mav.link.testpeer import FakeAutopilot, PeerConfig

pytestmark = pytest.mark.timeout(90)
ROOT = Path(__file__).resolve().parents[2]
TOPIC_OF = {"ATTITUDE": "/vehicle/attitude", "LOCAL_POSITION_NED": "/vehicle/local_position",
            "HEARTBEAT": "/vehicle/heartbeat", "COMMAND_ACK": "/vehicle/command_ack"}


def _free_port():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _cli(*args):
    return [sys.executable, "-m", "ddpi_mav.cli", *map(str, args)]


def _start_recorder(port, out, *extra):
    proc = subprocess.Popen(_cli("record", "--connect", f"udpin://127.0.0.1:{port}", "-o", out, *extra),
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 15
    while time.monotonic() < deadline:  # bound once we can no longer bind the port ourselves
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            try:
                s.bind(("127.0.0.1", port))
            except OSError:
                return proc
        if proc.poll() is not None:
            break
        time.sleep(0.02)
    proc.kill()
    raise AssertionError(f"recorder did not bind: {proc.communicate()}")


def _stream_reader_messages(path):
    """Messages the stock mcap library reads from a (possibly truncated) file, per channel topic."""
    channels, counts = {}, {}
    with open(path, "rb") as f:
        try:
            for record in StreamReader(f).records:
                kind = type(record).__name__
                if kind == "Channel":
                    channels[record.id] = record.topic
                elif kind == "Message":
                    topic = channels[record.channel_id]
                    counts[topic] = counts.get(topic, 0) + 1
        except Exception:  # noqa: BLE001 - end of a truncated file
            pass
    return counts


def test_records_everything_sent_then_sigint_finishes_cleanly(tmp_path):
    port, out = _free_port(), tmp_path / "rec.mcap"
    proc = _start_recorder(port, out, "--message-rate-hz", "ATTITUDE=100")
    with FakeAutopilot(PeerConfig(gcs=("127.0.0.1", port))) as peer:
        time.sleep(3.0)
    time.sleep(0.3)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=20)
    assert proc.returncode == 0, stderr
    assert "/vehicle/attitude" in stdout and "lost 0" in stdout
    log = read_flight_log(out)
    assert not log.truncated
    for name, topic in TOPIC_OF.items():
        assert len(log.topic(topic)) == peer.sent[name], (name, dict(peer.sent))
    assert peer.received["COMMAND_LONG"] == 1  # passive: only the SET_MESSAGE_INTERVAL request
    assert log.topic("/ddpi/event")["stop_reason"][-1] == "USER_ABORT"
    assert json.loads(log.metadata["ddpi"]["vehicle"]) == {"sysid": 1, "compid": 1}


class LateHeartbeatAutopilot(FakeAutopilot):
    """Streams telemetry at once but sends its first heartbeat only ``delay_s`` later (a vehicle heard mid-way
    through its 1 Hz heartbeat period, exaggerated)."""

    delay_s = 1.0

    def _send_heartbeat(self) -> None:
        if time.monotonic() - self._t0 >= self.delay_s:
            super()._send_heartbeat()


def test_summary_rates_cover_the_messages_held_before_the_first_heartbeat(tmp_path):
    port, out = _free_port(), tmp_path / "late.mcap"
    proc = _start_recorder(port, out)
    with LateHeartbeatAutopilot(PeerConfig(gcs=("127.0.0.1", port))) as peer:
        time.sleep(3.0)
    proc.send_signal(signal.SIGINT)  # at once: the summary's time span ends within ~0.1 s of the last message
    stdout, stderr = proc.communicate(timeout=20)
    assert proc.returncode == 0, stderr
    rates = {line.split()[0]: float(line.split()[2]) for line in stdout.splitlines() if line.startswith("/vehicle/")}
    log = read_flight_log(out)
    att = log.topic("/vehicle/attitude")
    assert len(att) == peer.sent["ATTITUDE"]  # the held messages are logged ...
    print(f"\nATTITUDE sent at {peer.config.rates_hz['ATTITUDE']:g} Hz, summary says {rates['/vehicle/attitude']} Hz")
    # ... and the rates count their time too: the summary's time covers the messages' own span (from the first
    # heartbeat it would be a second short); how long the recorder then takes to stop varies with the machine's load,
    # so the rates are checked against that time, not against the 50 Hz the peer sent at
    recorded_s = float(re.search(r"messages in ([0-9.]+) s", stdout).group(1))
    assert recorded_s >= (att.log_time_ns[-1] - att.log_time_ns[0]) / 1e9 - 0.05, recorded_s
    for topic in ("/vehicle/attitude", "/vehicle/local_position"):
        assert rates[topic] == pytest.approx(len(log.topic(topic)) / recorded_s, rel=0.02), topic  # 0.1 s printed


def test_faulty_sender_keeps_recording(tmp_path):
    port, out = _free_port(), tmp_path / "faulty.mcap"
    proc = _start_recorder(port, out, "--duration-s", "2")
    with FakeAutopilot(PeerConfig(gcs=("127.0.0.1", port), fault_ratio=0.05,
                                  rates_hz={"ATTITUDE": 250.0, "LOCAL_POSITION_NED": 50.0})) as peer:
        stdout, stderr = proc.communicate(timeout=30)
    assert proc.returncode == 0, stderr
    assert peer.faults["garbage"] > 10 and peer.faults["duplicate"] > 10 and peer.faults["reorder"] > 10
    link = read_flight_log(out).topic("/ddpi/link")
    assert link["bad_frames"][-1] > 0 and link["duplicates"][-1] > 0 and link["reordered"][-1] > 0
    assert link["lost"][-1] <= 3
    assert "bad frames" in stdout


def test_kill_9_leaves_a_readable_log_with_most_messages(tmp_path):
    port, out = _free_port(), tmp_path / "killed.mcap"
    proc = _start_recorder(port, out)
    with FakeAutopilot(PeerConfig(gcs=("127.0.0.1", port),
                                  rates_hz={"ATTITUDE": 250.0, "LOCAL_POSITION_NED": 100.0})) as peer:
        time.sleep(5.0)
        sent = sum(peer.sent.values())
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    stock = _stream_reader_messages(out)
    recovered = sum(stock.values())
    print(f"kill -9 after 5 s: recovered {recovered} of {sent} sent ({100 * recovered / sent:.1f} %)")
    assert recovered >= 0.8 * sent, (recovered, sent)
    log = read_flight_log(out)
    assert log.truncated and log.message_count >= recovered


def test_sigterm_also_finishes_the_file(tmp_path):
    port, out = _free_port(), tmp_path / "term.mcap"
    proc = _start_recorder(port, out)
    with FakeAutopilot(PeerConfig(gcs=("127.0.0.1", port))):
        time.sleep(1.5)
        proc.send_signal(signal.SIGTERM)
        proc.communicate(timeout=20)
    assert proc.returncode == 0
    assert not read_flight_log(out).truncated


@pytest.mark.parametrize("args, words", [
    (["record", "--connect", "sctp://127.0.0.1:5760", "-o", "{tmp}/a.mcap"], "unknown connection URL scheme"),
    (["record", "--connect", "udpin://127.0.0.1:{port}", "-o", "/proc/forbidden/a.mcap"], "cannot create flight log"),
    (["record", "--connect", "udpin://127.0.0.1:{port}", "-o", "{tmp}/b.mcap", "--heartbeat-timeout-s", "0.5"],
     "no autopilot heartbeat"),
    (["record", "--connect", "udpin://127.0.0.1:{port}", "-o", "{tmp}/c.mcap", "--duration-s", "0.4"],
     "within 0.4 s"),
    (["inspect", "{tmp}/notmcap.mcap"], "not an MCAP file"),
    (["inspect", "{tmp}/absent.mcap"], "cannot read flight log"),
])
def test_errors_are_one_line_exit_1(tmp_path, args, words):
    (tmp_path / "notmcap.mcap").write_text("just text\n")
    args = [a.format(tmp=tmp_path, port=_free_port()) for a in args]
    proc = subprocess.run(_cli(*args), cwd=ROOT, capture_output=True, text=True, timeout=30)
    assert proc.returncode == 1
    assert words in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert "Traceback" not in proc.stderr
    assert not (tmp_path / "b.mcap").exists() and not (tmp_path / "c.mcap").exists()


@pytest.mark.parametrize("bad", [["--duration-s", "-1"], ["--message-rate-hz", "NOPE=5"], ["--message-rate-hz", "ATTITUDE"]])
def test_bad_flags_are_usage_errors(tmp_path, bad):
    proc = subprocess.run(_cli("record", "-o", tmp_path / "x.mcap", *bad), cwd=ROOT, capture_output=True,
                          text=True, timeout=30)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
