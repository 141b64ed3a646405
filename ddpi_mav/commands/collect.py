"""``ddpi-mav collect``: fly the PD behaviour policy with sum-of-sines exploration and log it for training."""

from __future__ import annotations

import argparse

from ddpi_mav.offboard import options
from ddpi_mav.quad.behaviour import make_exploration

HELP = ("Fly the PD behaviour policy plus seeded sum-of-sines exploration along a reference, offboard, "
        "and log telemetry, set-points, reference and excitation to an MCAP file for `ddpi-mav train`.")

#: Exploration defaults, measured on the stub (lockstep, 20 s spiral, seeds 0-2, PD without
#: feed-forward): 20 sines of 0.35 m/s^2 in 0.5..10 rad/s = 1.1 m/s^2 RMS per axis (16x the seed's
#: 0.07) keep the RMS position error over the last 10 s at 0.18-0.20 m in both inner modes (the PD
#: alone lags the spiral by 0.12 m) with < 1 % of steps saturated; a 20 rad/s band makes the torque
#: PD saturate, 0.6 m/s^2 reaches the tilt limit. 0.02 on the torques (0.063 RMS). From a 60 s
#: torque collect, `ddpi-mav train` converges on both loops (position rank 60/60, cond 4.5e2;
#: attitude rank 33/33, cond 24).
EXPLORE_POS_AMP_M_S2 = 0.35
EXPLORE_ATT_AMP = 0.02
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
