"""The seed's lambda study on the quadrotor: train with lambda = 0.01, 0.5, 1 and fly each law on the spiral.

One ``collect`` on the stub (torque inner mode), then for every lambda: train both loops from
that log, fly the learned cascade, and measure the RMS position and attitude error after 5 s.
Beside each flight, the model-based answer: the steady tracking error of the discounted-ARE
position law on the ideal plant ``pdd = u_p`` (what lambda alone costs). The seed: the error
grows (and oscillates more) with lambda::

    /work/venv/bin/python tools/quad_lambda_study.py [--inner torque|autopilot] [--quick]

``run(**kw)`` returns the table as a dict.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from scipy.linalg import expm

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from ddpi_mav.quad import loop_settings, loops  # noqa: E402
from ddpi_mav.yardstick import realised_loops  # noqa: E402
from ddpi_mav.training.pipeline import train_laws  # noqa: E402
from ddpi_mav.quad.reference import Spiral  # noqa: E402
from tools.quad_pipeline import ATT_PD, COLLECT, flight, rms_after  # noqa: E402

LAMBDAS = (0.01, 0.5, 1.0)


def model_error_m(discount: float, settings: loop_settings.LoopSettings, duration_s: float = 30.0, settle_s: float = 5.0) -> float:
    """RMS tracking error after ``settle_s`` of the discounted-ARE position law on ``pdd = u_p`` along the spiral.

    Augmented state ``[e; x_d]`` with the spiral's exosystem, starting on the reference (e = 0):
    the whole error is the one the discounted optimum accepts.
    """
    ref = Spiral()
    s = loop_settings.settings_with(settings, discount=discount)
    m = realised_loops.position_model()
    A_d = realised_loops.spiral_exosystem(ref.rate_rad_s)
    K = realised_loops.tracking_gains(m, A_d, s)
    A = np.block([[m.A, m.A - A_d], [np.zeros((6, 6)), A_d]]) - np.vstack([m.B, np.zeros((6, 3))]) @ K
    X0 = np.concatenate([np.zeros(6), ref(0.0).x_d()])
    t = np.arange(0.0, duration_s, 0.01)
    step = expm(A * 0.01)
    X = np.empty((t.size, 12))
    X[0] = X0
    for k in range(1, t.size):
        X[k] = step @ X[k - 1]
    e = X[t >= settle_s][:, [0, 2, 4]]
    return float(np.sqrt(np.mean(np.sum(e**2, axis=1))))


def run(lambdas: tuple[float, ...] = LAMBDAS, inner: str = "torque", collect_s: float = 60.0, fly_s: float = 30.0,
        work_dir: str | None = None, quiet: bool = True, log: str | None = None) -> dict[str, Any]:
    """Collect once (or use ``log``), then train and fly each lambda; ``{"rows": [...], "grows": bool}``."""
    say = (lambda text: None) if quiet else (lambda text: print(text, flush=True))
    with contextlib.ExitStack() as stack:
        work = Path(work_dir) if work_dir else Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="lambda_")))
        work.mkdir(parents=True, exist_ok=True)
        if log is None:
            log = flight("collect", work / f"collect_{inner}.mcap", inner, collect_s, COLLECT[inner], None)
        rows = []
        for lam in lambdas:
            settings = {loop: loop_settings.settings_with(s, discount=lam) for loop, s in loop_settings.DEFAULTS.items()}
            laws, report = train_laws([str(log)], loops.LOOPS if inner == "torque" else ("position",), settings)
            path = laws.save(work / f"laws_lambda_{lam:g}.json")
            fly = rms_after(flight("fly", work / f"fly_lambda_{lam:g}.mcap", inner, fly_s, ["--laws", str(path), *ATT_PD], None))
            row = {"lambda": lam, "position_rms_m": fly["position_rms_m"], "attitude_rms_rad": fly["attitude_rms_rad"],
                   "model_position_rms_m": model_error_m(lam, loop_settings.DEFAULTS["position"]),
                   "iterations": {k: r.iterations for k, r in report.loops.items()}}
            rows.append(row)
            say(f"lambda {lam:<5g} flown RMS {row['position_rms_m'] * 1000:8.3f} mm  attitude "
                f"{row['attitude_rms_rad'] * 1000:7.3f} mrad   model (ideal plant) {row['model_position_rms_m'] * 1000:8.3f} mm  "
                f"iterations {row['iterations']}")
    flown = [r["position_rms_m"] for r in rows]
    return {"inner": inner, "rows": rows, "grows": bool(all(b > a for a, b in zip(flown, flown[1:])))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--inner", choices=("torque", "autopilot"), default="torque")
    parser.add_argument("--quick", action="store_true", help="20 s collect, 10 s flights")
    parser.add_argument("--work-dir", default=None)
    args = parser.parse_args()
    kw = dict(collect_s=20.0, fly_s=10.0) if args.quick else {}
    out = run(inner=args.inner, work_dir=args.work_dir, quiet=False, **kw)
    print(f"tracking error grows with lambda: {out['grows']}")


if __name__ == "__main__":
    main()
