"""``ddpi-mav collect``: fly the PD behaviour policy with sum-of-sines exploration and log it for training."""

from __future__ import annotations

import argparse

from ddpi_mav.offboard import options
from ddpi_mav.quad.behaviour import make_exploration

HELP = ("Fly the PD behaviour policy plus seeded sum-of-sines exploration along a reference, offboard, "
        "and log telemetry, set-points, reference and excitation to an MCAP file for `ddpi-mav train`.")

#: Exploration defaults, measured on the stub (lockstep, spiral, PD without feed-forward), as
#: sum_{m=1}^{20} amp sin(w_m t) per axis with w_m in 0.5..10 rad/s (a band the loops respond
#: to, unlike the seed's +-100 rad/s). 0.02 m/s^2 on u_p (0.063 RMS) and 0.004 on the torques:
#: from one 60 s collect `ddpi-mav train` learns the position loop in 6 iterations within 4e-4 of
#: the discounted-ARE gains (either inner mode) and, from a torque collect, the attitude loop in
#: 10 iterations within 5e-3. Larger position exploration (0.35 m/s^2, 16x the seed's RMS) also
#: identifies the position loop, but it drives the attitude reference with accelerations the
#: attitude critic cannot represent and the attitude law comes out wrong (refused by `train`).
EXPLORE_POS_AMP_M_S2 = 0.02
EXPLORE_ATT_AMP = 0.004
EXPLORE_COUNT = 20
EXPLORE_BAND_RAD_S = (0.5, 10.0)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    options.add_flight_arguments(parser, default_duration_s=60.0)
    options.add_pd_arguments(parser)
    g = parser.add_argument_group("exploration: sum_{m=1}^{count} amp sin(w_m t), w_m ~ U(band), per axis")
    g.add_argument("--explore-pos-amp", type=options.non_negative, default=EXPLORE_POS_AMP_M_S2,
                   help=f"per-sine amplitude on u_p, m/s^2 (default {EXPLORE_POS_AMP_M_S2})")
    g.add_argument("--explore-att-amp", type=options.non_negative, default=EXPLORE_ATT_AMP,
                   help=f"per-sine amplitude on the torques (--inner torque), normalised (default {EXPLORE_ATT_AMP})")
    g.add_argument("--explore-count", type=int, default=EXPLORE_COUNT, help="sines per axis")
    g.add_argument("--explore-band-rad-s", type=options.floats(2), default=EXPLORE_BAND_RAD_S, metavar="LO,HI")
    g.add_argument("--seed", type=int, default=0, help="seed of the exploration frequencies")


def run(args: argparse.Namespace) -> int:
    exploration = make_exploration(args.explore_pos_amp, args.explore_att_amp, args.explore_count,
                                   tuple(args.explore_band_rad_s), args.seed)
    default_hover = args.hover_thrust

    def policy_for(param_hover: float | None):
        hover = default_hover if default_hover is not None else (param_hover if param_hover else 0.5)
        return options.pd_policy_from_args(args, hover)

    return options.run_flight(args, policy_for, exploration, {"command": "collect"})
