"""``ddpi-mav demo``: embedded stub -> collect -> train -> fly learned and PD -> report, with a summary.

Every stage calls the package's public entry points (the same code as the CLI commands):
``sitl_stub.server.StubServer`` (or ``python -m sitl_stub`` as a child process), the offboard
flight ``ddpi_mav.offboard.flight.fly_vehicle`` for collecting and flying, the trainer behind
``ddpi-mav train`` and :func:`ddpi_mav.report.report.write_report`. Each flight gets a fresh stub
(same seed), so the learned and the PD flights start from the same state.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, TextIO

from ddpi_mav.errors import DdpiError, FlightError
from ddpi_mav.report.summary import DemoSummary, FlightPair, LoopResult, format_summary
from ddpi_mav.stubproc import stub_process

STUB_MODES = ("thread", "process")


@dataclass(frozen=True)
class DemoPlan:
    """What the demo flies; times are vehicle seconds, ``speed`` the stub's time factor."""

    out_dir: Path = Path("out")
    collect_s: float = 60.0
    fly_s: float = 30.0
    inners: tuple[str, ...] = ("torque", "autopilot")
    speed: float | None = None  # None: lockstep
    rate_hz: float = 100.0
    seed: int = 0
    settle_s: float = 5.0
    stub: str = "thread"

    @classmethod
    def standard(cls, out_dir: str | Path = "out", quick: bool = False, **overrides: Any) -> DemoPlan:
        """The default demo (issue 6's 60 s collect, 30 s flights, both inner modes) or ``quick`` (for CI)."""
        plan = cls(out_dir=Path(out_dir))
        if quick:
            plan = replace(plan, collect_s=30.0, fly_s=15.0, inners=("torque",))
        return replace(plan, **{k: v for k, v in overrides.items() if v is not None})


class StageProgress:
    """Stage headers and a progress bar on a stream (redrawn in place on a terminal)."""

    def __init__(self, stream: TextIO = sys.stderr, total_stages: int = 1, width: int = 28) -> None:
        self.stream, self.total, self.width = stream, total_stages, width
        self.index = 0
        self.tty = bool(getattr(stream, "isatty", lambda: False)())
        self._last_quarter = -1

    def stage(self, text: str) -> None:
        self.index += 1
        self._last_quarter = -1
        print(f"[{self.index}/{self.total}] {text}", file=self.stream, flush=True)

    def update(self, fraction: float, text: str = "") -> None:
        fraction = min(max(fraction, 0.0), 1.0)
        filled = int(round(fraction * self.width))
        line = f"      [{'#' * filled}{'.' * (self.width - filled)}] {fraction * 100:3.0f}%  {text}"
        if self.tty:
            print("\r" + line.ljust(100), end="", file=self.stream, flush=True)
        elif int(fraction * 4) > self._last_quarter:  # a log file gets a line per quarter
            self._last_quarter = int(fraction * 4)
            print(line, file=self.stream, flush=True)

    def done(self, text: str) -> None:
        if self.tty:
            print("\r" + " " * 100 + "\r", end="", file=self.stream)
        print(f"      done: {text}", file=self.stream, flush=True)


# -- the stub ---------------------------------------------------------------------------------------
@contextlib.contextmanager
def embedded_stub(speed: float | None, seed: int, mode: str = "thread") -> Iterator[str]:
    """A fresh stub on an ephemeral loopback port; yields the client URL (``udpout://127.0.0.1:PORT``).

    ``speed`` None: lockstep (simulated time advances 10 ms per set-point), else the time factor.
    """
    if mode == "thread":
        from sitl_stub.server import StubConfig, StubServer

        timing = {"lockstep": True} if speed is None else {"speed": speed}
        with StubServer(StubConfig(bind=("127.0.0.1", 0), gcs=None, seed=seed, **timing)) as stub:
            stub.start()
            yield f"udpout://127.0.0.1:{stub.address[1]}"
        return
    with stub_process(speed, seed) as url:
        yield url


# -- one flight -------------------------------------------------------------------------------------
def fly_once(plan: DemoPlan, log_path: Path, inner: str, duration_s: float, policy_for: Callable[[float], Any],
             exploration: Any = None, progress: Callable[[Any], None] | None = None,
             metadata: dict | None = None) -> Any:
    """Start a fresh stub, fly ``policy_for(hover_thrust)`` along the spiral, log; the FlightResult."""
    from ddpi_mav.offboard.plan import StreamConfig

    config = StreamConfig(rate_hz=plan.rate_hz, inner=inner, progress_period_wall_s=0.25)
    with embedded_stub(plan.speed, plan.seed, plan.stub) as url:
        result = asyncio.run(_fly(url, policy_for, duration_s, log_path, config, exploration, progress, metadata))
    if result.stop_reason.name != "DURATION_ELAPSED":
        raise FlightError(f"{log_path.name}: the flight stopped early: {result.stop_reason.name}: {result.detail}")
    return result


