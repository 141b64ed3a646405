"""Pieces of the demo: the embedded stub in both modes (real sockets, real heartbeats) and the progress bar."""

import asyncio
import io

import pytest

from ddpi_mav.demo import DemoPlan, StageProgress, embedded_stub
from ddpi_mav.errors import NoHeartbeatError
from ddpi_mav.link.vehicle import Vehicle


async def _heartbeat(url: str, timeout_s: float = 10.0) -> tuple[int, int]:
    async with await Vehicle.connect(url, heartbeat_timeout_s=timeout_s) as vehicle:
        return vehicle.sysid, vehicle.compid


@pytest.mark.parametrize("mode,speed", [("thread", None), ("process", None), ("thread", 5.0)])
def test_embedded_stub_answers_and_goes_away(mode, speed):
    with embedded_stub(speed, seed=0, mode=mode) as url:
        assert url.startswith("udpout://127.0.0.1:")
        assert asyncio.run(_heartbeat(url)) == (1, 1)
    with pytest.raises(NoHeartbeatError):  # the stub is gone: no heartbeat any more
        asyncio.run(_heartbeat(url, timeout_s=1.5))


class _Tty(io.StringIO):
    def isatty(self):
        return True


def test_progress_bar_log_and_terminal():
    log = io.StringIO()
    bar = StageProgress(log, total_stages=2)
    bar.stage("collect")
    for k in range(11):
        bar.update(k / 10, f"{k}")
    bar.done("ok")
    lines = log.getvalue().splitlines()
    assert lines[0] == "[1/2] collect" and lines[-1].strip() == "done: ok"
    assert [ln.split("]")[1].split("%")[0].strip() for ln in lines[1:-1]] == ["0", "30", "50", "80", "100"]
    tty = _Tty()
    bar = StageProgress(tty, total_stages=1, width=10)
    bar.stage("fly")
    bar.update(0.5, "half")
    assert "\r      [#####.....]  50%  half" in tty.getvalue()


def test_plan_quick_and_overrides(tmp_path):
    full, quick = DemoPlan.standard(tmp_path), DemoPlan.standard(tmp_path, quick=True, fly_s=None, seed=3)
    assert (full.collect_s, full.fly_s, full.inners, full.speed) == (60.0, 30.0, ("torque", "autopilot"), None)
    assert (quick.collect_s, quick.fly_s, quick.inners, quick.seed) == (30.0, 15.0, ("torque",), 3)
