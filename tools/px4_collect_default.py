"""``collect --inner autopilot``'s default exploration on the stub's PX4-like profile: the issue-11 figures.

Two parts:

* ``--sweep``: noise-free, in-process (seconds): policy iteration on the higher-order linear model of the
  profile's inner loop (``tools/px4_inner_loop.py``, the yardstick's plant) under the PD behaviour policy
  with an exploration ``AMP,COUNT,LO,HI`` drawn as ``collect`` draws it (seed 0, north and east rows), and
  the learned ``[K_p, K_v, K_a, K_adot]``'s relative error against the model optimum K*. What the band does
  to the 2-state projection, without estimate errors.
* default: the real CLI per stub seed (lockstep, ``--profile px4``, its default estimate errors): a
  ``collect --inner autopilot`` with default flags (plus ``--collect-flags``), collect figures (exploration
  RMS, tilt RMS / max, position RMS), ``train`` with default flags (``--compare-stub`` on the profile), and,
  when a law is written, 30 s spiral flights of the law, the PD and ``fly --policy autopilot``
  (RMS after 5 s, roll / pitch error RMS).

    python tools/px4_collect_default.py --seeds 0 1            # ~2 min per seed on 2 cores
    python tools/px4_collect_default.py --sweep 0.15,20,1,6 0.15,20,0.5,10
    python tools/px4_collect_default.py --sweep 0.2,20,1,7 --thrust-modulation 0.064   # the down axis explored alike
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from ddpi_mav.flightlog import read_flight_log  # noqa: E402
from ddpi_mav.report.metrics import flight_metrics  # noqa: E402
from ddpi_mav.stubproc import stub_process  # noqa: E402

PROFILE_TOML = '[vehicle]\nprofile = "px4"\n'


def sweep(spec: str, thrust_modulation: float = 0.0) -> dict[str, Any]:
    """``AMP,COUNT,LO,HI``: learned gains vs K* (delay-free projection) on the noise-free linear model, per row;
    ``thrust_modulation``: the thrust's relative RMS change by a down-axis exploration."""
    from sitl_stub.params import VehicleParams
    from tools.px4_inner_loop import learner_on_exact_data

    amp, count, lo, hi = (float(x) for x in spec.split(","))
    omega = np.random.default_rng(0).uniform(lo, hi, size=(3, int(count)))  # collect's draw, seed 0
    rows = {}
    for row, axis in ((0, "north"), (1, "east")):
        try:
            r = learner_on_exact_data(VehicleParams.for_profile("px4"), 60.0, amp, omega_rad_s=omega[row],
                                      thrust_modulation=thrust_modulation)
            rows[axis] = {"K": np.round(r["learned"], 3).tolist(), "iterations": r["iterations"],
                          "relative_error": round(r["free"][1], 4)}
        except Exception as error:  # a refusal is a result here
            rows[axis] = {"refused": str(error)[:120]}
    return {"exploration": spec, "rms_m_s2": round(amp * math.sqrt(count / 2), 3), "thrust_modulation": thrust_modulation,
            **rows}


def cli(args: list[str], timeout_s: float = 900.0) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "ddpi_mav.cli", *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=timeout_s)


def flight(command: str, out: Path, seed: int, toml: Path, duration_s: float, extra: list[str]) -> Path | str:
    """One ``collect|fly --inner autopilot`` against a fresh profile stub of ``seed``: the log, or the error."""
    with stub_process(seed=seed, config=toml, cwd=ROOT) as url:
        res = cli([command, "--connect", url, "--inner", "autopilot", "--duration-s", str(duration_s),
                   "-o", str(out), "--quiet", *extra])
    return out if res.returncode == 0 else f"{command} failed: {res.stderr.strip()[-300:]}"


