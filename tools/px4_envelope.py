"""The airframe envelope on a real PX4 v1.14 SITL (SIH): does the default loop stay safe on other quadrotors?

For each airframe of the sweep, a fresh PX4 (``../shared/px4-sitl/run -p NAME=VALUE ...``, its own instance and
working directory), then through the real CLI, every command with default flags:
``collect --inner autopilot`` -> ``train --loop position`` -> ``fly`` the learned law, ``--policy pd`` and
``--policy autopilot`` (PX4's own position controller) on the spiral, one after the other on that vehicle.
Each flight is judged from its log over the tracking phase after its first 5 s (vehicle clock):
RMS |p - p_ref| (as ``ddpi-mav report``), tilt RMS, body-rate RMS, and roll / pitch RMS above 1 Hz (zero-phase
high-pass; the larger of the two) -- the oscillation flag is that above 3 deg or above 2x the PD's, or a
body-rate RMS above 2x the PD's. ``train``'s outcome is kept with its one-line reason when it refuses.

    python tools/px4_envelope.py -o envelope.json                    # the whole sweep (17 airframes)
    python tools/px4_envelope.py --only default,tau0.12 --jobs 2     # a subset, two PX4s at a time
    python tools/px4_envelope.py --list                              # the airframes and their parameters

``run(**kw)`` returns one dict per airframe (in ``--only``'s order). ``--jobs`` PX4s run side by side on
instances ``--instance`` + k (+ jobs where another PX4 holds it).
The achieved set-point rate of every flight is in the table: a machine that cannot follow the speed factor
(``--speed``) lowers it and degrades the flights.
"""

from __future__ import annotations

import argparse
import json
import math
import queue
import subprocess
import sys
import tempfile
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.signal import butter, sosfiltfilt

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from ddpi_mav.flightlog import read_flight_log  # noqa: E402
from ddpi_mav.report.metrics import flight_metrics, tracking_series  # noqa: E402
from tools.px4_sitl import ARMABLE, LINK_LOSS_S, SITL_DIR, px4_process, runnable  # noqa: E402

SETTLE_S = 5.0
OSC_CUTOFF_HZ = 1.0
OSC_MAX_DEG = 3.0
#: PX4 v1.14 defaults of the swept parameters (release/1.14 *_params.c; `bin/px4-param show` on a running sihsim_quadx agrees)
PX4_DEFAULTS = {"SIH_MASS": 1.0, "SIH_T_TAU": 0.05, "SIH_KDV": 1.0, "SIH_IXX": 0.025, "SIH_IYY": 0.025,
                "MC_ROLL_P": 6.5, "MC_PITCH_P": 6.5, "MC_ROLLRATE_P": 0.15, "MC_PITCHRATE_P": 0.15,
                "MPC_THR_HOVER": 0.5}
THRUST_MAX_N = 4 * 5.0  # SIH_T_MAX 5 N per rotor
GRAVITY = 9.80665


def hover_thrust(mass_kg: float) -> float:
    """The normalised thrust that holds ``mass_kg`` in SIH (thrust linear in the command)."""
    return round(mass_kg * GRAVITY / THRUST_MAX_N, 3)


@dataclass(frozen=True)
class Airframe:
    """A name, the PX4 parameters set at boot, and collect's exploration seed."""

    name: str
    params: dict[str, float] = field(default_factory=dict)
    seed: int = 0


def scaled(name: str, factor: float, *params: str) -> Airframe:
    return Airframe(name, {p: round(PX4_DEFAULTS[p] * factor, 5) for p in params})


SWEEP: tuple[Airframe, ...] = (
    Airframe("default"),
    Airframe("default-seed1", seed=1),  # SIH seeds its noise with srand(1234): the exploration seed varies instead
    *(Airframe(f"mass{m:g}", {"SIH_MASS": m, "MPC_THR_HOVER": hover_thrust(m)}) for m in (0.8, 1.2, 1.5)),
    Airframe("mass1.4-hover0.5", {"SIH_MASS": 1.4}),  # MPC_THR_HOVER left at 0.5 (true hover 0.687)
    *(Airframe(f"tau{t:g}", {"SIH_T_TAU": t}) for t in (0.03, 0.08, 0.12)),
    *(Airframe(f"kdv{k:g}", {"SIH_KDV": k}) for k in (0.3, 2.0)),
    scaled("inertia0.7", 0.7, "SIH_IXX", "SIH_IYY"), scaled("inertia1.6", 1.6, "SIH_IXX", "SIH_IYY"),
    scaled("att_p0.6", 0.6, "MC_ROLL_P", "MC_PITCH_P"), scaled("att_p1.4", 1.4, "MC_ROLL_P", "MC_PITCH_P"),
    scaled("rate_p0.6", 0.6, "MC_ROLLRATE_P", "MC_PITCHRATE_P"),
    scaled("rate_p1.4", 1.4, "MC_ROLLRATE_P", "MC_PITCHRATE_P"),
)
FLIGHTS = {"learned": [], "pd": ["--policy", "pd"], "autopilot": ["--policy", "autopilot"]}



