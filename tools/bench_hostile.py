"""Hostile-input benchmark of the companion's link: ``record`` and ``fly`` next to a stray sender.

A stray sender on loopback (bound to its own port) aims at the companion's ``udpin`` port, starting
*before* the vehicle, with a mix of: random bytes, truncated and bad-CRC frames, valid frames of
another system (sysid 42: an autopilot HEARTBEAT and ATTITUDE with yaw = -2.5 rad as a marker),
65,000-byte random datagrams (10 % of the datagrams) and blasts (300 junk datagrams at once every
second). It counts the datagrams that come back to it (set-points, commands, heartbeats: must be 0).

* ``record``: ``ddpi-mav record`` (a subprocess) against :class:`~ddpi_mav.link.testpeer.FakeAutopilot`
  (ATTITUDE 250 Hz, LOCAL_POSITION_NED 50 Hz, sysid 1);
* ``fly``: ``ddpi-mav fly --policy pd`` (a subprocess) against the lockstep ``sitl_stub`` (in-process).

Printed per scenario: vehicle messages logged vs sent (ATTITUDE for ``record``; every /vehicle/*
message vs the stub's frames for ``fly``), foreign messages logged (must be 0), datagrams that reached
the stray sender (must be 0), the stray's datagrams, and the companion's exit code.

    python tools/bench_hostile.py [--rate 1100] [--seconds 6] [--root DIR] [--sysid 1] [--vehicle-first]

``--root`` runs the companion from another checkout (e.g. the code before the fixes).
"""

from __future__ import annotations

import argparse
import os
import random
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ddpi_mav.flightlog import read_flight_log  # noqa: E402
from ddpi_mav.link.codec import MavlinkCodec, dialect  # noqa: E402
from ddpi_mav.link.testpeer import FakeAutopilot, PeerConfig  # noqa: E402

MARK_YAW = -2.5       # the stray's ATTITUDE yaw (rad): how a foreign ATTITUDE is recognised in a log
MARK_STATUS = dialect.MAV_STATE_CRITICAL  # the stray's HEARTBEAT system_status


