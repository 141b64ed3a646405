"""``ddpi-mav inspect``: topics, counts, rates, duration, time gaps, loss and metadata of a flight log (MCAP or ULog)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ddpi_mav.flightlog import load_flight_log
from ddpi_mav.flightlog.summary import format_summary, log_summary

HELP = "summarise a flight log: the companion's MCAP log or PX4's ULog (.ulg, every topic it logged)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("log", type=Path, metavar="FILE", help="flight log to inspect (.mcap or .ulg, told apart by content)")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")


def run(args: argparse.Namespace) -> int:
    summary = log_summary(load_flight_log(args.log, all_topics=True))
    print(json.dumps(summary, indent=2, default=str) if args.json else format_summary(summary))
    return 0