def cli(args: list[str], timeout_s: float = 1800.0) -> subprocess.CompletedProcess:
    """The real ``ddpi-mav`` CLI in a subprocess."""
    return subprocess.run([sys.executable, "-m", "ddpi_mav.cli", *map(str, args)], cwd=ROOT, capture_output=True,
                          text=True, timeout=timeout_s)


def last_line(text: str) -> str:
    lines = text.strip().splitlines()
    return lines[-1] if lines else ""


def highpass_rms_deg(t_s: np.ndarray, angle_rad: np.ndarray, keep: np.ndarray) -> float:
    """RMS (deg) of ``angle_rad`` high-passed at OSC_CUTOFF_HZ (zero phase, 100 Hz grid) over ``keep``."""
    grid = np.arange(t_s[0], t_s[-1], 0.01)
    y = np.interp(grid, t_s, angle_rad)
    sos = butter(2, OSC_CUTOFF_HZ, btype="high", fs=100.0, output="sos")
    hp = sosfiltfilt(sos, y)
    window = (grid >= t_s[keep][0]) & (grid <= t_s[keep][-1])
    return float(np.degrees(np.sqrt(np.mean(hp[window] ** 2))))


def judge(log_path: str | Path) -> dict[str, Any]:
    """A flight's figures after SETTLE_S of tracking: RMS (m), tilt RMS (deg), body-rate RMS (rad/s), roll / pitch
    RMS above 1 Hz (deg, the larger), the set-point rate (Hz, vehicle clock) and the stop reason."""
    log = read_flight_log(log_path)
    m = flight_metrics(log, SETTLE_S)
    out: dict[str, Any] = {"stop": m.stop_reason, "tracked_s": round(m.tracking_s, 2),
                           "setpoint_hz": None if m.timing is None else round(m.timing["rate_vehicle_hz"], 1)}
    series = tracking_series(log)
    if m.position_m is None or series is None or m.position_m.samples == 0:
        return out
    t0, t1 = float(series.t_boot_s[0] + SETTLE_S), float(series.t_boot_s[-1])
    att = log.topics["/vehicle/attitude"]
    t = np.asarray(att["t_boot_s"], float)
    track = (t >= series.t_boot_s[0]) & (t <= t1)  # filtered from the start of tracking, judged after SETTLE_S
    keep = t[track] >= t0
    roll, pitch = np.asarray(att["roll"], float)[track], np.asarray(att["pitch"], float)[track]
    rates = np.stack([np.asarray(att[k], float)[track][keep] for k in ("rollspeed", "pitchspeed", "yawspeed")], 1)
    tilt = np.arccos(np.clip(np.cos(roll[keep]) * np.cos(pitch[keep]), -1.0, 1.0))
    tt = t[track]
    out.update(rms_m=round(m.position_m.rms_norm, 4), max_m=round(m.position_m.max_norm, 3),
               tilt_rms_deg=round(float(np.degrees(np.sqrt(np.mean(tilt**2)))), 2),
               rate_rms_rad_s=round(float(np.sqrt(np.mean(np.sum(rates**2, axis=1)))), 3),
               osc_deg=round(max(highpass_rms_deg(tt, roll, keep), highpass_rms_deg(tt, pitch, keep)), 2))
    return out


def train_outcome(done: subprocess.CompletedProcess) -> dict[str, Any]:
    """``train``'s outcome: accepted with the closed-loop line and the horizontal gains, or its one-line reason."""
    if done.returncode != 0:
        return {"accepted": False, "reason": last_line(done.stderr)}
    lines = done.stdout.splitlines()
    radius = next((ln.split("spectral radius", 1)[1].strip() for ln in lines if "spectral radius" in ln), None)
    gains = {}
    for ln in lines:
        parts = ln.split()
        if len(parts) == 7 and parts[0] in ("u_n", "u_e", "u_d"):
            gains[parts[0]] = [float(x) for x in parts[1:]]
    k = {row: [g for g in v if abs(g) > 1e-9] for row, v in gains.items()}
    return {"accepted": True, "radius": radius, "K": k, "summary": last_line(done.stdout)}


