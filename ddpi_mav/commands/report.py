"""``ddpi-mav report``: figures (PNG), ``report.md`` and ``metrics.json`` from a flight log."""

from __future__ import annotations

import argparse
import math

from ddpi_mav.report.metrics import DEFAULT_SETTLE_S

HELP = ("Tracking errors per axis (position, attitude), the 3D trajectory against the reference, loop timing, "
        "policy-iteration convergence (--laws) and a learned-vs-baseline comparison (--baseline), from MCAP "
        "flight logs or PX4 ULogs (.ulg: also PX4's modes, its attitude loop against its set-points and, in SITL, "
        "the estimate against ground truth): writes DIR/report.md, DIR/metrics.json and DIR/*.png.")


def settle_time(text: str) -> float:
    """A settle time in seconds (>= 0)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value) or value < 0:
        raise argparse.ArgumentTypeError(f"must be a finite number >= 0, got {text}")
    return value


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("flight", metavar="FLIGHT", help="flight log (.mcap from collect, fly or record; or a PX4 .ulg)")
    parser.add_argument("--baseline", metavar="OTHER.mcap", help="a second flight to compare against, e.g. the PD (default: none)")
    parser.add_argument("--laws", metavar="LAWS.json", help="laws file: adds the convergence figure and table (default: none)")
    parser.add_argument("-o", "--output", required=True, metavar="DIR", help="report folder, created if missing")
    parser.add_argument("--settle-s", type=settle_time, default=DEFAULT_SETTLE_S, metavar="S",
                        help="tracking time excluded from RMS/max, vehicle s")
    parser.add_argument("--labels", nargs=2, metavar=("FLIGHT", "BASELINE"), default=None,
                        help="names in tables and legends (default: from the logs' metadata)")


def run(args: argparse.Namespace) -> int:
    from ddpi_mav.report.report import write_report

    result = write_report(args.flight, args.output, baseline=args.baseline, laws=args.laws,
                          settle_s=args.settle_s, labels=tuple(args.labels) if args.labels else None)
    flight = result.metrics["flight"]
    pos = flight.get("position_m")
    if pos:
        print(f"{flight['label']}: RMS position error after {args.settle_s:g} s {_mm(pos['rms_norm'])}, "
              f"max {_mm(pos['max_norm'])}")
    base = result.metrics.get("baseline")
    if base and base.get("position_m"):
        print(f"{base['label']}: RMS position error after {args.settle_s:g} s {_mm(base['position_m']['rms_norm'])}, "
              f"max {_mm(base['position_m']['max_norm'])}")
    for note in flight.get("notes", []):
        print(f"note: {note}")
    if "px4" in result.metrics:
        from ddpi_mav.report.px4 import px4_markdown

        for line in px4_markdown(result.metrics["px4"])[3:]:
            print(line)
    print(f"report: {result.report_md} ({len(result.figures)} figures, metrics in {result.metrics_json.name})")
    return 0


def _mm(value_m: float | None) -> str:
    return "n/a" if value_m is None else f"{value_m * 1e3:.3g} mm"
