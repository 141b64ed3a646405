"""``ddpi-mav collect``: fly the PD behaviour policy with sum-of-sines exploration and log it for training."""

from __future__ import annotations

import argparse
from dataclasses import dataclass

from ddpi_mav.offboard import options
from ddpi_mav.quad.behaviour import make_exploration
from sitl_stub.cli_help import add_alias

HELP = ("Fly the PD behaviour policy plus seeded sum-of-sines exploration along a reference, offboard, "
        "and log telemetry, set-points, reference and excitation to an MCAP file for `ddpi-mav train`.")


@dataclass(frozen=True)
class ExplorationDefaults:
    """``sum_{m=1}^{count} pos_amp sin(w_m t)`` per axis on u_p (m/s^2), ``w_m ~ U(band_rad_s)``; ``down_amp`` on the
    down axis (None: ``pos_amp``); ``att_amp`` on the torques (normalised, ``--inner torque`` only)."""

    pos_amp_m_s2: float
    count: int
    band_rad_s: tuple[float, float]
    att_amp: float = 0.0
    down_amp_m_s2: float | None = None

    def rms_m_s2(self) -> float:
        """Expected RMS of the position exploration per axis, ``pos_amp sqrt(count / 2)`` (m/s^2)."""
        return self.pos_amp_m_s2 * (self.count / 2.0) ** 0.5


#: ``--inner torque`` (and the demo), measured on the ideal stub (lockstep, spiral, PD without feed-forward):
#: 20 sines of 0.02 m/s^2 on u_p (0.063 RMS) in 0.5..10 rad/s (a band the loops respond to, unlike the seed's
#: +-100 rad/s) and 0.004 on the torques: from one 60 s collect `ddpi-mav train` learns the position loop in 6
#: iterations within 4e-4 of the discounted-ARE gains and the attitude loop in 10 iterations within 5e-3.
#: Larger position exploration (0.35 m/s^2) also identifies the position loop, but it drives the attitude
#: reference with accelerations the attitude critic cannot represent and the attitude law comes out wrong.
TORQUE = ExplorationDefaults(pos_amp_m_s2=0.02, count=20, band_rad_s=(0.5, 10.0), att_amp=0.004)
#: ``--inner autopilot`` (what a PX4 user flies): the position loop is learned through the autopilot's
#: attitude loop (docs/autopilot_loop.md) from EKF-like estimates whose slow errors (velocity 0.15-0.35 m/s,
#: attitude 1-3 deg) are ~5x TORQUE's exploration. 20 sines of 0.2 m/s^2 (0.63 m/s^2 RMS per axis; on the
#: px4 profile tilt RMS ~9 deg, max ~25 deg: inside PX4's 45 deg and the companion's 35 deg default) in
#: 1..7 rad/s: above the spiral (0.5 rad/s) and the estimate errors' band, below the attitude loop
#: (~11 rad/s), where the learner's 2-state inner model fits it best (docs/autopilot_loop.md section 8). The down
#: axis keeps TORQUE's 0.02 m/s^2: its exploration moves the thrust, and the horizontal acceleration is thrust x tilt,
#: so 0.63 m/s^2 RMS on it (6.4 % of the hover thrust) makes the attitude loop's response time-varying
#: (docs/autopilot_loop.md section 10).
AUTOPILOT = ExplorationDefaults(pos_amp_m_s2=0.2, count=20, band_rad_s=(1.0, 7.0), down_amp_m_s2=0.02)
DEFAULTS = {"torque": TORQUE, "autopilot": AUTOPILOT}
#: the torque path's values under their former names (the demo and tests use them)
EXPLORE_POS_AMP_M_S2 = TORQUE.pos_amp_m_s2
EXPLORE_ATT_AMP = TORQUE.att_amp
EXPLORE_COUNT = TORQUE.count
EXPLORE_BAND_RAD_S = TORQUE.band_rad_s


def _by_inner(attr: str) -> str:
    return ", ".join(f"{inner} {getattr(d, attr)}" for inner, d in DEFAULTS.items())


def add_arguments(parser: argparse.ArgumentParser) -> None:
    options.add_flight_arguments(parser, default_duration_s=60.0)
    options.add_pd_arguments(parser)
    g = parser.add_argument_group("exploration: sum_{m=1}^{count} amp sin(w_m t), w_m ~ U(band), per axis "
                                  "(defaults depend on --inner)")
    pos = g.add_argument("--explore-pos-amp-m-s2", dest="explore_pos_amp", type=options.non_negative, default=None,
                         metavar="A", help=f"per-sine amplitude on u_p, m/s^2 (default: {_by_inner('pos_amp_m_s2')})")
    add_alias(g, "--explore-pos-amp", pos)
    down = g.add_argument(
        "--explore-down-amp-m-s2", dest="explore_down_amp", type=options.non_negative, default=None, metavar="A",
        help="per-sine amplitude on the down axis of u_p, m/s^2 (default: "
             + ", ".join(f"{i} {'as --explore-pos-amp-m-s2' if d.down_amp_m_s2 is None else d.down_amp_m_s2}"
                         for i, d in DEFAULTS.items()) + "; as --explore-pos-amp-m-s2 when that is given. The "
             "down axis moves the thrust, which modulates the horizontal response through the attitude loop)")
    add_alias(g, "--explore-down-amp", down)
    g.add_argument("--explore-att-amp", type=options.non_negative, default=TORQUE.att_amp, metavar="A",
                   help="per-sine amplitude on the torques (--inner torque), normalised torque")
    g.add_argument("--explore-count", type=int, default=None, metavar="N",
                   help=f"sines per axis, an integer (default: {_by_inner('count')})")
    g.add_argument("--explore-band-rad-s", type=options.floats(2), default=None, metavar="LO,HI",
                   help="band of the frequencies, rad/s (default: "
                        + ", ".join(f"{i} {d.band_rad_s[0]:g},{d.band_rad_s[1]:g}" for i, d in DEFAULTS.items()) + ")")
    g.add_argument("--seed", type=int, default=0, metavar="N", help="seed of the exploration frequencies, an integer")


def exploration_from_args(args: argparse.Namespace):
    """The exploration of ``args``: flags given override the defaults of ``args.inner``."""
    d = DEFAULTS[args.inner]
    pick = (lambda value, default: default if value is None else value)  # noqa: E731
    pos_amp = pick(args.explore_pos_amp, d.pos_amp_m_s2)
    down_amp = d.down_amp_m_s2 if args.explore_pos_amp is None else None  # a given --explore-pos-amp-m-s2: every axis
    return make_exploration(pos_amp, args.explore_att_amp, pick(args.explore_count, d.count),
                            tuple(pick(args.explore_band_rad_s, d.band_rad_s)), args.seed,
                            down_amp=pick(args.explore_down_amp, down_amp))


def run(args: argparse.Namespace) -> int:
    exploration = exploration_from_args(args)
    default_hover = args.hover_thrust

    def policy_for(param_hover: float | None):
        hover = default_hover if default_hover is not None else (param_hover if param_hover else 0.5)
        return options.pd_policy_from_args(args, hover)

    return options.run_flight(args, policy_for, exploration, {"command": "collect"})