def airframe_run(af: Airframe, sitl: Path, instances: list[int], work: Path, speed: float | None,
                 collect_s: float, fly_s: float, say=print, link_loss_s: float = LINK_LOSS_S) -> dict[str, Any]:
    """collect -> train -> the three flights on a fresh PX4 with ``af``'s parameters; every figure."""
    work.mkdir(parents=True, exist_ok=True)
    res: dict[str, Any] = {"airframe": af.name, "params": af.params, "seed": af.seed}
    t_start = time.monotonic()
    with px4_process(sitl, instances, work, speed, af.params) as px4:
        res["instance"] = px4.instance
        px4.wait_for(ARMABLE, timeout_s=180)
        collect = work / "collect.mcap"
        done = cli(["collect", "--connect", px4.url, "--inner", "autopilot", "--duration-s", collect_s,
                    "--seed", af.seed, "--link-loss-s", link_loss_s, "-o", collect, "--quiet"])
        res["collect"] = judge(collect) if collect.is_file() else {}
        if done.returncode != 0:
            res["collect"]["error"] = last_line(done.stderr)
            return res
        laws = work / "laws.json"
        res["train"] = train_outcome(cli(["train", collect, "-o", laws, "--loop", "position"]))
        say(f"{af.name}: collect {res['collect'].get('rms_m')} m, train {res['train'].get('radius') or res['train'].get('reason')}")
        res["fly"] = {}
        for who, flags in FLIGHTS.items():
            if who == "learned":
                if not res["train"]["accepted"]:
                    continue
                flags = ["--laws", laws]
            inner = [] if who == "autopilot" else ["--inner", "autopilot"]
            log = work / f"fly_{who}.mcap"
            done = cli(["fly", "--connect", px4.url, *inner, *flags, "--trajectory", "spiral", "--duration-s", fly_s,
                        "--link-loss-s", link_loss_s, "-o", log, "--quiet"])
            res["fly"][who] = judge(log) if log.is_file() else {}
            if done.returncode != 0:
                res["fly"][who]["error"] = last_line(done.stderr)
    res["flags"] = verdict(res)
    res["wall_s"] = round(time.monotonic() - t_start, 1)
    return res


def verdict(res: dict[str, Any]) -> list[str]:
    """Acceptance flags of one airframe: the learned flight's oscillation, and its RMS against the PD's / PX4's."""
    fly, flags = res.get("fly", {}), []
    learned, pd, ap = fly.get("learned", {}), fly.get("pd", {}), fly.get("autopilot", {})
    if "rms_m" not in learned:
        return ["no learned flight"]
    if learned["osc_deg"] > OSC_MAX_DEG or ("osc_deg" in pd and learned["osc_deg"] > 2 * pd["osc_deg"]):
        flags.append("OSCILLATES")
    if "rate_rms_rad_s" in pd and learned["rate_rms_rad_s"] > 2 * pd["rate_rms_rad_s"]:
        flags.append("RATES>2xPD")
    if "rms_m" in pd and learned["rms_m"] > pd["rms_m"]:
        flags.append("WORSE THAN PD")
    elif "rms_m" in pd and learned["rms_m"] > pd["rms_m"] / 3:
        flags.append(">PD/3")
    if "rms_m" in ap and learned["rms_m"] > ap["rms_m"] / 3:
        flags.append(">AUTOPILOT/3")
    return flags


def table(results: list[dict[str, Any]]) -> str:
    """One line per airframe: train outcome, RMS, tilt, body rate, oscillation and set-point rate per flight."""
    def cell(res: dict, who: str, key: str, fmt: str) -> str:
        v = res.get("fly", {}).get(who, {}).get(key)
        return format(v, fmt) if isinstance(v, (int, float)) else "-"

    head = (f"{'airframe':17s} {'train':28s} {'RMS m l/pd/ap':20s} {'tilt deg l/pd/ap':18s} "
            f"{'rate rad/s l/pd':15s} {'osc deg l/pd':13s} {'sp Hz l/pd/ap':15s} flags")
    lines = [head]
    for r in results:
        tr = r.get("train") or {}
        if tr.get("accepted"):
            kn = tr.get("K", {}).get("u_n", [])
            train = f"ok r {tr.get('radius', '?')[:22]}" if tr.get("radius") else "ok"
            train = f"ok K_n {','.join(f'{g:.1f}' for g in kn[:2])}" if kn else train
        else:
            train = "REFUSED" if tr else (r.get("error") or "collect: " + r.get("collect", {}).get("error", "?"))[:28]
        lines.append(
            f"{r['airframe']:17s} {train:28s} "
            f"{'/'.join(cell(r, w, 'rms_m', '.3f') for w in FLIGHTS):20s} "
            f"{'/'.join(cell(r, w, 'tilt_rms_deg', '.1f') for w in FLIGHTS):18s} "
            f"{'/'.join(cell(r, w, 'rate_rms_rad_s', '.2f') for w in ('learned', 'pd')):15s} "
            f"{'/'.join(cell(r, w, 'osc_deg', '.1f') for w in ('learned', 'pd')):13s} "
            f"{'/'.join(cell(r, w, 'setpoint_hz', '.0f') for w in FLIGHTS):15s} {' '.join(r.get('flags', []))}")
    refused = [(r["airframe"], r["train"]["reason"]) for r in results if r.get("train") and not r["train"]["accepted"]]
    lines += [f"  {name}: train refused: {reason}" for name, reason in refused]
    return "\n".join(lines)


