"""``ddpi-mav train``: flight logs -> position and attitude laws (``laws.json``), model-free.

A thin handler: the flags, the printing and a call to :func:`ddpi_mav.training.pipeline.train_laws`
(the pipeline; in-process users call it directly). A loop the logs cannot support is reported
with an error naming the loop and what is missing, its law is ``null``, and the other loop still
trains; the command fails (exit 1) only when no requested loop could be trained.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

import numpy as np

from ddpi_mav.errors import ConfigError, DdpiError
from ddpi_mav.quad import loop_settings
from ddpi_mav.training.pipeline import train_laws
from sitl_stub.cli_help import format_value

HELP = ("Learn the position and attitude tracking laws from flight logs (data-driven policy iteration, "
        "no vehicle model) and write them to a laws.json file.")

EPILOG = """defaults (--seed-settings: the seed's Q_e = 100 I6, R = I3, lambda = 0.01 and a joint attitude loop):
  position  the seed's Q_e = 100 I6, R = I3, lambda = 0.01, with u_p in m/s^2 (the thrust gain and hover thrust
            are estimated from the logged velocities): gains [9.95, 10.94], poles -1.0 and -9.9 rad/s. A stiffer
            law tracks closer (--qe position:2500,100: gains [50, 14.1], poles -5.0, -9.1; 5x less spiral error)
            but needs more iterations from the PD behaviour policy (8 instead of 6).
  attitude  learned per axis (roll, pitch, yaw separately), Q_e = diag(300, 0.3) per axis, R = I3, lambda = 0.01:
            roll/pitch poles near -40 rad/s on the stub, fit for a 100-250 Hz torque stream and faster than the
            position loop. The seed's Q_e = 100 I puts poles near -1 and -980 rad/s here (an inner loop slower
            than the outer one and too fast to sample), and the joint 12-state fit is corrupted through the yaw
            axis (10x less torque authority, Euler-rate coupling): on the stub's logs it does not converge.
  windows 10 ms; stop at a relative actor weight change < 1e-5. Reference positions are not in the bases
  (translation invariance); reference variables constant on the data (yaw_d, a constant climb rate) are dropped.
autopilot path: on --inner autopilot logs with a slow attitude loop (realised acceleration > 80 ms behind the commanded)
  the position loop learns from the commanded input with the inner loop's state, dead time estimated from the data
  (docs/autopilot_loop.md); --position-input realised forces the double-integrator formulation.
data: the attitude loop needs an --inner torque log with small position exploration (position exploration drives
  the attitude reference with accelerations the critic cannot represent): `collect --inner torque` with its default
  exploration (0.02 m/s^2 and 0.004 per sine) trains both loops; --inner autopilot logs train the position loop.
