"""Calibration of ``sitl-stub --profile px4`` against the real PX4 v1.14 SITL (SIH) logs.

A development tool: it needs the project's development data (the PX4 SITL logs, by default in
../shared/data/px4-sitl/ next to the repository), which a clone of the repository does not hold;
``--px4-dir DIR`` points it at a folder of PX4 logs recorded the same way (pd.mcap, collect.mcap,
fly.mcap). Without them it says so in one line and exits 1.

Flies the scenarios of ../shared/PX4_MEASURED.md on the profile (lockstep) and prints each figure next
to the same figure COMPUTED from the PX4 logs in ../shared/data/px4-sitl/ (``read_flight_log``, the
``ddpi_mav.report`` RMS: |p - p_ref| on the vehicle clock after 5 s of tracking). Figures that exist
only as text in PX4_MEASURED.md (the attitude step response, PX4's own position controller) are
printed as quoted there, labelled ``quoted``::

    .venv/bin/python tools/px4_calibrate.py              # real CLI flights (30 s PD, 60 s collect, limit cycle)
    .venv/bin/python tools/px4_calibrate.py --quick      # in-process flights of 15 s (no CLI), one step size

``run(**kw)`` returns the rows as a list of dicts (figure, profile, px4, px4_source, band, ok).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
for _p in (ROOT, ROOT / "tools"):
    if str(_p) not in sys.path:
        sys.path.insert(0, str(_p))

from ddpi_mav.errors import DdpiError  # noqa: E402
from ddpi_mav.flightlog import read_flight_log  # noqa: E402
from ddpi_mav.dataset import flight_data, trajectories  # noqa: E402
from ddpi_mav.quad import realised_input  # noqa: E402
from ddpi_mav.report.metrics import flight_metrics, tracking_series  # noqa: E402
from ddpi_mav.stubproc import stub_process  # noqa: E402
from px4_scenarios import attitude_step, dominant_hz, pd_flight, position_target_flight  # noqa: E402

PX4_DIR = ROOT.parent / "shared" / "data" / "px4-sitl"
PX4_LOGS = ("pd", "collect", "fly")
SETTLE_S = 5.0
# PX4_MEASURED.md figures that no log in data/px4-sitl holds (quoted, not computed)
QUOTED = {
    "step onset ms": (70.0, 95.0), "step rise 63% ms": (160.0, 200.0), "step rise 90% ms": (220.0, 256.0),
    "step overshoot %": (11.0, 16.0),
    "PX4 controller p+v+a RMS m": 0.65, "PX4 controller p+v RMS m": 0.72, "PX4 controller drag off RMS m": 0.40,
    "limit cycle (pd-ff 9.94,10.94) tilt RMS deg": 30.0, "limit cycle (pd-ff 9.94,10.94) body-rate RMS rad/s": 4.0,
}
CLI = {
    "pd": ["fly", "--policy", "pd", "--trajectory", "spiral", "--inner", "autopilot"],
    "collect": ["collect", "--trajectory", "spiral", "--inner", "autopilot"],
    "limit": ["fly", "--policy", "pd", "--pos-gains", "9.94,10.94", "--pd-feedforward", "--trajectory", "spiral",
              "--inner", "autopilot"],
    "autopilot": ["fly", "--policy", "autopilot", "--trajectory", "spiral"],
    "autopilot_pv": ["fly", "--policy", "autopilot", "--autopilot-setpoint", "pv", "--trajectory", "spiral"],
}


def log_figures(path: str | Path) -> dict[str, float]:
    """Figures of one flight log: tracking RMS, tilt and body-rate RMS and the roll peak frequency over the
    tracking phase after 5 s, telemetry rates (Hz, vehicle clock), and the trainer's thrust-gain estimate."""
    log = read_flight_log(path)
    series = tracking_series(log)
    if series is None:
        raise DdpiError(f"{path}: no tracking phase")
    pos = flight_metrics(log, SETTLE_S).position_m
    t0, t1 = float(series.t_boot_s[0] - series.t_s[0] + SETTLE_S), float(series.t_boot_s[-1])
    att = log.topics["/vehicle/attitude"]
    t = att["t_boot_s"]
    w = (t >= t0) & (t <= t1)
    tilt = np.arccos(np.clip(np.cos(att["roll"][w]) * np.cos(att["pitch"][w]), -1.0, 1.0))
    rates = np.stack([att["rollspeed"][w], att["pitchspeed"][w], att["yawspeed"][w]], axis=1)
    out = {"rms_m": pos.rms_norm, "tilt_rms_deg": float(np.degrees(np.sqrt(np.mean(tilt**2)))),
           "rate_rms_rad_s": float(np.sqrt(np.mean(np.sum(rates**2, axis=1)))),
           "roll_peak_hz": dominant_hz(np.interp(np.arange(t0, t1, 0.01), t[w], att["roll"][w]), 100.0),
           "attitude_on_4ms_grid": float(np.mean(np.round(att["time_boot_ms"]) % 4 == 0))}
    for name, topic in (("ATTITUDE", "/vehicle/attitude"), ("LOCAL_POSITION_NED", "/vehicle/local_position"),
                        ("ATTITUDE_TARGET", "/vehicle/attitude_target")):
        tt = log.topics[topic]["t_boot_s"] if topic in log.topics else np.zeros(0)
        tt = np.unique(tt[(tt >= t0) & (tt <= t1)])
        out[f"{name} Hz"] = float((len(tt) - 1) / (tt[-1] - tt[0])) if len(tt) > 1 else 0.0
    out.update(thrust_gain(log))
    return out