def collect_figures(log: Path) -> dict[str, Any]:
    """Exploration RMS per axis (m/s^2), tilt RMS / max (deg, published attitude while exploring), position RMS."""
    flog = read_flight_log(log)
    exc = flog.topic("/ddpi/excitation")
    t_exc = np.asarray(exc["t_boot_s"], float)
    att = flog.topic("/vehicle/attitude")
    keep = (att["t_boot_s"] >= t_exc[0]) & (att["t_boot_s"] <= t_exc[-1])
    tilt = np.degrees(np.arccos(np.clip(np.cos(att["roll"][keep]) * np.cos(att["pitch"][keep]), -1.0, 1.0)))
    m = flight_metrics(flog, settle_s=5.0)
    return {"exploration_rms_m_s2": np.sqrt(np.mean(np.asarray(exc["value"], float) ** 2, axis=0)).round(3).tolist(),
            "tilt_rms_deg": round(float(np.sqrt(np.mean(tilt**2))), 2), "tilt_max_deg": round(float(tilt.max()), 2),
            "position_rms_m": round(m.position_m.rms_norm, 3), "position_max_m": round(m.position_m.max_norm, 3)}


def flown(log: Path) -> dict[str, Any]:
    """RMS position error after 5 s (m), roll / pitch error RMS (deg)."""
    m = flight_metrics(read_flight_log(log), settle_s=5.0)
    return {"position_rms_m": round(m.position_m.rms_norm, 4), "position_axes_m": np.round(m.position_m.rms, 3).tolist(),
            "roll_pitch_rms_deg": None if m.attitude_rad is None else  # fly --policy autopilot: no attitude set-point
            np.round(np.degrees(m.attitude_rad.rms[:2]), 2).tolist()}


def law_figures(laws: Any, report: Any) -> dict[str, Any]:
    rep = report.loops["position"]
    out: dict[str, Any] = {"error": rep.error}
    if rep.law is not None:
        d = rep.law.diagnostics
        out["iterations"] = {a: d["axes"][a]["iterations"] for a in ("north", "east", "down")}
        out["closed_loop_radius"] = d.get("closed_loop_radius")
        out["comparison"] = rep.comparison
    return out


def seed_run(seed: int, work: Path, duration_s: float, fly_s: float, flags: list[str]) -> dict[str, Any]:
    from ddpi_mav.training.pipeline import train_laws

    toml = work / "px4.toml"
    toml.write_text(PROFILE_TOML)
    res: dict[str, Any] = {"seed": seed}
    log = flight("collect", work / f"collect_s{seed}.mcap", seed, toml, duration_s, flags)
    if isinstance(log, str):
        return {**res, "collect": log}
    res["collect"] = collect_figures(log)
    try:
        laws, report = train_laws([str(log)], loops_wanted=("position",), compare_stub=str(toml))
    except Exception as error:  # the trainer's refusal (DdpiError) is the figure
        return {**res, "train": {"error": str(error)}}
    res["train"] = law_figures(laws, report)
    path = laws.save(work / f"laws_s{seed}.json")
    res["fly"] = {}
    for who, extra in (("learned", ["--laws", str(path)]), ("pd", ["--policy", "pd"]),
                       ("autopilot", ["--policy", "autopilot"])):
        out = flight("fly", work / f"fly_{who}_s{seed}.mcap", seed, toml, fly_s, ["--trajectory", "spiral", *extra])
        res["fly"][who] = out if isinstance(out, str) else flown(out)
    return res


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1], help="stub seeds (estimate errors)")
    p.add_argument("--duration-s", type=float, default=60.0, help="collect duration (s)")
    p.add_argument("--fly-s", type=float, default=30.0)
    p.add_argument("--collect-flags", default="", help="extra collect flags, one string")
    p.add_argument("--sweep", nargs="*", metavar="AMP,COUNT,LO,HI", help="noise-free sweep instead of the CLI runs")
    p.add_argument("--thrust-modulation", type=float, default=0.0,
                   help="--sweep: the thrust's relative RMS change by a down-axis exploration (0.064: 0.2 m/s^2 per sine)")
    p.add_argument("--work-dir", default=None)
    a = p.parse_args(argv)
    if a.sweep is not None:
        for spec in a.sweep or ["0.02,20,0.5,10", "0.15,20,0.5,10", "0.15,20,1,6"]:
            print(json.dumps(sweep(spec, a.thrust_modulation)), flush=True)
        return 0
    with tempfile.TemporaryDirectory(prefix="px4_collect_") as tmp:
        work = Path(a.work_dir or tmp)
        work.mkdir(parents=True, exist_ok=True)
        for seed in a.seeds:
            print(json.dumps(seed_run(seed, work, a.duration_s, a.fly_s, a.collect_flags.split()), default=str), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