async def _fly(url, policy_for, duration_s, log_path, config, exploration, progress, metadata):
    from ddpi_mav.link.vehicle import Vehicle
    from ddpi_mav.offboard.flight import fly_vehicle
    from ddpi_mav.offboard.params import read_param
    from ddpi_mav.quad.reference import ReferenceSpec, make_reference

    vehicle = await Vehicle.connect(url, heartbeat_timeout_s=10.0, link_loss_s=config.watchdog.link_loss_s)
    async with vehicle:
        hover = await read_param(vehicle, "MPC_THR_HOVER")
        reference = make_reference(ReferenceSpec(name="spiral", origin_ned_m=(0.0, 0.0, -2.5)))
        return await fly_vehicle(vehicle, policy_for(hover or 0.5), reference, duration_s, str(log_path),
                                 config=config, exploration=exploration, progress=progress,
                                 metadata=metadata, url=url)


def _flight_progress(bar: StageProgress, duration_s: float) -> Callable[[Any], None]:
    def show(p: Any) -> None:
        err = f"  error {p.error_m * 1e3:7.3f} mm" if p.error_m == p.error_m else ""
        rate = f"  {p.rate_hz:5.1f} Hz" if p.rate_hz == p.rate_hz else ""
        bar.update(p.elapsed_s / duration_s if p.phase == "track" else 0.0,
                   f"{p.phase:<9} {p.elapsed_s:5.1f}/{duration_s:g} s{err}{rate}")
    return show


# -- the stages -------------------------------------------------------------------------------------


def pd_policy(hover_thrust: float) -> Any:
    """The PD behaviour policy of ``collect`` and the baseline of ``fly --policy pd`` (their default gains)."""
    from ddpi_mav.quad.behaviour import AttitudePD, BehaviourPolicy, PositionPD

    return BehaviourPolicy(PositionPD(), AttitudePD(), hover_thrust)


def collect(plan: DemoPlan, bar: StageProgress) -> Path:
    """Stage 1: PD + exploration on the spiral, inner torque (data for both loops)."""
    from ddpi_mav.commands import collect as collect_cmd
    from ddpi_mav.quad.behaviour import make_exploration

    path = plan.out_dir / "collect.mcap"
    bar.stage(f"collect: PD + exploration on the spiral, {plan.collect_s:g} s, inner torque, {_timing(plan)}")
    exploration = make_exploration(collect_cmd.EXPLORE_POS_AMP_M_S2, collect_cmd.EXPLORE_ATT_AMP, collect_cmd.EXPLORE_COUNT,
                                   collect_cmd.EXPLORE_BAND_RAD_S, plan.seed)
    res = fly_once(plan, path, "torque", plan.collect_s, pd_policy, exploration,
                   _flight_progress(bar, plan.collect_s), {"command": "collect"})
    bar.done(f"{path} (RMS position error {res.rms_error_m() * 1e3:.2f} mm with exploration)")
    return path


def train(plan: DemoPlan, collect_log: Path, bar: StageProgress) -> tuple[list[LoopResult], Any, Path]:
    """Stage 2: both loops from the collect log (``ddpi-mav train``'s defaults), compared with the stub's model."""
    from ddpi_mav.training.pipeline import train_laws

    path = plan.out_dir / "laws.json"
    bar.stage(f"train: position and attitude loops from {collect_log.name} (policy iteration, no model)")
    laws, report = train_laws([str(collect_log)], compare_stub=True, out=_Indented(bar.stream))
    laws.save(path)
    loops = [LoopResult(r.loop, r.iterations, r.converged,
                        None if r.comparison is None else float(r.comparison["relative_error"]), r.error)
             for r in report.loops.values()]
    bar.done(f"{path} (" + ", ".join(f"{lr.loop} {lr.iterations} iterations" if lr.error is None else
                                      f"{lr.loop} not trained" for lr in loops) + ")")
    return loops, laws, path


