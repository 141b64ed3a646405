"""The seed's lambda study on the linear example (seed §2.3.1, figure 2.2): tracking error bound vs lambda.

For each discount lambda the linear example is learned from data (PD + exploration, 1 kHz,
20 s), then the learned policy and the model-based (discounted ARE) policy are run from the
seed's initial state; the table gives max |e1| after the transient (t >= 10 s), the learned
gain error, and the seed appendix-3 bound lambda <= 20. Larger lambda discounts the future
more, so the optimal policy tolerates a larger steady tracking error.

Run: ``python tools/lambda_study.py [--lambdas 0.01 0.1 0.5 1]``
"""

from __future__ import annotations

import argparse
from typing import Any

from ddpi_mav.examples.runner import run_linear

#: the seed's reported upper bound of e1 (Notation 2.3.1), for comparison
SEED_E1_BOUND = {0.01: 1e-4, 0.1: 2.7e-4, 0.5: 2e-2}


def run(lambdas: tuple[float, ...] = (0.01, 0.1, 0.5, 1.0), rate_hz: float = 1000.0, duration_s: float = 20.0,
        seed: int = 0) -> dict[str, Any]:
    """One row per lambda: iterations, errors against the ARE, e1 bounds (learned, model, seed)."""
    rows = []
    for lam in lambdas:
        r = run_linear(rate_hz=rate_hz, lam=lam, duration_s=duration_s, seed=seed)
        rows.append({
            "lambda": lam, "iterations": r["iterations"], "converged": r["converged"],
            "K_error": r["errors"]["K"], "P_error": r["errors"]["P"],
            "e1_bound_learned": r["tracking"]["e1_bound_learned"], "e1_bound_model": r["tracking"]["e1_bound_model"],
            "e1_bound_seed": SEED_E1_BOUND.get(lam), "lambda_bound": r["lambda_bound"],
        })
    return {"rate_hz": rate_hz, "duration_s": duration_s, "settle_s": 10.0, "rows": rows}


def format_table(result: dict[str, Any]) -> list[str]:
    lines = [f"linear example, {result['duration_s']:g} s at {result['rate_hz']:g} Hz; max |e1| for t >= "
             f"{result['settle_s']:g} s from x0 = [-1, 1.5]",
             f"{'lambda':>7} {'iter':>4} {'K error':>9} {'P error':>9} {'e1 learned':>11} {'e1 ARE':>9} "
             f"{'e1 seed':>8} {'bound':>6}"]
    for row in result["rows"]:
        seed = f"{row['e1_bound_seed']:.1e}" if row["e1_bound_seed"] is not None else "-"
        lines.append(f"{row['lambda']:>7g} {row['iterations']:>4} {row['K_error']:>9.1e} {row['P_error']:>9.1e} "
                     f"{row['e1_bound_learned']:>11.2e} {row['e1_bound_model']:>9.2e} {seed:>8} {row['lambda_bound']:>6g}")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lambdas", type=float, nargs="+", default=[0.01, 0.1, 0.5, 1.0])
    parser.add_argument("--rate-hz", type=float, default=1000.0)
    parser.add_argument("--duration-s", type=float, default=20.0)
    args = parser.parse_args()
    print("\n".join(format_table(run(tuple(args.lambdas), args.rate_hz, args.duration_s))))


if __name__ == "__main__":
    main()
