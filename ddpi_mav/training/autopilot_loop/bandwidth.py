"""The position loop's bandwidth chosen from the identified inner loop (docs/autopilot_loop.md section 13).

The cost ``Q_e = 100, R = 1`` puts the outer loop's fast pole near 10 rad/s whatever the attitude loop is. On the
autopilot path ``train`` learns the law with that cost, then measures its margins on the inner loop identified from
the data (:mod:`~ddpi_mav.training.autopilot_loop.margins`); while a margin is short (or the law is unstable there)
it learns again from the same data with the horizontal input weight ``R`` raised
(:data:`~ddpi_mav.training.autopilot_loop.margins.R_FACTORS`: a lower bandwidth), and refuses the law, naming the
margin, when even the last factor misses it.
"""

from __future__ import annotations

from dataclasses import asdict, replace
from typing import Callable

from ddpi_mav.errors import DdpiError
from ddpi_mav.learn.laws import ControlLaw
from ddpi_mav.quad.loop_settings import LoopSettings
from ddpi_mav.training.autopilot_loop import margins
from ddpi_mav.training.autopilot_loop.inner_model import InnerModel

AXES = ("north", "east")


def with_raised_r(settings: LoopSettings, factor: float) -> LoopSettings:
    """``settings`` with the north and east input weights multiplied by ``factor`` (down unchanged)."""
    r = tuple(float(x) for x in settings.R)
    return replace(settings, R=(r[0] * factor, r[1] * factor) + r[2:])


def _per_axis(texts: list[str | None]) -> str | None:
    """``"north X; east Y"``, ``"north and east X"`` when alike (one law on one shared model), None when both None."""
    if len(texts) == 2 and texts[0] == texts[1]:
        return None if texts[0] is None else f"north and east {texts[0]}"
    return "; ".join(f"{axis} {text}" for axis, text in zip(AXES, texts) if text) or None


def fit_with_margins(fit: Callable[[LoopSettings], ControlLaw], check: Callable[[ControlLaw], dict],
                     settings: LoopSettings, models: list[InnerModel], h_s: float, drag_1_s: float, say,
                     need: margins.Requirement = margins.Requirement()) -> tuple[ControlLaw, dict, dict]:
    """``(law, radii, diagnostics)``: the law ``fit(settings)`` learns, learned again with ``R`` raised while its margins
    on ``models`` miss ``need`` (an unstable law misses them all), then ``check`` (the stability check's radii);
    DdpiError naming the margin when the last factor misses it (the inner loop, not the data, is the limit)."""
    short, tried = None, None
    for factor in margins.R_FACTORS:
        try:
            law = fit(with_raised_r(settings, factor) if factor != 1.0 else settings)
        except DdpiError as error:
            if tried is None:
                raise
            raise DdpiError(f"no law keeps the margins on the inner loop identified from the data: with "
                            f"R x{tried:g} {short}; with R x{factor:g} not learned ({error})") from None
        found = margins.law_margins(law.linear_gains(), models, h_s, drag_1_s)
        short = _per_axis([m.shortfall(need) for m in found])
        say("position loop: margins on the identified inner loop" + ("" if factor == 1.0 else f" (R x{factor:g})")
            + f": {_per_axis([m.summary() for m in found])}")
        if short is None:
            radii = check(law)  # the radius line; a law that keeps the margins is stable (radius < 1 is one of them)
            if factor != 1.0:
                say(f"position loop: learned with R x{factor:g} on north and east (a lower bandwidth than the cost's "
                    f"own, ~10 rad/s by default): the inner loop identified from the data does not carry the cost's law")
            return law, radii, {"requirement": asdict(need), "r_factor": factor,
                                "axes": {axis: m.describe() for axis, m in zip(AXES, found)}}
        tried, more = factor, factor != margins.R_FACTORS[-1]
        say(f"position loop: {short}" + ("; learning again with a lower bandwidth" if more else ""))
    raise DdpiError(
        f"no law keeps the margins on the inner loop identified from the data, even with R "
        f"x{margins.R_FACTORS[-1]:g}: {short}")