def fly_pair(plan: DemoPlan, inner: str, laws: Any, laws_path: Path, bar: StageProgress) -> tuple[Path, Path]:
    """Stages 3-4 (per inner mode): the learned laws and the PD baseline on the same spiral, no exploration."""
    from ddpi_mav.quad.behaviour import LearnedPolicy

    paths = []
    for who in ("learned", "pd"):
        path = plan.out_dir / f"fly_{who}_{inner}.mcap"
        bar.stage(f"fly {'the learned laws' if who == 'learned' else 'the PD baseline'}: spiral, {plan.fly_s:g} s, "
                  f"inner {inner}")
        policy_for = pd_policy if who == "pd" else (lambda hover: LearnedPolicy(laws, fallback=pd_policy(hover)))
        res = fly_once(plan, path, inner, plan.fly_s, policy_for, None, _flight_progress(bar, plan.fly_s),
                       {"command": "fly", "laws": str(laws_path) if who == "learned" else ""})
        bar.done(f"{path} (RMS position error over the whole flight {res.rms_error_m() * 1e3:.3g} mm)")
        paths.append(path)
    return paths[0], paths[1]


def report(plan: DemoPlan, flights: dict[str, tuple[Path, Path]], laws_path: Path, bar: StageProgress,
           files: dict[str, str]) -> list[FlightPair]:
    """Last stage: the report of the first inner mode in OUT, the others in OUT/<inner>/."""
    from ddpi_mav.report.report import write_report

    bar.stage("report: figures, report.md, metrics.json")
    pairs = []
    for k, (inner, (learned, pd)) in enumerate(flights.items()):
        folder = plan.out_dir if k == 0 else plan.out_dir / inner
        result = write_report(learned, folder, baseline=pd, laws=laws_path, settle_s=plan.settle_s,
                              labels=(f"learned ({inner})", f"PD ({inner})"))
        files[f"report {inner}"] = str(result.report_md)
        a, b = result.metrics["flight"], result.metrics["baseline"]
        pa, pb = a["position_m"] or {}, b["position_m"] or {}
        pairs.append(FlightPair(inner, _num(pa.get("rms_norm")), _num(pa.get("max_norm")), _num(pb.get("rms_norm")),
                                _num(pb.get("max_norm")), a.get("stop_reason"), b.get("stop_reason")))
        bar.done(f"{result.report_md} ({len(result.figures)} figures)")
    return pairs


def run_demo(plan: DemoPlan, stream: TextIO = sys.stderr) -> DemoSummary:
    """Every stage in order; the summary (also written to ``OUT/summary.json``)."""
    try:
        plan.out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise DdpiError(f"cannot create the output folder {str(plan.out_dir)!r}: {error.strerror or error}") from None
    bar = StageProgress(stream, total_stages=3 + 2 * len(plan.inners))
    walls: dict[str, float] = {}
    clock = time.monotonic()

    def lap(name: str) -> None:
        nonlocal clock
        now = time.monotonic()
        walls[name], clock = now - clock, now

    collect_log = collect(plan, bar)
    lap("collect")
    loops, laws, laws_path = train(plan, collect_log, bar)
    lap("train")
    files = {"collect log": str(collect_log), "laws": str(laws_path)}
    flights = {}
    for inner in plan.inners:
        flights[inner] = fly_pair(plan, inner, laws, laws_path, bar)
        files[f"learned {inner}"], files[f"PD {inner}"] = (str(p) for p in flights[inner])
        lap(f"fly {inner}")
    pairs = report(plan, flights, laws_path, bar, files)
    lap("report")
    files["summary"] = str(plan.out_dir / "summary.json")
    summary = DemoSummary(tuple(loops), tuple(pairs), files, walls, plan.settle_s,
                          {"collect_s": plan.collect_s, "fly_s": plan.fly_s, "timing": _timing(plan),
                           "rate_hz": plan.rate_hz, "stub": plan.stub, "seed": plan.seed})
    Path(files["summary"]).write_text(json.dumps(summary.to_dict(), indent=1) + "\n", encoding="utf-8")
    return summary


class _Indented:
    """A text stream that indents every line written to it (the trainer's table under the stage header)."""

    def __init__(self, stream: TextIO) -> None:
        self.stream = stream

    def write(self, text: str) -> int:
        self.stream.write("".join(f"      {line}" if line.strip() else line for line in text.splitlines(True)))
        return len(text)

    def flush(self) -> None:
        self.stream.flush()


def _timing(plan: DemoPlan) -> str:
    return "lockstep stub" if plan.speed is None else f"stub x{plan.speed:g}"


def _num(value: Any) -> float:
    return float(value) if isinstance(value, (int, float)) else float("nan")


def print_summary(summary: DemoSummary, stream: TextIO = sys.stdout) -> None:
    """The summary table on ``stream``."""
    print(format_summary(summary), file=stream, end="", flush=True)
