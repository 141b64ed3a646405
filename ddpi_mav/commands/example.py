"""``ddpi-mav example linear|nonlinear``: reproduce the seed paper's examples (§2.3) and beat them.

The plant is simulated (scipy), driven by a PD behaviour input plus a sum of sines, sampled at
``--sample-rate-hz`` with optional timestamp jitter; the trainer sees only the samples. Linear: learned
vs model-based (discounted ARE) P and K and their relative errors. Nonlinear: the closed-loop
tracking error of the learned policy on the true plant, against the PD behaviour policy.
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Callable
from typing import Any

import numpy as np

from sitl_stub.cli_help import add_alias

HELP = "reproduce the seed paper's linear / nonlinear examples (learned vs model-based answer)"
DEFAULT_RATE_HZ = {"linear": 1000.0, "nonlinear": 100.0}


def _number(low: float, high: float = math.inf, low_open: bool = False, cast: type = float) -> Callable[[str], Any]:
    """argparse ``type=`` for a finite number in [low, high) (or (low, high) with low_open)."""

    def parse(text: str) -> float:
        value = cast(text)
        if not (math.isfinite(value) and (value > low if low_open else value >= low) and value < high):
            bound = f"{'(' if low_open else '['}{low:g}, {high:g})"
            raise argparse.ArgumentTypeError(f"must be in {bound}, got {text}")
        return value

    parse.__name__ = cast.__name__  # argparse names it in "invalid <name> value"
    return parse


_positive = _number(0.0, low_open=True)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("which", choices=["linear", "nonlinear"], help="seed §2.3.1 (linear) or §2.3.2 (nonlinear)")
    rate = parser.add_argument("--sample-rate-hz", type=_positive, default=None, metavar="HZ",
                               help="sample rate of the logged data, Hz (default: 1000 linear, 100 nonlinear)")
    add_alias(parser, "--rate-hz", rate)
    parser.add_argument("--jitter", type=_number(0.0, 1.0), default=0.0, metavar="F",
                        help="sample interval jitter, a fraction: 0.3 = +-30%% (default: 0)")
    parser.add_argument("--lambda", dest="lam", type=_positive, default=0.01, metavar="L",
                        help="discount lambda, 1/s (default: 0.01)")
    parser.add_argument("--duration-s", type=_positive, default=20.0, metavar="S", help="length of the data, s (default: 20)")
    parser.add_argument("--seed", type=_number(0, cast=int), default=0, metavar="N",
                        help="random seed of the exploration and jitter, an integer (default: 0)")
    parser.add_argument("--exploration", type=_number(0.0), default=1.0,
                        metavar="A",
                        help="amplitude of each of the 20 exploration sines, in the plant's input unit (default: 1; 0 = none, "
                             "refused)")
    parser.add_argument("--noise-pos", type=_number(0.0), default=0.0,
                        metavar="F",
                        help="measurement noise on the logged x1 (position-like), sigma as a fraction of its RMS (default: 0)")
    parser.add_argument("--noise-vel", type=_number(0.0), default=0.0,
                        metavar="F",
                        help="measurement noise on the logged x2 (velocity-like), sigma as a fraction of its RMS (default: 0)")
    parser.add_argument("--estimator", choices=["ols", "iv"], default="ols",
                        help="least squares (ols, default) or instrumental variables (iv: consistent under measurement "
                             "noise; by default 20-interval windows every interval)")
    parser.add_argument("--window-samples", type=_number(1, cast=int), default=None,
                        metavar="N",
                        help="integration window, an integer number of sample intervals (default: 1 for ols, 20 for iv)")
    parser.add_argument("--stride-samples", type=_number(1, cast=int), default=None,
                        metavar="N",
                        help="window spacing, an integer number of sample intervals (default: the window for ols, 1 for iv)")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of the tables")


def run(args: argparse.Namespace) -> int:
    from ddpi_mav.examples.runner import run_linear, run_nonlinear

    rate = args.sample_rate_hz if args.sample_rate_hz is not None else DEFAULT_RATE_HZ[args.which]
    runner = run_linear if args.which == "linear" else run_nonlinear
    result = runner(rate_hz=rate, jitter=args.jitter, lam=args.lam, duration_s=args.duration_s, seed=args.seed,
                    exploration=args.exploration, noise_pos=args.noise_pos, noise_vel=args.noise_vel,
                    estimator=args.estimator, window_samples=args.window_samples, stride_samples=args.stride_samples)
    if args.json:
        print(json.dumps(result, allow_nan=False, default=float))
    else:
        print("\n".join(format_linear(result) if args.which == "linear" else format_nonlinear(result)))
    return 0


def _header(r: dict[str, Any], title: str) -> list[str]:
    d = r["diagnostics"]
    lines = [f"{title}: {r['duration_s']:g} s at {r['rate_hz']:g} Hz (jitter +-{100 * r['jitter']:g} %), "
             f"lambda {r['lambda']:g}, seed {r['seed']}, measurement noise {r['noise_pos']:g} / {r['noise_vel']:g} "
             f"of the RMS of x1 / x2",
             f"estimator {d['estimator']}: windows of {d['window_samples'][0]} intervals every {d['stride_samples'][0]}",
             f"data: {r['samples']} samples, {d['windows']} windows, {d['unknowns']} unknowns, rank {d['rank']}, "
             f"scaled condition {d['condition']:.2e}"]
    if d["undetermined_terms"]:
        lines.append(f"not determined by one reference (minimum norm, expected): {len(d['undetermined_terms'])} terms, "
                     f"e.g. {', '.join(d['undetermined_terms'][:4])}")
    lines.append("iteration  weight change  residual")
    lines += [f"{h['iteration']:>9}  {h['weight_change']:>13.2e}  {h['residual']:.2e}" for h in r["history"]]
    state = "converged" if r["converged"] else "NOT converged"
    lines.append(f"{state} after {r['iterations']} iterations ({r['stop_reason']})")
    return lines


def _matrix(name: str, M: list[list[float]]) -> list[str]:
    rows = np.array(M)
    return [f"{name if i == 0 else '':<12}" + " ".join(f"{v:>10.4f}" for v in row) for i, row in enumerate(rows)]


def format_linear(r: dict[str, Any]) -> list[str]:
    lines = _header(r, "linear example (seed 2.3.1, mass-spring-damper), X = [e1, e2, xd1, xd2]")
    lines += _matrix("learned P", r["P_learned"]) + _matrix("ARE P*", r["P_model"])
    lines += _matrix("learned K", r["K_learned"]) + _matrix("ARE K*", r["K_model"])
    err = r["errors"]
    lines.append(f"relative errors: ||K-K*||/||K*|| = {err['K']:.2e} (feedback block {err['K_feedback']:.2e}), "
                 f"||P-P*||/||P*|| = {err['P']:.2e} (feedback block {err['P_feedback']:.2e})")
    tr = r["tracking"]
    lines.append(f"tracking from x0 = [-1, 1.5]: max |e1| after {tr['settle_s']:g} s: learned {tr['e1_bound_learned']:.2e}, "
                 f"model-based {tr['e1_bound_model']:.2e}")
    bound = r["lambda_bound"]
    verdict = "ok" if r["lambda"] <= bound else "WARNING: lambda above the bound, the error may not converge"
    lines.append(f"stability bound (seed appendix 3): lambda <= {bound:g}: {verdict}")
    return lines


def format_nonlinear(r: dict[str, Any]) -> list[str]:
    lines = _header(r, "nonlinear example (seed 2.3.2), X = [e1, e2, xd1, xd2]")
    g = r["feedback_gain_on_reference"]
    lines.append(f"learned feedback on the reference (mean -du/de): [{g[0]:.4f}, {g[1]:.4f}] (PD behaviour [10, 5])")
    k = r["K_linearised"][0]
    lines.append(f"discounted ARE of the error dynamics linearised along the reference: [{k[0]:.4f}, {k[1]:.4f}] "
                 f"(relative difference {r['errors']['K_linearised']:.2e})")
    tr = r["tracking"]
    lines.append("closed loop on the true plant from x(0) = [0.2, 0.1]:")
    lines.append("   t [s]  |e| learned  |e| PD")
    lines += [f"{t:>8.1f}  {a:>11.2e}  {b:.2e}" for t, a, b in zip(tr["t_s"], tr["e_norm_learned"], tr["e_norm_pd"])]
    lines.append(f"max |e| after {tr['settle_s']:g} s: learned {tr['max_e_after_settle_learned']:.2e}, "
                 f"PD {tr['max_e_after_settle_pd']:.2e}")
    return lines
