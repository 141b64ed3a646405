"""``ddpi-mav demo``: the whole pipeline on the embedded stub (collect -> train -> fly -> report)."""

from __future__ import annotations

import argparse

HELP = ("Start the simulated quadrotor in-process, collect a flight on the spiral with the PD behaviour policy plus "
        "exploration, train the position and attitude laws, fly the learned laws and the PD baseline, write the "
        "report (figures, report.md, metrics.json) and print a summary. Under 3 minutes on 2 cores; --quick under 1.")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from ddpi_mav.demo import STUB_MODES
    from ddpi_mav.offboard.options import positive as _positive

    parser.add_argument("-o", "--output", default="out", metavar="OUT", help="output folder (default: out/)")
    parser.add_argument("--quick", action="store_true", help="shorter flights (30 s collect, 15 s flights), for CI")
    parser.add_argument("--collect-s", type=_positive, default=None, metavar="S", help="collect duration, vehicle s (default: 60; --quick: 30)")
    parser.add_argument("--fly-s", type=_positive, default=None, metavar="S", help="each flight's duration, vehicle s (default: 30; --quick: 15)")
    parser.add_argument("--speed", type=_positive, default=None,
                        metavar="F",
                        help="accelerated stub time, a factor: F x wall time (default: lockstep, as fast as the loop closes)")
    parser.add_argument("--inner", choices=("torque", "autopilot", "both"), default=None,
                        help="inner loop of the learned/PD flights: torque (both learned loops fly), autopilot (the "
                             "position law on the autopilot's attitude controller) or both (default; --quick: torque)")
    parser.add_argument("--stub", choices=STUB_MODES, default="thread",
                        help="run the stub in a thread of this process (default) or as a child process")
    parser.add_argument("--seed", type=int, default=0, metavar="N", help="seed of the stub and the exploration, an integer")


def run(args: argparse.Namespace) -> int:
    from ddpi_mav.demo import DemoPlan, print_summary, run_demo

    inners = None if args.inner is None else ("torque", "autopilot") if args.inner == "both" else (args.inner,)
    plan = DemoPlan.standard(args.output, args.quick, collect_s=args.collect_s, fly_s=args.fly_s, speed=args.speed,
                             inners=inners, stub=args.stub, seed=args.seed)
    print_summary(run_demo(plan))
    return 0
