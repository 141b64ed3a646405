"""What training reports: per-loop results (:class:`LoopReport`, :class:`TrainReport`) and the lines it prints.

Nothing here prints by itself: the lines go to ``say`` (the live text stream of ``ddpi-mav train``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from ddpi_mav.learn.laws import ControlLaw
from ddpi_mav.quad.realised_input import ThrustGain


@dataclass
class LoopReport:
    """How one loop trained: its law or the error that stopped it, and the diagnostics."""

    loop: str
    law: ControlLaw | None = None
    error: str | None = None
    comparison: dict | None = None

    @property
    def iterations(self) -> int:
        return 0 if self.law is None else self.law.iterations

    @property
    def converged(self) -> bool:
        return self.law is not None and self.law.converged


@dataclass
class TrainReport:
    """Per-loop reports (in the order trained) and the logs used."""

    loops: dict[str, LoopReport] = field(default_factory=dict)
    logs: list[dict] = field(default_factory=list)
    wall_s: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        return {"logs": self.logs, "wall_s": self.wall_s, "loops": {
            k: {"error": r.error, "iterations": r.iterations, "converged": r.converged, "comparison": r.comparison,
                "diagnostics": None if r.law is None else r.law.diagnostics} for k, r in self.loops.items()}}


def say_thrust_gain(gain: ThrustGain, say) -> None:
    """The position loop's thrust gain, drag, offsets and fit residual, one line."""
    say(f"position loop: thrust gain {gain.accel_per_thrust_m_s2:.5f} m/s^2 per unit thrust (hover thrust "
        f"{gain.hover_thrust:.5f}), linear drag {gain.drag_1_s[0]:.3f} / {gain.drag_1_s[1]:.3f} 1/s (horizontal / "
        f"vertical), offset {', '.join(f'{c:+.3f}' for c in gain.offset_m_s2)} m/s^2 NED; residual "
        f"{gain.residual_rms_m_s2:.2e} m/s^2 RMS over {gain.intervals} windows")


def say_summary(rep: LoopReport, say) -> None:
    """Convergence, rank and the feedback gain K of a trained loop."""
    law, diag = rep.law, rep.law.diagnostics
    state = "converged" if law.converged else "NOT converged"
    say(f"{rep.loop} loop: {state} in {law.iterations} iterations; rank {diag.get('rank')} of {diag.get('unknowns')} "
        f"unknowns, condition {_num(diag.get('condition'))}, {diag.get('windows')} windows"
        + (f", undetermined: {', '.join(diag['undetermined_terms'][:6])}" if diag.get("undetermined_terms") else ""))
    K = law.feedback_gain()
    say(f"{rep.loop} loop: feedback gain K (u = -K e; rows {', '.join(law.input_names)}):")
    for name, row in zip(law.input_names, K):
        say(f"    {name:>13} " + " ".join(f"{v:9.4f}" for v in row))


def _num(x: Any) -> str:
    return "n/a" if x is None else f"{x:.2e}"
