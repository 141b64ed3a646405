"""``docs/cli.md`` from the argument parsers of ``ddpi-mav`` and ``sitl-stub``: ``python -m ddpi_mav.cli_doc > docs/cli.md``.

The page is the parsers' own text (usage, description, every option with its help, unit and default, the
former spellings still accepted); ``tests/unit/test_cli_doc.py`` fails when the committed page differs.
"""

from __future__ import annotations

import argparse
import sys

from ddpi_mav.cli import COMMANDS, _top_parser, build_parser
from sitl_stub.__main__ import build_parser as stub_parser
from sitl_stub.cli_help import HelpFormatter, aliases

#: width of the usage blocks (fixed, so the page does not depend on the terminal)
WIDTH = 100

INTRO = """# Command-line reference

Generated from the parsers by `python -m ddpi_mav.cli_doc > docs/cli.md` (a test fails when the two differ);
`ddpi-mav COMMAND --help` and `sitl-stub --help` print the same text.

Both console scripts speak one dialect:

- a list is one comma-separated token: `--start-ned-m 0,0,-3`, `--torque-max-nm 2,2,0.2`;
- a quantity's flag ends in its unit: `-s` (seconds), `-hz`, `-m`, `-m-s`, `-m-s2`, `-deg`, `-rad`, `-rad-s`,
  `-n` (newton), `-nm` (newton metre), `-kg`, `-kgm2`; a flag without a suffix is dimensionless or says its
  unit in its help (`--lambda`, 1/s; `--pos-gains`, 1/s^2 and 1/s);
- every option's help ends with its default, `(default: off)` for a switch, or `(required)`;
- a former spelling still works (hidden from `--help`, listed at the end of this page).

Exit codes of `ddpi-mav`: 0 ok, 1 an error (one line on stderr; `--verbose` shows the traceback), 2 a bad flag
(before anything connects or arms), 130 interrupted (`collect`/`fly`: Ctrl-C, stop reason `USER_ABORT`;
`record` ends normally on Ctrl-C, exit 0). `sitl-stub` exits 0 on Ctrl-C or SIGTERM and 2 on a bad flag or
configuration. What the link accepts and where it answers: [link.md](link.md); PX4 ULogs: [ulog.md](ulog.md).
"""


def _cell(text: str) -> str:
    """Text for a Markdown table cell."""
    return " ".join(text.split()).replace("|", "\\|")


def _invocation(action: argparse.Action) -> str:
    if not action.option_strings:
        return f"`{action.metavar or action.dest}`"
    *others, last = action.option_strings
    if action.nargs != 0:
        formatter = HelpFormatter("")
        last += " " + formatter._format_args(action, formatter._get_default_metavar_for_optional(action))
    return ", ".join(f"`{flag}`" for flag in [*others, last])


def _options_table(parser: argparse.ArgumentParser, actions: list[argparse.Action]) -> list[str]:
    formatter = parser._get_formatter()
    rows = [a for a in actions if a.help != argparse.SUPPRESS and not isinstance(a, argparse._HelpAction)]
    if not rows:
        return []
    kind = "option" if any(a.option_strings for a in rows) else "argument"
    lines = [f"| {kind} | meaning, unit and default |", "|---|---|"]
    lines += [f"| {_invocation(a)} | {_cell(formatter._expand_help(a))} |" for a in rows]
    return lines + [""]


def _usage(parser: argparse.ArgumentParser) -> str:
    formatter = HelpFormatter(parser.prog, width=WIDTH)
    formatter.add_usage(parser.usage, parser._actions, parser._mutually_exclusive_groups)
    return formatter.format_help().strip()


def parser_section(title: str, parser: argparse.ArgumentParser) -> list[str]:
    """The Markdown of one parser: usage, description, its option groups, the epilog."""
    lines = [f"## {title}", "", "```", _usage(parser), "```", ""]
    if parser.description:
        lines += [" ".join(parser.description.split()), ""]
    for group in parser._action_groups:
        table = _options_table(parser, group._group_actions)
        if table:
            lines += [f"### {group.title}", ""] + table
    if parser.epilog:
        lines += ["```", parser.epilog.strip(), "```", ""]
    return lines


def render() -> str:
    """The whole page."""
    parsers = {"ddpi-mav": _top_parser()}
    parsers.update({f"ddpi-mav {name}": build_parser(name)[0] for name in COMMANDS})
    parsers["sitl-stub"] = stub_parser()
    lines = [INTRO]
    for title, parser in parsers.items():
        lines += parser_section(title, parser)
    lines += ["## Former spellings", "", "Still accepted, hidden from `--help`; the former space-separated lists "
              "of `sitl-stub` (`--inertia-kgm2 1 2 3`, `--wind-ned-m-s`, `--home`, `--max-torque-nm`) too.", "",
              "| command | former | current |", "|---|---|---|"]
    for title, parser in parsers.items():
        lines += [f"| `{title}` | `{old}` | `{new}` |" for old, new in aliases(parser)]
    return "\n".join(lines) + "\n"


def main() -> int:
    sys.stdout.write(render())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