noisy sensors: --smooth-hz 5 low-passes the measured states (zero phase, per segment) before training; off by
  default (on noise-free 15 s logs it costs position gain accuracy, 9e-4 -> 1.6e-2). With the stub's noise
  (2 mm, 1 cm/s, 1 mrad, 5 mrad/s) it trains the position loop from logs with --explore-pos-amp-m-s2 0.35
  (none do without)."""


def _number(text: str, zero_ok: bool) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (np.isfinite(value) and (value >= 0 if zero_ok else value > 0)):
        raise argparse.ArgumentTypeError(f"must be {'>=' if zero_ok else '>'} 0, got {text}")
    return value


def _positive(text: str) -> float:
    return _number(text, zero_ok=False)


def _non_negative(text: str) -> float:
    return _number(text, zero_ok=True)


def _degree(text: str) -> int:
    if not text.isdigit() or not 1 <= int(text) <= 4:
        raise argparse.ArgumentTypeError(f"degree must be an integer 1..4, got {text!r}")
    return int(text)


def _per_loop(parse_value, name: str):
    """``[LOOP:]VALUE``: a value for one loop (``position:2500,100``) or for both."""
    def parse(text: str) -> tuple[str | None, Any]:
        loop, _, rest = text.rpartition(":")
        if loop and loop not in loop_settings.LOOPS:
            raise argparse.ArgumentTypeError(f"{name}: unknown loop {loop!r} (position or attitude)")
        try:
            return (loop or None), parse_value(rest)
        except (ConfigError, argparse.ArgumentTypeError) as error:
            raise argparse.ArgumentTypeError(str(error)) from None
    parse.__name__ = name
    return parse


def _default(field: str) -> str:
    """``default: position 0.01, attitude 0.01`` (one value when the loops agree), from :data:`loop_settings.DEFAULTS`."""
    values = {loop: _compact(getattr(s, field)) for loop, s in loop_settings.DEFAULTS.items()}
    if len(set(values.values())) == 1:
        return f"default: {next(iter(values.values()))}"
    return "default: " + ", ".join(f"{loop} {v}" for loop, v in values.items())


def _compact(value: Any) -> str:
    """A diagonal as ``--qe``/``--r`` take it (``100`` for 100 I, ``300,0.3`` per axis); a degree list by its top."""
    if isinstance(value, tuple):
        for n in (1, 2):
            if len(value) % n == 0 and value == value[:n] * (len(value) // n):
                return format_value(value[:n])
        return format_value(value)
    return format_value(value)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.epilog = EPILOG
    parser.add_argument("logs", nargs="+", metavar="LOG",
                        help="flight logs (collect); several combine. A PX4 ULog (.ulg) is merged with the MCAP log "
                             "of the same flight given with it (clocks aligned on the attitude)")
    parser.add_argument("-o", "--output", required=True, metavar="laws.json", help="laws file to write")
    parser.add_argument("--loop", choices=("position", "attitude", "both"), default="both", help="the loops to learn")
    g = parser.add_argument_group("cost and approximators: override the defaults (below); [LOOP:] limits a value to "
                                  "one loop")
    g.add_argument("--lambda", dest="discount", action="append", type=_per_loop(_non_negative, "--lambda"), default=[],
                   metavar="[LOOP:]L", help=f"discount lambda, 1/s ({_default('discount')})")
    g.add_argument("--qe", action="append", type=_per_loop(lambda t: loop_settings.diagonal(t, 6, "--qe"), "--qe"), default=[],
                   metavar="[LOOP:]Q", help="cost weights of the tracking error, the Q_e diagonal: one value (Q I6), 'value,rate' "
                        f"per axis, or six values ({_default('Q_e')})")
    g.add_argument("--r", action="append", type=_per_loop(lambda t: loop_settings.diagonal(t, 3, "--r"), "--r"), default=[],
                   metavar="[LOOP:]R", help=f"cost weights of the input, the R diagonal: one or three values ({_default('R')})")
    g.add_argument("--critic-degree", type=_degree, default=None, metavar="D",
                   help=f"critic polynomial degrees 2..D, an integer 1..4 ({_default('critic_degrees')})")
    g.add_argument("--actor-degree", type=_degree, default=None, metavar="D",
                   help=f"actor polynomial degrees 1..D, an integer 1..4 ({_default('actor_degrees')})")
    g.add_argument("--window-s", type=_positive, default=None, metavar="T",
                   help=f"integration window, s ({_default('window_s')}; the auto estimator on the commanded formulation: "
                        f"{loop_settings.DEFAULTS['position'].commanded_window_s:g})")
    g.add_argument("--smooth-hz", action="append", type=_per_loop(_non_negative, "--smooth-hz"), default=[],
                   metavar="[LOOP:]F", help="zero-phase low-pass of the measured states at F Hz before training, Hz (0 = off; "
                                           f"{_default('smooth_hz')})")
    g.add_argument("--estimator", choices=("auto", "ols", "iv"), default=None,
                   help="auto (default): instrumental variables on 0.2 s windows for the commanded formulation, least "
                        "squares elsewhere; ols; or iv (instruments per --instruments)")
    g.add_argument("--instruments", choices=("exogenous", "lagged"), default=None,
                   help="iv: proxies from the logged exploration (default; lagged windows if the log has none) or "
                        "lagged windows of the estimates")
    g.add_argument("--stride-s", type=_positive, default=None, metavar="S",
                   help="spacing of window starts, s (default: the window, no overlap; the auto estimator on the "
                        f"commanded formulation: {loop_settings.DEFAULTS['position'].commanded_stride_s:g})")
    g.add_argument("--iv-lag-s", type=_positive, default=None, metavar="S",
                   help="iv: gap before the instrument window, s (default: one sample interval)")
    g.add_argument("--position-input", choices=("auto", "commanded", "realised"), default=None,
                   help="autopilot logs: learn from the commanded input with the inner loop's state, or from the realised "
                        "input (double integrator); auto (default) by the measured inner-loop lag (docs/autopilot_loop.md)")
    g.add_argument("--kinematic-hz", type=_non_negative, default=None, metavar="F",
                   help="autopilot path: make the velocity consistent with the position below F Hz (default: 0.5; 0 = off)")
    g.add_argument("--consistent-data", choices=("auto", "on", "off"), default=None,
                   help="commanded formulation: make the data consistent (errors integrated from the realised acceleration, "
                        "horizontal data high-passed); auto (default): when the exploration is smaller than the estimates' "
                        "inconsistency or lies wholly above the high-pass (docs/autopilot_loop.md section 6)")
    g.add_argument("--observer-rad-s", type=_non_negative, default=None, metavar="W",
                   help="consistent data: follow the estimates below W rad/s (default: 0.2)")
    g.add_argument("--highpass-rad-s", type=_non_negative, default=None, metavar="W",
                   help="consistent data: zero-phase high-pass of the horizontal data at W rad/s (default: 1; 0 = off; no "
                        "constant input is then learned on north and east)")
    g.add_argument("--pool-horizontal", choices=("auto", "off"), default=None,
                   help="commanded formulation: learn one law for north and east from both axes' data; auto (default): "
                        "when their inner loops are alike, their costs equal and the data high-passed "
                        "(docs/autopilot_loop.md section 12)")
    g.add_argument("--seed-settings", action="store_true",
                   help="start from the seed's settings (Q_e = 100 I, R = I, lambda = 0.01, joint attitude loop)")
    g.add_argument("--attitude-structure", choices=("per-axis", "joint"), default=None,
                   help="learn roll/pitch/yaw separately (default) or as one 12-state problem (the seed)")
    parser.add_argument("--compare-stub", nargs="?", const=True, default=None, metavar="STUB.toml",
                        help="compare the learned feedback gains with the discounted-ARE gains of the stub's true model "
                        "(autopilot-path logs: the px4 profile's inner loop projected onto 2 states, "
                        "docs/autopilot_loop.md section 3); without a file: the stub's default vehicle "
                        "(default: no comparison)")
    parser.add_argument("--allow-truncated", action="store_true", help="train on the recovered part of truncated logs")
    parser.add_argument("--keep-unconverged", action="store_true",
                        help="write a loop whose policy iteration did not converge (marked converged: false)")


def settings_from_args(args: argparse.Namespace) -> dict[str, loop_settings.LoopSettings]:
    """Per-loop settings: the defaults (or the seed's), then the flags (later flags win)."""
    base = loop_settings.SEED if args.seed_settings else loop_settings.DEFAULTS
    out = {}
    for loop, s in base.items():
        pick = lambda values: next((v for where, v in reversed(values) if where in (None, loop)), None)  # noqa: E731
        crit = None if args.critic_degree is None else tuple(range(2, args.critic_degree + 1)) or (2,)
        act = None if args.actor_degree is None else tuple(range(1, args.actor_degree + 1))
        per_axis = None if args.attitude_structure is None else args.attitude_structure == "per-axis"
        out[loop] = loop_settings.settings_with(s, Q_e=pick(args.qe), R=pick(args.r), discount=pick(args.discount),
                                        critic_degrees=crit, actor_degrees=act, window_s=args.window_s,
                                        smooth_hz=pick(args.smooth_hz), estimator=args.estimator, stride_s=args.stride_s,
                                        iv_lag_s=args.iv_lag_s, kinematic_hz=args.kinematic_hz,
                                        consistent_data=args.consistent_data, observer_rad_s=args.observer_rad_s,
                                        highpass_rad_s=args.highpass_rad_s, pool_horizontal=args.pool_horizontal,
                                        instruments=args.instruments,
                                        position_input=args.position_input,
                                        per_axis=per_axis if loop == "attitude" else None,
                                        keep_unconverged=True if args.keep_unconverged else None)
    return out


def run(args: argparse.Namespace) -> int:
    wanted = loop_settings.LOOPS if args.loop == "both" else (args.loop,)
    laws, report = train_laws(args.logs, wanted, settings_from_args(args), args.compare_stub, args.allow_truncated,
                              out=sys.stdout)
    try:
        laws.save(args.output)
    except OSError as error:
        raise DdpiError(f"cannot write {args.output}: {error.strerror or error}") from None
    for rep in report.loops.values():
        if rep.error:
            print(f"ddpi-mav train: warning: {rep.error}", file=sys.stderr)
    done = ", ".join(f"{r.loop} ({r.iterations} it{'' if r.converged else ', not converged'})"
                     for r in report.loops.values() if r.law is not None)
    print(f"wrote {args.output}: {done}")
    return 0
