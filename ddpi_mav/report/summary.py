"""The demo's summary (pure): what was learned and flown, checked against the trainer issue's bars.

Bars (issue 6, "Quadrotor trainer", acceptance): the position loop converges in <= 6 policy
iterations and the attitude loop in <= 10; learned position feedback gains within 1e-2 relative
of the model-based (discounted-ARE) ones; flying the learned laws with ``--inner torque`` (both
loops learned): RMS position error after 5 s <= 5 cm and >= 3x lower than the PD baseline; with
``--inner autopilot`` (position law only): <= 2 cm and >= 5x lower than the PD.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

from ddpi_mav.report.metrics import finite_json

#: loop -> most policy iterations allowed
ITERATION_BARS = {"position": 6, "attitude": 10}
GAIN_ERROR_BAR = 1e-2
#: inner mode -> (max RMS position error after 5 s [m], min PD / learned ratio)
TRACKING_BARS = {"torque": (0.05, 3.0), "autopilot": (0.02, 5.0)}


@dataclass(frozen=True)
class LoopResult:
    """Training outcome of one loop (``iterations`` 0 and ``error`` set when it did not train)."""

    loop: str
    iterations: int
    converged: bool
    gain_error: float | None = None  # max relative error of the learned vs model-based feedback gain
    error: str | None = None


@dataclass(frozen=True)
class FlightPair:
    """Learned and PD flights on the same trajectory and inner mode: errors after the settle time (m)."""

    inner: str
    learned_rms_m: float
    learned_max_m: float
    pd_rms_m: float
    pd_max_m: float
    learned_stop: str | None = None
    pd_stop: str | None = None

    @property
    def ratio(self) -> float:
        """PD RMS / learned RMS (> 1: the learned law tracks better)."""
        ok = self.learned_rms_m > 0 and math.isfinite(self.learned_rms_m) and math.isfinite(self.pd_rms_m)
        return self.pd_rms_m / self.learned_rms_m if ok else math.nan


@dataclass(frozen=True)
class Check:
    """One bar: what is measured, its value, the bar as text, and whether it holds."""

    name: str
    value: str
    bar: str
    ok: bool


@dataclass(frozen=True)
class DemoSummary:
    """Everything the demo prints at the end."""

    loops: tuple[LoopResult, ...]
    flights: tuple[FlightPair, ...]
    files: dict[str, str]
    stage_wall_s: dict[str, float] = field(default_factory=dict)
    settle_s: float = 5.0
    settings: dict[str, Any] = field(default_factory=dict)

    def checks(self) -> list[Check]:
        """Every bar of the trainer issue this run can be judged on."""
        out = []
        for lr in self.loops:
            bar = ITERATION_BARS.get(lr.loop)
            if bar is not None:
                ok = lr.error is None and lr.converged and 0 < lr.iterations <= bar
                value = f"{lr.iterations}" + ("" if lr.converged else " (not converged)") if lr.error is None else "not trained"
                out.append(Check(f"{lr.loop} loop iterations", value, f"converged in <= {bar}", ok))
            if lr.loop == "position" and lr.gain_error is not None:
                out.append(Check("position gain error vs model-based", f"{lr.gain_error:.1e}",
                                 f"<= {GAIN_ERROR_BAR:.0e}", lr.gain_error <= GAIN_ERROR_BAR))
        for fp in self.flights:
            rms_bar, ratio_bar = TRACKING_BARS.get(fp.inner, (math.nan, math.nan))
            out.append(Check(f"learned RMS after {self.settle_s:g} s ({fp.inner})", _mm(fp.learned_rms_m),
                             f"<= {rms_bar * 1e3:g} mm", fp.learned_rms_m <= rms_bar))
            out.append(Check(f"PD / learned RMS ({fp.inner})", f"{fp.ratio:.1f}x", f">= {ratio_bar:g}x",
                             fp.ratio >= ratio_bar))
        return out

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["flights"] = [{**asdict(f), "ratio": f.ratio} for f in self.flights]
        d["checks"] = [asdict(c) for c in self.checks()]
        return finite_json(d)


def format_summary(s: DemoSummary) -> str:
    """The summary table printed at the end of the demo (plain text, fixed width)."""
    lines = ["", "== ddpi-mav demo: summary ==", "", "training (policy iteration on the collected log):"]
    lines.append(f"  {'loop':<10}{'iterations':>11}{'converged':>11}{'gain error vs model':>22}")
    for lr in s.loops:
        if lr.error is not None:
            lines.append(f"  {lr.loop:<10}{'-':>11}{'-':>11}{'':>22}  not trained: {lr.error}")
            continue
        gain = f"{lr.gain_error:.2e}" if lr.gain_error is not None else "n/a"
        lines.append(f"  {lr.loop:<10}{lr.iterations:>11}{'yes' if lr.converged else 'no':>11}{gain:>22}")
    lines += ["", f"tracking after {s.settle_s:g} s (spiral, vehicle clock), position error norm:"]
    lines.append(f"  {'inner':<10}{'learned RMS':>13}{'PD RMS':>10}{'learned max':>13}{'PD max':>10}{'PD/learned':>12}")
    for fp in s.flights:
        lines.append(f"  {fp.inner:<10}{_mm(fp.learned_rms_m):>13}{_mm(fp.pd_rms_m):>10}{_mm(fp.learned_max_m):>13}"
                     f"{_mm(fp.pd_max_m):>10}{fp.ratio:>11.1f}x")
    checks = s.checks()
    if checks:
        lines += ["", "against the trainer issue's bars:"]
        width = max(len(c.name) for c in checks)
        lines += [f"  {'ok  ' if c.ok else 'MISS'} {c.name:<{width}}  {c.value:>12}   (bar {c.bar})" for c in checks]
    if s.stage_wall_s:
        total = sum(s.stage_wall_s.values())
        stages = ", ".join(f"{k} {v:.1f}" for k, v in s.stage_wall_s.items())
        lines += ["", f"wall time: {total:.1f} s ({stages})"]
    width = max((len(k) for k in s.files), default=0) + 2
    lines += ["", "files:"] + [f"  {k:<{width}}{v}" for k, v in s.files.items()]
    return "\n".join(lines) + "\n"


def _mm(value_m: float) -> str:
    return f"{value_m * 1e3:.3g} mm" if math.isfinite(value_m) else "n/a"