def run(only: tuple[str, ...] | None = None, jobs: int = 1, speed: float | None = 1.0, collect_s: float = 60.0,
        fly_s: float = 30.0, instance: int = 1, sitl_dir: str | Path = SITL_DIR, work_dir: str | Path | None = None,
        say=lambda text: None, on_result=lambda result: None) -> list[dict[str, Any]]:
    """The sweep (or the airframes named in ``only``), ``jobs`` PX4s at a time on instances ``instance`` + k;
    ``on_result`` gets each airframe's result as it is done."""
    by_name = {af.name: af for af in SWEEP}
    unknown = set(only or ()) - set(by_name)
    if unknown:
        raise ValueError(f"unknown airframe(s) {sorted(unknown)}; --list names them")
    chosen = list(SWEEP) if only is None else [by_name[name] for name in only]  # in the order given
    with tempfile.TemporaryDirectory(prefix="px4_envelope_") as tmp:
        work = Path(work_dir or tmp)
        sitl = runnable(sitl_dir, work)
        slots: queue.Queue[int] = queue.Queue()
        for k in range(jobs):
            slots.put(k)

        def one(af: Airframe) -> dict[str, Any]:
            k = slots.get()
            try:  # this slot's instance, or if another PX4 holds it, the next one no other slot starts with
                mine = [instance + k, instance + k + jobs]
                res = airframe_run(af, sitl, mine, work / af.name, speed, collect_s, fly_s, say)
            except Exception as error:  # noqa: BLE001 - one airframe's failure is a row of the table
                res = {"airframe": af.name, "params": af.params, "error": f"{type(error).__name__}: {error}"}
            finally:
                slots.put(k)
            on_result(res)
            return res

        with ThreadPoolExecutor(max_workers=jobs) as pool:
            return list(pool.map(one, chosen))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--only", default=None, help="comma-separated airframe names (--list)")
    p.add_argument("--list", action="store_true", help="print the sweep and exit")
    p.add_argument("--jobs", type=int, default=1, help="PX4s side by side (2 at most on a 2-core machine)")
    p.add_argument("--speed", type=float, default=1.0, help="PX4's simulated-time factor (-s)")
    p.add_argument("--collect-s", type=float, default=60.0)
    p.add_argument("--fly-s", type=float, default=30.0)
    p.add_argument("--instance", type=int, default=1, help="first PX4 instance number")
    p.add_argument("--px4-sitl", default=str(SITL_DIR), help="the PX4 SITL folder (default ../shared/px4-sitl)")
    p.add_argument("--work-dir", default=None, help="keep the logs here (default: a temporary folder)")
    p.add_argument("-o", "--output", default=None, help="JSON file for the results")
    a = p.parse_args(argv)
    if a.list:
        for af in SWEEP:
            print(f"{af.name:17s} seed {af.seed}  {' '.join(f'{k}={v:g}' for k, v in af.params.items())}")
        return 0
    if not (Path(a.px4_sitl) / "run").is_file():
        print(f"px4_envelope: error: no PX4 SITL at {a.px4_sitl} (set --px4-sitl or DDPI_PX4_SITL)", file=sys.stderr)
        return 1
    only = tuple(a.only.split(",")) if a.only else None
    done: list[dict[str, Any]] = []
    command = " ".join(["python tools/px4_envelope.py", *(argv if argv is not None else sys.argv[1:])])

    lock = threading.Lock()

    def save(result: dict[str, Any]) -> None:  # after every airframe: a sweep cut short keeps what it flew
        with lock:
            _save(result)

    def _save(result: dict[str, Any]) -> None:
        done.append(result)
        print(table([result]).split("\n", 1)[1], file=sys.stderr, flush=True)
        if a.output:
            Path(a.output).write_text(json.dumps({"command": command, "speed": a.speed, "collect_s": a.collect_s,
                                                  "fly_s": a.fly_s, "airframes": done}, indent=1, default=str))
    try:
        results = run(only, a.jobs, a.speed, a.collect_s, a.fly_s, a.instance, a.px4_sitl, a.work_dir,
                      say=lambda text: print(text, file=sys.stderr, flush=True), on_result=save)
    except ValueError as error:
        print(f"px4_envelope: error: {error}", file=sys.stderr)
        return 1
    print(table(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
