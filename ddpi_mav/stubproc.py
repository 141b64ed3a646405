"""``python -m sitl_stub`` as a child process on an ephemeral loopback port (the demo, tools, tests)."""

from __future__ import annotations

import contextlib
import re
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

from ddpi_mav.errors import FlightError

#: the stub's first stdout line names the port it bound (``sitl-stub: listening on udp HOST:PORT, ...``)
BANNER = re.compile(r"listening on udp [\d.]+:(\d+)")


@contextlib.contextmanager
def stub_process(speed: float | None = None, seed: int | None = None, config: str | Path | None = None,
                 cwd: str | Path | None = None) -> Iterator[str]:
    """Start the stub bound to ``127.0.0.1:0``; yields the client URL (``udpout://127.0.0.1:PORT``).

    ``speed`` None: lockstep (simulated time advances 10 ms per set-point), else the time factor.
    ``seed`` and ``config`` (a stub TOML file) are passed on when given. FlightError if the banner
    does not name a port; the process is terminated (killed after 5 s) on exit.
    """
    cmd = [sys.executable, "-m", "sitl_stub", "--bind", "127.0.0.1:0"]
    cmd += ["--lockstep"] if speed is None else ["--speed", str(speed)]
    cmd += ["--seed", str(seed)] if seed is not None else []
    cmd += ["--config", str(config)] if config is not None else []
    proc = subprocess.Popen(cmd, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        banner = proc.stdout.readline()
        match = BANNER.search(banner)
        if match is None:
            raise FlightError(f"the stub did not start: {banner.strip() or proc.stderr.read().strip()}")
        yield f"udpout://127.0.0.1:{match.group(1)}"
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
