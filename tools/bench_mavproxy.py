"""MAVProxy against sitl_stub: how long ``param fetch`` takes on connect, and whether long status texts
arrive whole (issue 13 points 16, 17).

Starts the stub (``python -m sitl_stub``, real time) and MAVProxy (``mavproxy.py --non-interactive``, which
fetches all parameters on connect, trying MAVLink FTP ``@PARAM/param.pck`` first) on loopback. Once the
parameters are in, a second raw client asks the stub for OFFBOARD without a set-point, so the stub sends
its refusal, a 69-character STATUSTEXT, to every peer, MAVProxy included. Prints the seconds from
"Detected vehicle" to "Received N parameters", whether MAVProxy's FTP request timed out, and the status
text lines MAVProxy printed.

MAVProxy is not a project dependency: ``pip install mavproxy`` into the venv first.

    python tools/bench_mavproxy.py [--stub-src DIR]   # DIR: a checkout whose sitl_stub to run (before/after)
"""

from __future__ import annotations

import argparse
import os
import queue
import shutil
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink2

ROOT = Path(__file__).resolve().parents[1]
LONG_TEXT = "Switching to Offboard is currently not available: no offboard signal"


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _lines(proc: subprocess.Popen, out: queue.Queue) -> None:
    for line in proc.stdout:  # type: ignore[union-attr]
        out.put((time.monotonic(), line.rstrip()))


def _wait_line(lines: queue.Queue, seen: list, pred, timeout_s: float):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            t, line = lines.get(timeout=0.1)
        except queue.Empty:
            continue
        seen.append((t, line))
        if pred(line):
            return t, line
    return None, None


def _ask_offboard(stub_port: int) -> None:
    """A raw client asks for OFFBOARD (refused: no set-point), so the stub sends its long reason to all peers."""
    mav = mavlink2.MAVLink(None, srcSystem=246, srcComponent=190)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.sendto(mav.heartbeat_encode(6, 8, 0, 0, 0).pack(mav), ("127.0.0.1", stub_port))
        s.sendto(mav.command_long_encode(1, 1, 176, 0, 1, 6, 0, 0, 0, 0, 0).pack(mav), ("127.0.0.1", stub_port))


def _start_stub(src: Path, gcs_port: int) -> tuple[subprocess.Popen, int]:
    stub = subprocess.Popen([sys.executable, "-m", "sitl_stub", "--bind", "127.0.0.1:0", "--gcs",
                             f"127.0.0.1:{gcs_port}"], cwd=src, stdout=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONPATH": str(src)})
    banner = stub.stdout.readline()  # type: ignore[union-attr]
    return stub, int(banner.split("listening on udp 127.0.0.1:")[1].split(",")[0])


def run(src: Path, timeout_s: float) -> None:
    mavproxy = shutil.which("mavproxy.py", path=str(Path(sys.executable).parent)) or shutil.which("mavproxy.py")
    if mavproxy is None:
        raise SystemExit("mavproxy.py not found: pip install mavproxy into this venv")
    port = _free_port()
    stub, stub_port = _start_stub(src, port)
    state = tempfile.mkdtemp(prefix="bench_mavproxy_")
    mp = subprocess.Popen([sys.executable, mavproxy, f"--master=udpin:127.0.0.1:{port}", "--non-interactive",
                           f"--state-basedir={state}"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                          cwd=state)
    lines: queue.Queue = queue.Queue()
    threading.Thread(target=_lines, args=(mp, lines), daemon=True).start()
    seen: list = []
    try:
        t_detect, _ = _wait_line(lines, seen, lambda s: "Detected vehicle" in s, 15.0)
        t_params, got = _wait_line(lines, seen, lambda s: s.startswith("Received") and "parameters" in s, timeout_s)
        _ask_offboard(stub_port)
        _wait_line(lines, seen, lambda s: "no offboard signal" in s, 3.0)
    finally:
        mp.terminate()
        stub.terminate()
        mp.wait(10)
        stub.wait(10)
        shutil.rmtree(state, ignore_errors=True)
    print(f"stub source: {src}")
    if t_detect is None or t_params is None:
        print(f"param fetch: not completed within {timeout_s} s")
    else:
        print(f"param fetch: {t_params - t_detect:.2f} s from 'Detected vehicle' to '{got}'")
    print(f"FTP request timed out: {any('FTP: request timed out' in s for _, s in seen)}")
    texts = [s for _, s in seen if "Offboard" in s]
    print(f"status text lines: {texts}")
    print(f"long status text arrived whole: {any(LONG_TEXT in s for s in texts)}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--stub-src", type=Path, default=ROOT, help="directory holding the sitl_stub package to run")
    p.add_argument("--timeout-s", type=float, default=30.0)
    a = p.parse_args()
    run(a.stub_src.resolve(), a.timeout_s)


if __name__ == "__main__":
    main()
