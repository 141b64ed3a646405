"""End to end on the stub: collect -> train -> fly learned vs PD, both inner modes, nominal and heavy vehicle.

Every flight is a real ``ddpi-mav collect`` / ``ddpi-mav fly`` process against a real
``sitl-stub`` process on loopback (lockstep: simulated time advances one 10 ms step per
set-point, so the figures do not depend on the machine's load); training is
:func:`ddpi_mav.training.pipeline.train_laws` on the MCAP logs. Prints the issue's acceptance
figures::

    /work/venv/bin/python tools/quad_pipeline.py            # full: 60 s collects, 30 s flights
    /work/venv/bin/python tools/quad_pipeline.py --quick    # 20 s / 10 s, nominal vehicle only

``run(**kw)`` returns the figures as a dict.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from ddpi_mav.flightlog import read_flight_log  # noqa: E402
from ddpi_mav.training.pipeline import train_laws  # noqa: E402
from ddpi_mav.report.metrics import flight_metrics  # noqa: E402
from ddpi_mav.stubproc import stub_process  # noqa: E402

#: extra flags of the collects: none, the pipeline checks `collect`'s defaults (PD behaviour policy,
#: 20 sines of 0.02 m/s^2 / 0.004 per axis in 0.5-10 rad/s; see ddpi_mav/commands/collect.py).
ATT_PD: list[str] = []  # the PD flags of collect and of the PD baseline flights (empty: the defaults)
COLLECT = {
    "torque": [*ATT_PD],
    "autopilot": [*ATT_PD],
}
#: the heavy vehicle: 50 % more mass, 30 % more inertia (same thrust and torque limits)
HEAVY = {"mass_kg": 3.0, "inertia_kgm2": [6.63e-3, 6.63e-3, 13.26e-3]}
BARS = {"position_iterations": 6, "attitude_iterations": 10, "gain_error": 1e-2, "autopilot_rms_m": 0.02,
        "autopilot_ratio": 5.0, "torque_rms_m": 0.05, "torque_ratio": 3.0}


def flight(command: str, out: Path, inner: str, duration_s: float, extra: list[str], config: Path | None,
           timeout_s: float = 600.0) -> Path:
    """One ``ddpi-mav collect|fly`` against a fresh stub; the log path (RuntimeError if it failed)."""
    with stub_process(config=config, cwd=ROOT) as url:
        cmd = [sys.executable, "-m", "ddpi_mav.cli", command, "--connect", url, "--inner", inner,
               "--duration-s", str(duration_s), "-o", str(out), "--quiet", *extra]
        res = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=timeout_s)
    if res.returncode != 0:
        raise RuntimeError(f"{command} {inner} failed ({res.returncode}): {res.stderr.strip()[-400:]}")
    return out


def rms_after(log: Path, settle_s: float = 5.0) -> dict[str, float]:
    """RMS position (m) and attitude (rad) error after ``settle_s`` of tracking (report.metrics)."""
    m = flight_metrics(read_flight_log(log), settle_s=settle_s)
    return {"position_rms_m": m.position_m.rms_norm,
            "attitude_rms_rad": m.attitude_rad.rms_norm if m.attitude_rad is not None else float("nan")}


def train_summary(laws: Any, report: Any) -> dict[str, Any]:
    out = {}
    for loop, rep in report.loops.items():
        out[loop] = {"error": rep.error, "iterations": rep.iterations, "converged": rep.converged,
                     "gain_error": None if rep.comparison is None else rep.comparison["relative_error"]}
    return out


def vehicle_run(work: Path, name: str, config: Path | None, collect_s: float, fly_s: float,
                inners: tuple[str, ...], say, seed_row: bool = False) -> dict[str, Any]:
    """Collect each inner mode, train (each log alone and both together), fly learned and PD laws."""
    res: dict[str, Any] = {"collect": {}, "train": {}, "fly": {}}
    logs = {}
    for inner in inners:
        logs[inner] = flight("collect", work / f"{name}_collect_{inner}.mcap", inner, collect_s, COLLECT[inner], config)
        res["collect"][inner] = rms_after(logs[inner])
        say(f"[{name}] collect {inner}: {collect_s:g} s, RMS {res['collect'][inner]['position_rms_m'] * 1000:.2f} mm")
    compare = str(config) if config is not None else True
    for inner, log in logs.items():
        laws, report = train_laws([str(log)], compare_stub=compare)
        res["train"][inner] = train_summary(laws, report)
        say(f"[{name}] train on the {inner} log: {json.dumps(res['train'][inner])}")
    laws, report = train_laws([str(p) for p in logs.values()], compare_stub=compare)
    res["train"]["combined"] = train_summary(laws, report)
    laws_path = laws.save(work / f"{name}_laws.json")
    say(f"[{name}] train on all logs: {json.dumps(res['train']['combined'])}")
    for inner in inners:
        learned = rms_after(flight("fly", work / f"{name}_fly_learned_{inner}.mcap", inner, fly_s,
                                   ["--laws", str(laws_path)], config))
        pd = rms_after(flight("fly", work / f"{name}_fly_pd_{inner}.mcap", inner, fly_s, ["--policy", "pd", *ATT_PD], config))
        ratio = pd["position_rms_m"] / learned["position_rms_m"]
        res["fly"][inner] = {"learned": learned, "pd": pd, "ratio": ratio}
        say(f"[{name}] fly {inner}: learned {learned['position_rms_m'] * 1000:.3f} mm, PD {pd['position_rms_m'] * 1000:.3f} mm "
            f"RMS after 5 s (PD / learned = {ratio:.1f}); attitude {learned['attitude_rms_rad'] * 1000:.3f} vs "
            f"{pd['attitude_rms_rad'] * 1000:.3f} mrad")
    if seed_row:
        res["seed_settings"] = seed_settings_row(work, name, config, list(logs.values()), fly_s, inners, say)
    res["checks"] = checks(res)
    return res


def seed_settings_row(work: Path, name: str, config: Path | None, logs: list[Path], fly_s: float,
                      inners: tuple[str, ...], say) -> dict[str, Any]:
    """The seed's settings (Q_e = 100 I, R = I, lambda = 0.01, joint attitude loop) on the same logs, flown."""
    from ddpi_mav.quad.loop_settings import SEED

    laws, report = train_laws([str(p) for p in logs], settings=SEED, compare_stub=str(config) if config else True)
    row: dict[str, Any] = {"train": train_summary(laws, report), "fly": {}}
    say(f"[{name}] seed settings: {json.dumps(row['train'])}")
    path = laws.save(work / f"{name}_laws_seed.json")
    for inner in inners:
        try:
            row["fly"][inner] = rms_after(flight("fly", work / f"{name}_fly_seed_{inner}.mcap", inner, fly_s,
                                                 ["--laws", str(path), *ATT_PD], config))
            say(f"[{name}] seed settings, fly {inner}: RMS {row['fly'][inner]['position_rms_m'] * 1000:.3f} mm")
        except RuntimeError as error:
            row["fly"][inner] = {"error": str(error)}
            say(f"[{name}] seed settings, fly {inner}: {error}")
    return row


