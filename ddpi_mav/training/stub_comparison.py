"""``ddpi-mav train --compare-stub``: the learned gains against the model-based yardstick of the stub's truth.

The only door from training to :mod:`ddpi_mav.yardstick` (imported when a comparison is asked for, never
otherwise): the realised formulation is compared with the discounted-ARE law of the loop's model
(:func:`ddpi_mav.yardstick.realised_loops.compare`), the commanded one with the augmented plant's optimum
(:func:`ddpi_mav.yardstick.commanded_loop.compare_commanded`).
"""

from __future__ import annotations

import dataclasses
from typing import Any

from ddpi_mav.errors import DdpiError
from ddpi_mav.quad.loop_settings import LoopSettings
from ddpi_mav.training.reports import LoopReport


def stub_params(compare_stub: Any) -> Any:
    """The stub's vehicle parameters to compare with (None: no comparison asked for)."""
    if compare_stub is None or compare_stub is False:
        return None
    from ddpi_mav.yardstick.stub_params import load_stub_params

    if compare_stub is True or isinstance(compare_stub, str):
        return load_stub_params(None if compare_stub is True else compare_stub)
    return compare_stub


def compare_with_stub(rep: LoopReport, params: Any, settings: LoopSettings, say, data: list | None = None,
                      source: Any = None) -> dict:
    """Learned vs model-based gains of a trained loop, printed; the result also goes into the law's diagnostics."""
    from ddpi_mav.yardstick.realised_loops import compare

    if rep.law.formulation != "realised":
        return _compare_commanded(rep, source if source is True or isinstance(source, str) else params, settings, say,
                                  data or [])
    if rep.loop == "position" and getattr(params, "profile", None) == "px4":
        say("position loop: realised formulation (the input is the realised acceleration, the plant a double integrator "
            "with drag): compared with that model; the lagged-plant yardstick is for the commanded formulation")
    result = compare(rep.loop, rep.law.feedback_gain(), params, settings)
    say(f"{rep.loop} loop: learned vs model-based (discounted ARE of the stub's true parameters) feedback gains, "
        f"relative error {result['relative_error']:.2e}; lambda {settings.discount:g} vs the stability bound "
        f"{result['lambda_bound']:.3g} (seed appendix 3)")
    for name, a, b in zip(rep.law.input_names, result["K_learned"], result["K_model"]):
        say(f"    {name:>13} learned " + " ".join(f"{v:9.4f}" for v in a))
        say(f"    {'':>13} model   " + " ".join(f"{v:9.4f}" for v in b))
    rep.law = dataclasses.replace(rep.law, diagnostics={**rep.law.diagnostics, "model_comparison": result})
    return result


def _compare_commanded(rep: LoopReport, stub: Any, settings: LoopSettings, say, data: list) -> dict:
    """The commanded formulation's yardstick (:mod:`ddpi_mav.yardstick.commanded_loop`; ``stub``: True, a stub TOML path or
    vehicle parameters); a one-line note where there is none."""
    from ddpi_mav.yardstick.commanded_loop import compare_commanded
    from ddpi_mav.yardstick.stub_params import load_stub_model

    try:
        result, lines = compare_commanded(rep.law, load_stub_model(stub), settings, data)
    except DdpiError as error:
        note = f"no model-based yardstick: {error}"
        say(f"{rep.loop} loop: {note}")
        return {"note": note}
    for line in lines:
        say(line)
    rep.law = dataclasses.replace(rep.law, diagnostics={**rep.law.diagnostics, "model_comparison": result})
    return result
