"""``ddpi-mav inspect``: topics, counts, rates, duration, time gaps, loss and metadata of a flight log."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ddpi_mav.flightlog.reader import read_flight_log
from ddpi_mav.flightlog.summary import format_summary, log_summary

HELP = "summarise an MCAP flight log"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("log", type=Path, metavar="FILE.mcap", help="flight log to inspect")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")


def run(args: argparse.Namespace) -> int:
    summary = log_summary(read_flight_log(args.log))
    print(json.dumps(summary, indent=2, default=str) if args.json else format_summary(summary))
    return 0