def checks(res: dict[str, Any]) -> dict[str, bool]:
    """The issue's bars on one vehicle's figures (True = holds)."""
    out = {}
    comb = res["train"].get("combined", {})
    for loop, key in (("position", "position_iterations"), ("attitude", "attitude_iterations")):
        if loop in comb and not comb[loop]["error"]:
            out[f"{loop} converges in <= {BARS[key]} iterations"] = comb[loop]["converged"] and comb[loop]["iterations"] <= BARS[key]
    if comb.get("position", {}).get("gain_error") is not None:
        out["position gains within 1e-2 of the ARE"] = comb["position"]["gain_error"] <= BARS["gain_error"]
    for inner, rms_key, ratio_key in (("autopilot", "autopilot_rms_m", "autopilot_ratio"), ("torque", "torque_rms_m", "torque_ratio")):
        f = res["fly"].get(inner)
        if f is not None:
            out[f"{inner}: learned RMS <= {BARS[rms_key] * 100:g} cm"] = f["learned"]["position_rms_m"] <= BARS[rms_key]
            out[f"{inner}: learned >= {BARS[ratio_key]:g}x better than PD"] = f["ratio"] >= BARS[ratio_key]
    return out


def run(collect_s: float = 60.0, fly_s: float = 30.0, vehicles: tuple[str, ...] = ("nominal", "heavy"),
        inners: tuple[str, ...] = ("autopilot", "torque"), work_dir: str | None = None, quiet: bool = True,
        seed_row: bool = False) -> dict[str, Any]:
    """The whole pipeline; returns ``{vehicle: {collect, train, fly, checks}}``."""
    say = (lambda text: None) if quiet else (lambda text: print(text, flush=True))
    with contextlib.ExitStack() as stack:
        work = Path(work_dir) if work_dir else Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="quad_pipeline_")))
        work.mkdir(parents=True, exist_ok=True)
        out: dict[str, Any] = {"settings": {"collect_s": collect_s, "fly_s": fly_s, "collect_flags": COLLECT,
                                            "heavy": HEAVY, "bars": BARS}}
        for name in vehicles:
            config = None
            if name == "heavy":
                config = work / "heavy.toml"
                config.write_text("[vehicle]\nmass_kg = %r\ninertia_kgm2 = %r\n" % (HEAVY["mass_kg"], HEAVY["inertia_kgm2"]))
            out[name] = vehicle_run(work, name, config, collect_s, fly_s, inners, say, seed_row and name == "nominal")
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="20 s collects, 10 s flights, nominal vehicle only")
    parser.add_argument("--work-dir", default=None, help="keep the logs and laws here")
    parser.add_argument("--seed-settings", action="store_true", help="also train and fly the seed's settings (nominal)")
    parser.add_argument("--json", default=None, metavar="FILE", help="write the figures as JSON")
    args = parser.parse_args()
    kw = dict(collect_s=20.0, fly_s=10.0, vehicles=("nominal",)) if args.quick else {}
    figures = run(work_dir=args.work_dir, quiet=False, seed_row=args.seed_settings, **kw)
    if args.json:
        Path(args.json).write_text(json.dumps(figures, indent=1, default=str) + "\n")
    print("\nacceptance:")
    for name in ("nominal", "heavy"):
        for check, ok in figures.get(name, {}).get("checks", {}).items():
            print(f"  [{name}] {'PASS' if ok else 'FAIL'}  {check}")


if __name__ == "__main__":
    main()