class StraySender(threading.Thread):
    """Sends hostile datagrams to ``target`` at ``rate`` per second for ``seconds``; counts replies."""

    def __init__(self, target: tuple[str, int], rate: float, seconds: float, seed: int = 1) -> None:
        super().__init__(name="stray", daemon=True)
        self.target, self.rate, self.seconds = target, rate, seconds
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.rng = random.Random(seed)
        self.codec = MavlinkCodec(42, 1)
        self.sent = 0
        self.oversized = 0
        self.replies = 0

    def _valid(self) -> bytes:
        mav = self.codec.mav
        if self.rng.random() < 0.2:
            msg = mav.heartbeat_encode(dialect.MAV_TYPE_QUADROTOR, dialect.MAV_AUTOPILOT_PX4, 29, 393216, MARK_STATUS)
        else:
            msg = mav.attitude_encode(int(time.monotonic() * 1000) % 2**31, 0.0, 0.0, MARK_YAW, 0.0, 0.0, 0.0)
        return self.codec.encode(msg)

    def datagram(self) -> bytes:
        """One hostile datagram: 10 % oversized, the rest junk, truncated, bad-CRC or foreign frames."""
        r, rng = self.rng.random(), self.rng
        if r < 0.10:
            self.oversized += 1
            return os.urandom(65000)
        if r < 0.35:
            return bytes([0xFD]) + os.urandom(rng.randint(1, 279))
        if r < 0.50:
            frame = self._valid()
            return frame[:rng.randint(1, len(frame) - 1)]
        if r < 0.65:
            frame = bytearray(self._valid())
            frame[12] ^= 0xFF
            return bytes(frame)
        return self._valid()

    def run(self) -> None:
        t0 = time.monotonic()
        next_blast = t0 + 1.0
        while (now := time.monotonic()) - t0 < self.seconds:
            due = int((now - t0) * self.rate)
            while self.sent < due:
                self._send(self.datagram())
            if now >= next_blast:
                for _ in range(300):
                    self._send(os.urandom(self.rng.randint(1, 280)))
                next_blast += 1.0
            self._drain()
            time.sleep(0.002)
        self._drain()

    def _send(self, data: bytes) -> None:
        try:
            self.sock.sendto(data, self.target)
        except OSError:
            pass
        self.sent += 1

    def _drain(self) -> None:
        while True:
            try:
                self.sock.recvfrom(65536)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return
            self.replies += 1


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _companion(root: Path, *args: str) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(root)}
    return subprocess.Popen([sys.executable, "-m", "ddpi_mav.cli", *args], cwd=root, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def wait_bound(port: int, proc: subprocess.Popen, timeout_s: float = 20.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and proc.poll() is None:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            try:
                s.bind(("127.0.0.1", port))
            except OSError:
                return
        time.sleep(0.02)
    raise RuntimeError(f"companion did not bind 127.0.0.1:{port}: {proc.communicate(timeout=10)}")


def _foreign(log) -> int:
    """Messages of the stray (sysid 42) in the log's /vehicle/* topics, recognised by their markers."""
    n = 0
    if "/vehicle/attitude" in log.topics:
        n += int((log.topic("/vehicle/attitude")["yaw"] == MARK_YAW).sum())
    if "/vehicle/heartbeat" in log.topics:
        n += int((log.topic("/vehicle/heartbeat")["system_status"] == MARK_STATUS).sum())
    return n


def _vehicle_count(log, topic: str | None = None) -> int:
    topics = [topic] if topic else [t for t in log.topics if t.startswith("/vehicle/")]
    return sum(len(log.topic(t)) for t in topics if t in log.topics)


def _sysid_flag(sysid: int | None) -> list[str]:
    return [] if sysid is None else ["--sysid", str(sysid)]


def bench_record(rate: float, seconds: float, root: Path, out: Path, sysid: int | None = None,
                 stray_first: bool = True) -> dict:
    """``record`` with the stray heard first (or the vehicle); ATTITUDE logged vs sent by the vehicle."""
    port = free_port()
    proc = _companion(root, "record", "--connect", f"udpin://127.0.0.1:{port}", "-o", str(out),
                      "--duration-s", f"{seconds + 2.0:g}", *_sysid_flag(sysid))
    wait_bound(port, proc)
    stray = StraySender(("127.0.0.1", port), rate, seconds)
    peer = FakeAutopilot(PeerConfig(gcs=("127.0.0.1", port), rates_hz={"ATTITUDE": 250.0, "LOCAL_POSITION_NED": 50.0}))
    first, second = (stray, peer) if stray_first else (peer, stray)
    first.start()
    time.sleep(0.5)
    second.start()
    time.sleep(seconds - 0.5)
    peer.stop()
    stray.join(timeout=seconds + 5)
    stdout, stderr = proc.communicate(timeout=seconds + 30)
    result = {"scenario": "record", "exit": proc.returncode, "stray_datagrams": stray.sent,
              "stray_oversized": stray.oversized, "stray_replies": stray.replies,
              "vehicle_sent": peer.sent["ATTITUDE"], "vehicle_logged": 0, "foreign_logged": 0,
              "stderr": stderr.strip().splitlines()[-3:], "summary": stdout.strip().splitlines()[-2:]}
    if out.exists():
        log = read_flight_log(out)
        own = log.topic("/vehicle/attitude") if "/vehicle/attitude" in log.topics else None
        result["vehicle_logged"] = 0 if own is None else int((own["yaw"] != MARK_YAW).sum())
        result["foreign_logged"] = _foreign(log)
    return result


def bench_fly(rate: float, seconds: float, root: Path, out: Path, sysid: int | None = None,
              stray_first: bool = True) -> dict:
    """``fly --policy pd`` on the lockstep stub with the stray aiming at the companion's port."""
    from sitl_stub.server import StubConfig, StubServer

    port = free_port()
    stray = StraySender(("127.0.0.1", port), rate, seconds + 30.0)
    server = StubServer(StubConfig(bind=("127.0.0.1", 0), gcs=("127.0.0.1", port), lockstep=True))
    proc = _companion(root, "fly", "--policy", "pd", "--connect", f"udpin://127.0.0.1:{port}", "-o", str(out),
                      "--duration-s", f"{seconds:g}", "--takeoff-alt-m", "1", "--quiet", *_sysid_flag(sysid))
    wait_bound(port, proc)
    first, second = (stray, server) if stray_first else (server, stray)
    first.start()
    time.sleep(0.5)
    second.start()
    try:
        stdout, stderr = proc.communicate(timeout=seconds + 60)
    finally:
        stats = server.stats()
        server.stop()
        stray.seconds = 0.0
        stray.join(timeout=5)
    result = {"scenario": "fly", "exit": proc.returncode, "stray_datagrams": stray.sent,
              "stray_oversized": stray.oversized, "stray_replies": stray.replies,
              "vehicle_sent": stats["frames_sent"], "vehicle_logged": 0, "foreign_logged": 0,
              "stop": [line for line in stdout.splitlines() if line.startswith("stop:")],
              "stderr": stderr.strip().splitlines()[-2:]}
    if out.exists():
        log = read_flight_log(out)
        result["foreign_logged"] = _foreign(log)
        result["vehicle_logged"] = _vehicle_count(log) - result["foreign_logged"]
    return result


def run(scenarios: tuple[str, ...] = ("record", "fly"), rate: float = 1100.0, seconds: float = 6.0,
        root: Path | str = ROOT, out_dir: Path | str | None = None, sysid: int | None = None,
        stray_first: bool = True) -> list[dict]:
    """Run the scenarios (``sysid``: pass ``--sysid``; ``stray_first``: the stray starts 0.5 s before the
    vehicle, else after it); a list of result dicts (see the module docstring)."""
    root = Path(root)
    with tempfile.TemporaryDirectory() as tmp:
        where = Path(out_dir) if out_dir else Path(tmp)
        bench = {"record": bench_record, "fly": bench_fly}
        return [{**bench[name](rate, seconds, root, where / f"hostile-{name}.mcap", sysid, stray_first),
                 "sysid": sysid, "stray_first": stray_first} for name in scenarios]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--rate", type=float, default=1100.0, help="stray datagrams per second (plus the blasts)")
    p.add_argument("--seconds", type=float, default=6.0)
    p.add_argument("--root", type=Path, default=ROOT, help="checkout the companion runs from")
    p.add_argument("--scenario", choices=("record", "fly"), action="append")
    p.add_argument("--sysid", type=int, default=None, help="pass --sysid N to the companion (absent before the fixes)")
    p.add_argument("--vehicle-first", action="store_true", help="start the vehicle 0.5 s before the stray")
    a = p.parse_args()
    for r in run(tuple(a.scenario or ("record", "fly")), a.rate, a.seconds, a.root, sysid=a.sysid,
                 stray_first=not a.vehicle_first):
        pct = 100.0 * r["vehicle_logged"] / r["vehicle_sent"] if r["vehicle_sent"] else 0.0
        flags = ("" if r["sysid"] is None else f" --sysid {r['sysid']}") + ("" if r["stray_first"] else " (vehicle first)")
        print(f"{r['scenario']:>6}{flags}: vehicle logged {r['vehicle_logged']} / sent {r['vehicle_sent']} ({pct:.1f} %), "
              f"foreign logged {r['foreign_logged']}, datagrams to the stray {r['stray_replies']}, "
              f"stray sent {r['stray_datagrams']} ({r['stray_oversized']} of 65,000 B), exit {r['exit']}")
        for key in ("summary", "stop", "stderr"):
            for line in r.get(key, []):
                print(f"        {key}: {line}")


if __name__ == "__main__":
    main()
