"""The seed's examples with measurement noise on the logged states: estimators compared on the same logs.

Each log of the linear (seed §2.3.1, 1 kHz) and nonlinear (seed §2.3.2, 100 Hz) example gets white
Gaussian noise of sigma ``noise_pos`` x RMS(x1) on x1 and ``noise_vel`` x RMS(x2) on x2 (defaults
1e-3 and 1e-2); the reference x_d stays exact. Every candidate estimator learns from the same noisy
log (same seed: same exploration, same noise). Figures:

- linear: ``||K - K*|| / ||K*||`` against the discounted ARE, ``||P - P*|| / ||P*||`` (whole P, and its
  error rows P[:2, :], all the policy depends on; along one periodic reference the IV noise offset
  is confounded with the oscillator energy, so the reference block is reported undetermined);
- nonlinear (no ARE): the learned feedback at e = 0 along the reference (mean -du/de over a period)
  against the discounted ARE of the error dynamics linearised along the reference (Jacobian averaged
  over a period), and the closed-loop tracking error on the true plant after 4 s;
- iterations, time per iteration.

Run: ``python tools/noisy_examples.py [--seeds 0 1 2] [--examples linear nonlinear] [--in-loop]``
(``--in-loop``: the behaviour controller feeds back the noisy states, as on a vehicle).
"""

from __future__ import annotations

import os

if __name__ == "__main__":
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
from typing import Any

import numpy as np

from ddpi_mav.examples.runner import run_linear, run_nonlinear

#: candidate estimators: name -> (what it is, runner keywords). Windows and strides in sample intervals.
CANDIDATES: dict[str, tuple[str, dict[str, Any]]] = {
    "ols": ("least squares, 1-interval windows (default)", {}),
    "ols-long": ("least squares, 20-interval windows every interval", {"window_samples": 20, "stride_samples": 1}),
    "ols-smooth": ("least squares on states low-passed at 10 Hz (zero phase)", {"smooth_hz": 10.0}),
    "iv-1": ("instrumental variables, 1-interval windows", {"estimator": "iv", "window_samples": 1, "stride_samples": 1}),
    "iv": ("instrumental variables, 20-interval windows every interval", {"estimator": "iv"}),
}
RUNNERS = {"linear": run_linear, "nonlinear": run_nonlinear}
#: log length per example (s): the nonlinear example's 20 s logs (2,000 samples at 100 Hz) leave IV at
#: 6e-3..4e-2 of the linearised ARE over seeds 0-2, its 60 s logs within 9e-3 (the linear one: 20,000 at 1 kHz)
DURATION_S = {"linear": 20.0, "nonlinear": 60.0}


def _row(example: str, r: dict[str, Any]) -> dict[str, Any]:
    out = {"iterations": r["iterations"], "converged": r["converged"], "per_iteration_s": r["per_iteration_s"],
           "windows": r["diagnostics"]["windows"]}
    if example == "linear":
        e = r["errors"]
        out.update(gain_error=e["K"], P_error=e["P"], P_rows_error=e["P_error_rows"],
                   tracking=r["tracking"]["e1_bound_learned"])
    else:
        out.update(gain_error=r["errors"]["K_linearised"], gain=r["feedback_gain_on_reference"],
                   tracking=r["tracking"]["max_e_after_settle_learned"])
    return out


def run(examples: tuple[str, ...] = ("linear", "nonlinear"), seeds: tuple[int, ...] = (0, 1, 2),
        candidates: tuple[str, ...] = tuple(CANDIDATES), noise_pos: float = 1e-3, noise_vel: float = 1e-2,
        noise_in_loop: bool = False, duration_s: float | None = None) -> dict[str, Any]:
    """Rows per (example, seed, candidate) and the worst gain error per (example, candidate) over the seeds;
    ``duration_s`` None: each example's :data:`DURATION_S`."""
    durations = {ex: DURATION_S[ex] if duration_s is None else duration_s for ex in examples}
    rows = []
    for example in examples:
        for seed in seeds:
            for name in candidates:
                r = RUNNERS[example](seed=seed, duration_s=durations[example], noise_pos=noise_pos, noise_vel=noise_vel,
                                     noise_in_loop=noise_in_loop, **CANDIDATES[name][1])
                rows.append({"example": example, "seed": seed, "candidate": name, **_row(example, r)})
    worst = {ex: {c: max(r["gain_error"] for r in rows if r["example"] == ex and r["candidate"] == c)
                  for c in candidates} for ex in examples}
    return {"noise_pos": noise_pos, "noise_vel": noise_vel, "noise_in_loop": noise_in_loop,
            "duration_s": durations, "seeds": list(seeds), "rows": rows, "worst_gain_error": worst}


def format_table(result: dict[str, Any]) -> list[str]:
    loop = "also fed back by the behaviour controller" if result["noise_in_loop"] else "on the logged states only"
    lines = [f"noise sigma {result['noise_pos']:g} x RMS(x1), {result['noise_vel']:g} x RMS(x2), {loop}; "
             "log length " + ", ".join(f"{ex} {d:g} s" for ex, d in result["duration_s"].items())
             + f"; seeds {result['seeds']}",
             f"{'example':<10}{'seed':>4} {'estimator':<11}{'gain err':>9} {'P err':>8} {'P rows':>8} "
             f"{'iter':>4} {'ms/iter':>7} {'tracking':>9}"]
    for r in result["rows"]:
        p = f"{r['P_error']:>8.1e} {r['P_rows_error']:>8.1e}" if "P_error" in r else f"{'-':>8} {'-':>8}"
        ms = f"{1e3 * r['per_iteration_s']:>7.2f}" if r["per_iteration_s"] is not None else f"{'-':>7}"
        lines.append(f"{r['example']:<10}{r['seed']:>4} {r['candidate']:<11}{r['gain_error']:>9.1e} {p} "
                     f"{r['iterations']:>4} {ms} {r['tracking']:>9.2e}")
    lines.append("worst gain error over the seeds (linear: vs the ARE; nonlinear: vs the ARE linearised along the reference):")
    for ex, worst in result["worst_gain_error"].items():
        lines.append(f"  {ex:<10}" + "  ".join(f"{c} {v:.1e}" for c, v in worst.items()))
    lines += [f"  {name}: {desc}" for name, (desc, _) in CANDIDATES.items()]
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--examples", nargs="+", choices=list(RUNNERS), default=list(RUNNERS))
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--candidates", nargs="+", choices=list(CANDIDATES), default=list(CANDIDATES))
    parser.add_argument("--noise-pos", type=float, default=1e-3)
    parser.add_argument("--noise-vel", type=float, default=1e-2)
    parser.add_argument("--in-loop", action="store_true", help="the behaviour controller sees the noisy states")
    parser.add_argument("--duration-s", type=float, default=None, help="log length, s (default: linear 20, nonlinear 60)")
    args = parser.parse_args()
    result = run(tuple(args.examples), tuple(args.seeds), tuple(args.candidates), args.noise_pos, args.noise_vel,
                 args.in_loop, args.duration_s)
    print("\n".join(format_table(result)))


if __name__ == "__main__":
    main()