def thrust_gain(log: Any) -> dict[str, float]:
    """The trainer's thrust-gain and hover-thrust estimate (``realised_input.estimate_thrust_gain``); NaN if refused."""
    try:
        pieces = trajectories.position_pieces(flight_data.flight_data(log))
        gain = realised_input.estimate_thrust_gain([(p.t_s, p.v_ned_m_s(), p.thrust_axis) for p in pieces])
    except DdpiError:
        return {"thrust_gain_m_s2": float("nan"), "hover_thrust": float("nan")}
    return {"thrust_gain_m_s2": gain.accel_per_thrust_m_s2, "hover_thrust": gain.hover_thrust}


def cli_flight(kind: str, duration_s: float, out_dir: Path, seed: int = 0) -> dict[str, float]:
    """One real ``ddpi-mav`` flight of ``kind`` (CLI) against a lockstep ``sitl-stub`` with profile = "px4"."""
    config = out_dir / "px4.toml"
    config.write_text('profile = "px4"\n')
    out = out_dir / f"{kind}.mcap"
    with stub_process(seed=seed, config=config) as url:
        cmd = [sys.executable, "-m", "ddpi_mav.cli", *CLI[kind], "--duration-s", str(duration_s), "--connect", url,
               "-o", str(out), "--quiet"]
        done = subprocess.run(cmd, capture_output=True, text=True, timeout=60 + 8 * duration_s, cwd=ROOT)
    if done.returncode != 0:
        raise DdpiError(f"{kind} flight failed: {done.stderr.strip() or done.stdout.strip()}")
    return log_figures(out)


def _row(figure: str, profile: float, px4: Any, source: str, band: tuple[float, float] | None = None) -> dict:
    ok = None if band is None else bool(band[0] <= profile <= band[1])
    return {"figure": figure, "profile": float(profile), "px4": px4, "px4_source": source, "band": band, "ok": ok}


def _tracking_rows(name: str, prof: dict, px4: dict, source: str, bands: dict[str, tuple[float, float]]) -> list:
    return [_row(f"{name} {label}", prof[key], px4[key], source, bands.get(key))
            for key, label in (("rms_m", "RMS m"), ("tilt_rms_deg", "tilt RMS deg"),
                               ("rate_rms_rad_s", "body-rate RMS rad/s"), ("roll_peak_hz", "roll peak Hz"))
            if key in prof]


AUTOPILOT_CASES = {"p+v+a": ("PX4 controller p+v+a RMS m", {}),
                   "p+v": ("PX4 controller p+v RMS m", {"with_accel": False}),
                   "drag off": ("PX4 controller drag off RMS m", {"drag_linear_n_s_m": 0.0})}


def run(px4_dir: str | Path = PX4_DIR, cli: bool = True, duration_s: float = 30.0, collect_s: float = 60.0,
        limit_s: float | None = None, steps: tuple[float, ...] = (0.05, 0.1, 0.2), autopilot_s: float = 30.0,
        autopilot_cases: tuple[str, ...] = tuple(AUTOPILOT_CASES), step_repeats: int = 3, seed: int = 0,
        say=lambda text: None) -> list[dict]:
    """Every calibration row; ``cli`` False flies the PD scenarios in-process (``px4_scenarios.pd_flight``).
    ``duration_s``: PD flights; ``limit_s``: the limit-cycle flights (default ``duration_s``)."""
    limit_s = duration_s if limit_s is None else limit_s
    px4 = {k: log_figures(Path(px4_dir) / f"{k}.mcap") for k in PX4_LOGS}
    rows: list[dict] = []
    with tempfile.TemporaryDirectory() as tmp:
        if cli:
            prof = {"pd": cli_flight("pd", duration_s, Path(tmp), seed),
                    "collect": cli_flight("collect", collect_s, Path(tmp), seed),
                    "limit": cli_flight("limit", limit_s, Path(tmp), seed),
                    "autopilot": cli_flight("autopilot", duration_s, Path(tmp), seed),
                    "autopilot_pv": cli_flight("autopilot_pv", duration_s, Path(tmp), seed)}
        else:
            prof = {"pd": pd_flight("px4", duration_s=duration_s, seed=seed),
                    "limit": pd_flight("px4", 9.94, 10.94, True, duration_s=limit_s, seed=seed)}
        ideal_limit = pd_flight("ideal", 9.94, 10.94, True, duration_s=limit_s)
    say("flights done")
    lo, hi = 0.42, 0.45
    rows += _tracking_rows("PD", prof["pd"], px4["pd"], "pd.mcap",
                           {"rms_m": (0.75 * lo, 1.25 * hi), "tilt_rms_deg": (0.6 * 6.0, 1.4 * 7.0)})
    if "collect" in prof:
        rows += _tracking_rows("collect", prof["collect"], px4["collect"], "collect.mcap", {})
        for key in ("hover_thrust", "thrust_gain_m_s2", "ATTITUDE Hz", "LOCAL_POSITION_NED Hz", "ATTITUDE_TARGET Hz",
                    "attitude_on_4ms_grid"):
            rows.append(_row(f"collect {key}", prof["collect"][key], px4["collect"][key], "collect.mcap"))
    rows += _tracking_rows("limit cycle", prof["limit"], px4["fly"], "fly.mcap (law with the same gains)",
                           {"tilt_rms_deg": (10.0, 90.0), "rate_rms_rad_s": (1.0, 100.0)})
    rows.append(_row("limit-cycle gains on the ideal vehicle: tilt RMS deg", ideal_limit["tilt_rms_deg"],
                     "-", "ideal stub", (0.0, 10.0)))
    for kind, label in (("autopilot", "PX4 controller p+v+a RMS m"), ("autopilot_pv", "PX4 controller p+v RMS m")):
        if kind in prof:
            q = QUOTED[label]
            rows.append(_row(f"fly --policy {kind.replace('_pv', ' --autopilot-setpoint pv')} RMS m (CLI)",
                             prof[kind]["rms_m"], q, "quoted", (q / 2, 2 * q)))
    rows += _step_rows(steps, seed, step_repeats)
    rows += _autopilot_rows(autopilot_s, autopilot_cases, seed)
    return rows


