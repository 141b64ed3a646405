"""``ddpi-mav`` command line: one thin handler module per subcommand.

Each subcommand lives in ``ddpi_mav/commands/<name>.py`` and exposes
``HELP: str``, ``add_arguments(parser) -> None`` and ``run(args) -> int``.
Only the chosen subcommand's module is imported, so start-up stays fast.

Exit codes: 0 ok, 1 a :class:`~ddpi_mav.errors.DdpiError` (one line on stderr), 2 usage.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from ddpi_mav import __version__
from ddpi_mav.errors import DdpiError
from sitl_stub.cli_help import make_parser

#: subcommand name -> (module, one-line help shown by ``ddpi-mav --help``)
COMMANDS: dict[str, tuple[str, str]] = {
    "record": ("ddpi_mav.commands.record", "record telemetry from a vehicle into an MCAP log"),
    "inspect": ("ddpi_mav.commands.inspect", "summarise a flight log (MCAP or PX4 ULog)"),
    "collect": ("ddpi_mav.commands.collect", "fly the behaviour policy with exploration and log it"),
    "train": ("ddpi_mav.commands.train", "learn position/attitude laws from flight logs"),
    "fly": ("ddpi_mav.commands.fly", "fly learned laws, the PD baseline or the autopilot's controller"),
    "report": ("ddpi_mav.commands.report", "figures and metrics from a flight log"),
    "example": ("ddpi_mav.commands.example", "reproduce the seed paper's linear / nonlinear examples"),
    "demo": ("ddpi_mav.commands.demo", "collect -> train -> fly -> report on the embedded stub"),
}


def _top_parser() -> argparse.ArgumentParser:
    parser = make_parser("ddpi-mav", "Data-driven policy iteration for PX4-style quadrotors over MAVLink.",
                         epilog="commands (ddpi-mav COMMAND --help for its flags):\n"
                         + "\n".join(f"  {n:<9} {h}" for n, (_, h) in COMMANDS.items()))
    parser.add_argument("--version", action="version", version=f"ddpi-mav {__version__}")
    parser.add_argument("--verbose", action="store_true", help="show tracebacks on errors")
    parser.add_argument("command", choices=list(COMMANDS), metavar="COMMAND", help="one of the commands below")
    return parser


def build_parser(name: str) -> tuple[argparse.ArgumentParser, object]:
    """The argument parser of one subcommand and its handler module."""
    module = importlib.import_module(COMMANDS[name][0])
    parser = make_parser(f"ddpi-mav {name}", module.HELP)
    parser.add_argument("--verbose", action="store_true", help="show tracebacks on errors")
    module.add_arguments(parser)
    return parser, module


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the process exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    verbose = "--verbose" in argv
    top_args = [a for a in argv if a != "--verbose"]
    if not top_args or top_args[0].startswith("-"):
        _top_parser().parse_args(argv)  # prints help/version or a usage error (exit 0/2)
        return 2
    name, rest = top_args[0], top_args[1:]
    if name not in COMMANDS:
        _top_parser().parse_args([name])  # usage error, exit 2
        return 2
    try:
        parser, module = build_parser(name)
        args = parser.parse_args(rest + (["--verbose"] if verbose else []))
        return int(module.run(args) or 0)
    except DdpiError as error:
        if verbose:
            raise
        print(f"ddpi-mav {name}: error: {error}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"ddpi-mav {name}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
