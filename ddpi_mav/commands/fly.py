"""``ddpi-mav fly``: fly learned laws (``--laws``), the PD baseline (``--policy pd``) or the autopilot's own
position controller (``--policy autopilot``) offboard, no exploration."""

from __future__ import annotations

import argparse
import sys

from ddpi_mav.offboard import options
from ddpi_mav.offboard.position_target import AUTOPILOT_SETPOINTS, AutopilotPolicy
from ddpi_mav.quad.behaviour import Exploration, LearnedPolicy

HELP = ("Fly learned control laws (laws.json from `ddpi-mav train`), the PD baseline or the autopilot's own "
        "position controller along a reference, offboard, without exploration, and log the flight to an MCAP file.")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    which = parser.add_mutually_exclusive_group(required=True)
    which.add_argument("--laws", metavar="LAWS.json", help="learned laws; a loop without a law flies the PD (required: --laws or --policy)")
    which.add_argument("--policy", choices=("pd", "autopilot"),
                       help="pd: the PD behaviour policy (the baseline); autopilot: stream the reference as "
                            "SET_POSITION_TARGET_LOCAL_NED and let the autopilot's position controller track it "
                            "(required: --laws or --policy)")
    options.add_flight_arguments(parser, default_duration_s=30.0)
    options.add_pd_arguments(parser)
    parser.add_argument("--autopilot-setpoint", choices=AUTOPILOT_SETPOINTS, default="pva",
                        help="--policy autopilot: send position, velocity and acceleration (pva, default) or "
                             "position and velocity only (pv); yaw from the reference either way")


def run(args: argparse.Namespace) -> int:
    if args.policy == "autopilot" and args.inner == "torque":  # a usage error, before anything connects
        print("ddpi-mav fly: error: --policy autopilot streams position targets; --inner torque does not apply "
              "(see --help)", file=sys.stderr)
        return 2
    laws = None
    if args.laws is not None:
        from ddpi_mav.learn.laws import ControlLaws

        laws = ControlLaws.load(args.laws)  # LawsFormatError (exit 1) before connecting
    default_hover = args.hover_thrust

    def policy_for(param_hover: float | None):
        hover = default_hover if default_hover is not None else (param_hover if param_hover else 0.5)
        if args.policy == "autopilot":
            return AutopilotPolicy(args.autopilot_setpoint, hover)
        pd = options.pd_policy_from_args(args, hover)
        return pd if laws is None else LearnedPolicy(laws, fallback=pd)

    policy = "learned" if laws is not None else args.policy
    meta = {"command": "fly", "laws": args.laws or "", "policy": policy}
    return options.run_flight(args, policy_for, Exploration(), meta)

