"""Flight logs -> the position and attitude laws, model-free: the pipeline behind ``ddpi-mav train``.

:func:`train_laws` returns ``(ControlLaws, TrainReport)``. A loop the logs cannot support (no
torque data, no exploration, too short) is reported with an error naming the loop and what is
missing, its law is ``None``, and the other loop still trains; :func:`train_laws` raises only
when no requested loop could be trained. The live convergence table goes to ``out`` (a text
stream) if one is given; nothing else is printed.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any, TextIO

from ddpi_mav import __version__
from ddpi_mav.dataset.flight_data import flight_data
from ddpi_mav.errors import DdpiError
from ddpi_mav.flightlog import load_training_logs
from ddpi_mav.learn.laws import ControlLaw, ControlLaws
from ddpi_mav.quad.loop_settings import DEFAULTS, LoopSettings
from ddpi_mav.quad.loops import LOOPS
from ddpi_mav.training.attitude import fit_attitude
from ddpi_mav.training.position import fit_position
from ddpi_mav.training.reports import LoopReport, TrainReport, say_summary
from ddpi_mav.training.stub_comparison import compare_with_stub, stub_params


def train_laws(
    log_paths: Sequence[str], loops_wanted: Sequence[str] = LOOPS, settings: dict[str, LoopSettings] | None = None,
    compare_stub: Any = None, allow_truncated: bool = False, out: TextIO | None = None,
) -> tuple[ControlLaws, TrainReport]:
    """Train the wanted loops from the logs; ``compare_stub``: None, True (stub defaults), a TOML path or params.

    Raises DdpiError (LogFormatError, ...) for an unusable log and when no wanted loop trains.
    """
    t0 = time.monotonic()
    settings = {**DEFAULTS, **(settings or {})}
    say = (lambda text: print(text, file=out, flush=True)) if out is not None else (lambda text: None)
    data = [flight_data(log, allow_truncated=allow_truncated) for log in load_training_logs(log_paths, say)]
    report = TrainReport(logs=[d.describe() for d in data])
    for d in data:
        say(f"log {d.source}: {d.vehicle_type}, inner {d.inner or '?'}, {report.logs[data.index(d)]['tracked_s']:.1f} s "
            f"tracked in {len(d.segments)} segment(s), inputs from {d.thrust.source}")
    params = stub_params(compare_stub)
    for loop in loops_wanted:
        rep = LoopReport(loop)
        report.loops[loop] = rep
        try:
            fitter = fit_position if loop == "position" else fit_attitude
            rep.law = fitter(data, settings[loop], say)
        except DdpiError as error:
            rep.error = f"{loop} loop: {error}"
            say(f"{loop} loop: NOT TRAINED: {error}")
            continue
        say_summary(rep, say)
        if params is not None:
            rep.comparison = compare_with_stub(rep, params, settings[loop], say, data, compare_stub)
    report.wall_s = time.monotonic() - t0
    laws = ControlLaws(
        position=_law(report, "position"), attitude=_law(report, "attitude"),
        meta={"software_version": __version__, "created_unix_s": time.time(), "logs": report.logs,
              "errors": {k: r.error for k, r in report.loops.items() if r.error}, "train_wall_s": report.wall_s},
    )
    if laws.position is None and laws.attitude is None:
        raise DdpiError("; ".join(r.error or f"{r.loop} loop: not trained" for r in report.loops.values()))
    return laws, report


def _law(report: TrainReport, loop: str) -> ControlLaw | None:
    rep = report.loops.get(loop)
    return None if rep is None else rep.law
