"""``ddpi-mav fly``: fly learned laws (``--laws``) or the PD baseline (``--policy pd``) offboard, no exploration."""

from __future__ import annotations

import argparse

from ddpi_mav.offboard import options
from ddpi_mav.quad.behaviour import Exploration, LearnedPolicy

HELP = ("Fly learned control laws (laws.json from `ddpi-mav train`) or the PD baseline along a reference, "
        "offboard, without exploration, and log the flight to an MCAP file.")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    which = parser.add_mutually_exclusive_group(required=True)
    which.add_argument("--laws", metavar="LAWS.json", help="learned laws; a loop without a law flies the PD")
    which.add_argument("--policy", choices=("pd",), help="fly the PD behaviour policy (the baseline)")
    options.add_flight_arguments(parser, default_duration_s=30.0)
    options.add_pd_arguments(parser)


def run(args: argparse.Namespace) -> int:
    laws = None
    if args.laws is not None:
        from ddpi_mav.learn.laws import ControlLaws

        laws = ControlLaws.load(args.laws)  # LawsFormatError (exit 1) before connecting
    default_hover = args.hover_thrust

    def policy_for(param_hover: float | None):
        hover = default_hover if default_hover is not None else (param_hover if param_hover else 0.5)
        pd = options.pd_policy_from_args(args, hover)
        return pd if laws is None else LearnedPolicy(laws, fallback=pd)

    meta = {"command": "fly", "laws": args.laws or ""}
    return options.run_flight(args, policy_for, Exploration(), meta)
