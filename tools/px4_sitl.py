"""A real PX4 v1.14 SITL (SIH quadrotor, ``../shared/px4-sitl/run``) as a background process (tools, tests).

    with px4_process(SITL_DIR, instances=range(1, 7), workdir=tmp, speed=2.0) as px4:
        subprocess.run(["ddpi-mav", "collect", "--connect", px4.url, ...])

Each PX4 needs its own instance number (UDP 14580+N in, 14540+N out); an instance some other PX4 holds
makes PX4 exit at once ("PX4 server already running"), and the next number is tried. The PX4 is stopped by
its pid (SIGTERM, SIGKILL after a timeout). Readiness is read from PX4's own console log (``px4.log``):
"Ready for takeoff!" is the commander's preflight checks passing, the earliest an ARM is accepted.
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import signal
import subprocess
import time
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path

from ddpi_mav.errors import DdpiError

ROOT = Path(__file__).resolve().parents[1]
#: ``../shared/px4-sitl`` next to the checkout, or ``$DDPI_PX4_SITL`` (e.g. from a git worktree elsewhere)
SITL_DIR = Path(os.environ.get("DDPI_PX4_SITL") or ROOT.parent / "shared" / "px4-sitl")
#: console lines of PX4 v1.14: the instance is ours, the instance is taken, arming will be accepted
STARTED, IN_USE, ARMABLE = "px4 starting.", "PX4 server already running", "Ready for takeoff!"
#: collect / fly ``--link-loss-s`` (wall s) against a SITL PX4: lockstep PX4 on a loaded machine runs below real
#: time (0.4-0.8x measured on the shared 2-core machine) and its 1 Hz heartbeat then comes 2.3-2.8 s apart, so the
#: default 1.5 s stops the flight with LINK_LOST. Only the watchdog changes; the flight keeps its defaults.
LINK_LOSS_S = 5.0
RUN_BANNER = re.compile(r"pid=(\d+) workdir=(\S+)")


class InstanceInUse(DdpiError):
    """Another PX4 holds this instance number."""


@dataclass(frozen=True)
class Px4Sitl:
    """One running PX4: its pid, instance number and working directory (px4.log, log/*.ulg, parameters)."""

    pid: int
    instance: int
    workdir: Path
    started_monotonic_s: float

    @property
    def url(self) -> str:
        """The companion's ``--connect`` for this PX4's offboard link (PX4 sends to 14540 + N)."""
        return f"udpin://127.0.0.1:{14540 + self.instance}"

    def console(self) -> str:
        """PX4's console output so far."""
        try:
            return (self.workdir / "px4.log").read_text(errors="replace")
        except FileNotFoundError:
            return ""

    def alive(self) -> bool:
        try:
            os.kill(self.pid, 0)
        except ProcessLookupError:
            return False
        return True

    def wait_for(self, text: str, timeout_s: float = 60.0) -> float:
        """Wait until ``text`` is in PX4's console; wall seconds since the start. DdpiError if PX4 exits first
        or ``timeout_s`` passes."""
        deadline = time.monotonic() + timeout_s
        while text not in self.console():
            if not self.alive():
                raise DdpiError(f"PX4 exited before {text!r}; see {self.workdir / 'px4.log'}")
            if time.monotonic() > deadline:
                raise DdpiError(f"PX4 did not print {text!r} within {timeout_s:g} s; see {self.workdir / 'px4.log'}")
            time.sleep(0.05)
        return time.monotonic() - self.started_monotonic_s

    def stop(self, timeout_s: float = 10.0) -> None:
        """SIGTERM by pid, SIGKILL after ``timeout_s``; returns once the process is gone."""
        with contextlib.suppress(ProcessLookupError):
            os.kill(self.pid, signal.SIGTERM)
        deadline = time.monotonic() + timeout_s
        while self.alive() and time.monotonic() < deadline:
            time.sleep(0.05)
        if self.alive():
            with contextlib.suppress(ProcessLookupError):
                os.kill(self.pid, signal.SIGKILL)
            while self.alive():
                time.sleep(0.05)


def commands_broken(sitl_dir: Path) -> bool:
    """True when ``bin/px4-*`` (the module commands rcS runs, links to ``px4``) lost their links in a copy:
    plain files holding the text ``px4``, which PX4's start-up cannot execute ("px4-param: Permission denied")."""
    link = Path(sitl_dir) / "bin" / "px4-param"
    return link.is_file() and not link.is_symlink() and not os.access(link, os.X_OK)


def runnable(sitl_dir: str | Path, cache_dir: str | Path) -> Path:
    """``sitl_dir`` itself, or where its command links are broken, a copy in ``cache_dir`` with them restored."""
    sitl_dir = Path(sitl_dir)
    if not commands_broken(sitl_dir):
        return sitl_dir
    copy = Path(cache_dir) / "px4-sitl"
    if not (copy / "bin" / "px4").is_file():
        partial = Path(cache_dir) / f"px4-sitl.partial-{os.getpid()}"
        shutil.copytree(sitl_dir, partial, symlinks=True)
        for path in (partial / "bin").glob("px4-*"):
            path.chmod(0o755)
            if path.stat().st_size < 8 and path.read_text().strip() == "px4":
                path.unlink()
                path.symlink_to("px4")
        (partial / "bin").chmod(0o755)
        with contextlib.suppress(OSError):  # another process made it first
            partial.rename(copy)
        shutil.rmtree(partial, ignore_errors=True)
    return copy


def start(sitl_dir: str | Path, instance: int, workdir: str | Path, speed: float | None = None,
          params: Mapping[str, float | int] | None = None, timeout_s: float = 20.0) -> Px4Sitl:
    """``run -i instance -w workdir [-s speed] [-p NAME=VALUE]...``; returns once PX4 owns the instance
    (its start-up goes on). InstanceInUse if another PX4 has it, DdpiError if PX4 does not start."""
    cmd = [str(Path(sitl_dir) / "run"), "-i", str(instance), "-w", str(workdir)]
    cmd += ["-s", f"{speed:g}"] if speed is not None else []
    for name, value in (params or {}).items():
        cmd += ["-p", f"{name}={value}"]
    Path(workdir).mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=30)
    match = RUN_BANNER.search(done.stdout)
    if done.returncode != 0 or match is None:
        raise DdpiError(f"px4-sitl/run failed: {(done.stderr or done.stdout).strip()}")
    px4 = Px4Sitl(int(match.group(1)), instance, Path(match.group(2)), t0)
    deadline = time.monotonic() + timeout_s
    while STARTED not in (text := px4.console()):
        if IN_USE in text:
            raise InstanceInUse(f"PX4 instance {instance} is in use")
        if (not px4.alive() and IN_USE not in px4.console()) or time.monotonic() > deadline:
            px4.stop()
            raise DdpiError(f"PX4 did not start on instance {instance}; see {px4.workdir / 'px4.log'}")
        time.sleep(0.02)
    return px4


def start_free(sitl_dir: str | Path, instances: Iterable[int], workdir: str | Path, speed: float | None = None,
               params: Mapping[str, float | int] | None = None) -> Px4Sitl:
    """:func:`start` on the first of ``instances`` no other PX4 holds (``workdir``/``i<N>`` each try)."""
    tried = []
    for instance in instances:
        try:
            return start(sitl_dir, instance, Path(workdir) / f"i{instance}", speed, params)
        except InstanceInUse:
            tried.append(instance)
    raise DdpiError(f"every PX4 instance tried is in use: {tried}")


@contextlib.contextmanager
def px4_process(sitl_dir: str | Path, instances: Iterable[int], workdir: str | Path, speed: float | None = None,
                params: Mapping[str, float | int] | None = None) -> Iterator[Px4Sitl]:
    """A PX4 on the first free of ``instances``, stopped by its pid on exit (also on an error)."""
    px4 = start_free(sitl_dir, instances, workdir, speed, params)
    try:
        yield px4
    finally:
        px4.stop()