def _step_rows(steps: tuple[float, ...], seed: int, repeats: int) -> list[dict]:
    rows = []
    keys = (("onset_ms", "step onset ms"), ("rise63_ms", "step rise 63% ms"), ("rise90_ms", "step rise 90% ms"),
            ("overshoot_pct", "step overshoot %"))
    for roll in steps:
        s = attitude_step("px4", roll, seed, repeats)
        for key, label in keys:
            a, b = QUOTED[label]
            band = None if key == "onset_ms" else (0.7 * a, 1.3 * b)
            rows.append(_row(f"{label} ({roll:g} rad, mean of {repeats})", s[key], f"{a:g}-{b:g}", "quoted", band))
    return rows


def _autopilot_rows(duration_s: float, cases: tuple[str, ...], seed: int) -> list[dict]:
    rows = []
    for label, kw in (AUTOPILOT_CASES[c] for c in cases):
        f = position_target_flight("px4", duration_s=duration_s, seed=seed, **kw)
        q = QUOTED[label]
        rows.append(_row(label, f["rms_m"], q, "quoted", (q / 2, 2 * q)))
        rows.append(_row(label.replace("RMS m", "tilt RMS deg"), f["tilt_rms_deg"], "-", ""))
    return rows


def missing_logs(px4_dir: str | Path) -> str | None:
    """One line saying which PX4 logs are missing from ``px4_dir``, or None when all are there."""
    folder = Path(px4_dir)
    if not folder.is_dir():
        return (f"no PX4 SITL logs: {folder} is not a folder (this development tool needs the project's "
                "PX4 logs, which a clone does not hold; give --px4-dir DIR)")
    absent = [f"{k}.mcap" for k in PX4_LOGS if not (folder / f"{k}.mcap").is_file()]
    if absent:
        return f"no PX4 SITL logs: {folder} lacks {', '.join(absent)} (give --px4-dir DIR)"
    return None


def table(rows: list[dict]) -> str:
    """The rows as aligned text."""
    lines = [f"{'figure':58s} {'profile':>9s} {'PX4':>12s}  {'PX4 from':34s} check"]
    for r in rows:
        px4 = r["px4"] if isinstance(r["px4"], str) else f"{r['px4']:.3f}"
        check = "" if r["ok"] is None else ("ok" if r["ok"] else "OUT") + f" [{r['band'][0]:.3g}, {r['band'][1]:.3g}]"
        lines.append(f"{r['figure']:58s} {r['profile']:9.3f} {px4:>12s}  {r['px4_source']:34s} {check}")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="in-process flights of 15 s, one step size")
    parser.add_argument("--px4-dir", default=str(PX4_DIR),
                        help="folder of the PX4 SITL logs pd.mcap, collect.mcap, fly.mcap (default "
                             "../shared/data/px4-sitl, the project's development data)")
    parser.add_argument("--seed", type=int, default=0, help="stub seed (default 0)")
    args = parser.parse_args()
    problem = missing_logs(args.px4_dir)
    if problem:
        print(f"px4_calibrate: error: {problem}", file=sys.stderr)
        raise SystemExit(1)
    kw: dict[str, Any] = dict(cli=False, duration_s=15.0, steps=(0.1,), step_repeats=1, autopilot_s=15.0) \
        if args.quick else {}
    print(table(run(args.px4_dir, seed=args.seed, say=lambda text: print(text, flush=True), **kw)))


if __name__ == "__main__":
    main()
