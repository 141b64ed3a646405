"""The command-line dialect of ``sitl-stub`` and ``ddpi-mav``: list syntax, defaults in ``--help``, former spellings.

- A list is one comma-separated token: ``--wind-ned-m-s 1,0,-0.5`` (a leading minus sign is fine).
- A quantity's flag ends in its unit: ``-s``, ``-hz``, ``-m``, ``-m-s``, ``-m-s2``, ``-deg``, ``-rad``, ``-rad-s``,
  ``-n``, ``-nm``, ``-kg``, ``-kgm2`` (:data:`UNIT_SUFFIXES`); its help names the unit too.
- Every option's help ends with its default: ``(default: 100)``, ``(default: off)`` or ``(required)``; an
  option whose default depends on something else says so in its own words ("default: ...").
- A former spelling stays accepted: :func:`add_alias` (same dest, hidden from ``--help``).

The stub does not import ``ddpi_mav``; ``ddpi_mav.cli`` imports this module.
"""

from __future__ import annotations

import argparse
import math
import re
from collections.abc import Callable, Sequence
from typing import Any

#: unit suffix of a flag name -> how its help spells the unit
UNIT_SUFFIXES: dict[str, str] = {
    "nm-s-rad": "N m s/rad", "n-s-m": "N s/m", "m-s2": "m/s^2", "rad-s": "rad/s", "m-s": "m/s", "kgm2": "kg m^2",
    "nm": "N m", "kg": "kg", "hz": "Hz", "deg": "deg", "rad": "rad", "pct": "%", "m": "m", "n": "N", "s": "s",
    "v": "V",
}
#: a help text that states the default (or that there is none): "(default: 1)", "; default: none", "(required"
DEFAULT_STATEMENT = re.compile(r"(^|\(|[;,]\s*)(default|required)\b", re.IGNORECASE)
#: a number or a comma-separated list of numbers that starts with a minus sign (a value, not a flag)
_NEGATIVE_VALUE = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?(,[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?)*$")


def unit_suffix(flag: str) -> str | None:
    """The unit suffix of ``flag`` (``--link-loss-s`` -> ``s``, ``--speed-m-s`` -> ``m-s``), None without one."""
    name = flag.lstrip("-")
    for suffix in UNIT_SUFFIXES:  # longest first
        if name.endswith("-" + suffix):
            return suffix
    return None


def format_value(value: Any) -> str:
    """A default as a user types it: ``1,1,1`` for a list, ``%g`` for a float, ``off`` for False."""
    if isinstance(value, bool):
        return "on" if value else "off"
    if isinstance(value, float):
        return f"{value:.10g}"
    if isinstance(value, (tuple, list)):
        return ",".join(format_value(v) for v in value)
    return str(value)


def help_with_default(action: argparse.Action) -> str:
    """The help of ``action`` with its default appended, unless the text states it already."""
    text = action.help or ""
    if text == argparse.SUPPRESS or not action.option_strings or DEFAULT_STATEMENT.search(text):
        return text
    if action.required:
        return f"{text} (required)"
    if action.default is None or action.default == [] or action.default is argparse.SUPPRESS:
        return text  # the author has to say what happens without the flag
    if action.nargs == 0 and action.default is False:
        return f"{text} (default: off)"
    return f"{text} (default: {format_value(action.default).replace('%', '%%')})"


class HelpFormatter(argparse.HelpFormatter):
    """``--help`` with every option's default, a list's metavar shown once (``N,E,D``), and a description or
    epilog with line breaks kept as written (one without is wrapped)."""

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        if "\n" in text:
            return "".join(indent + line for line in text.splitlines(keepends=True))
        return super()._fill_text(text, width, indent)

    def _get_help_string(self, action: argparse.Action) -> str:
        return help_with_default(action)

    def _format_args(self, action: argparse.Action, default_metavar: str) -> str:
        if isinstance(action, ListAction):
            return self._metavar_formatter(action, default_metavar)(1)[0]
        return super()._format_args(action, default_metavar)


def make_parser(prog: str, description: str | None = None, **kw: Any) -> argparse.ArgumentParser:
    """An ``ArgumentParser`` of the dialect: defaults in ``--help``, negative comma lists taken as values."""
    parser = argparse.ArgumentParser(prog=prog, description=description, formatter_class=HelpFormatter, **kw)
    parser._negative_number_matcher = _NEGATIVE_VALUE  # "-1,0,0" is a value, as "-1" is
    return parser


def finite(text: str) -> float:
    """A finite float (argparse ``type=``)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"not a finite number: {text!r}")
    return value


def split_list(text: str, count: int, element: Callable[[str], Any] = finite) -> tuple[Any, ...]:
    """``"1,0,-0.5"`` -> ``(1.0, 0.0, -0.5)``: exactly ``count`` comma-separated values."""
    parts = [p for p in text.replace(" ", "").split(",") if p]
    if len(parts) != count:
        raise argparse.ArgumentTypeError(f"expected {count} comma-separated values, got {text!r}")
    return tuple(element(p) for p in parts)


class ListAction(argparse.Action):
    """``count`` values as one comma-separated token (``1,0,0``) or, the former syntax, ``count`` tokens (``1 0 0``).

    For parsers without positional arguments (it takes ``nargs="+"``); the value is a tuple.
    """

    def __init__(self, option_strings: Sequence[str], dest: str, count: int = 3,
                 element: Callable[[str], Any] = finite, **kw: Any) -> None:
        self.count, self.element = count, element
        super().__init__(option_strings, dest, nargs="+", **kw)

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace, values: Any,
                 option_string: str | None = None) -> None:
        try:
            setattr(namespace, self.dest, split_list(",".join(values), self.count, self.element))
        except argparse.ArgumentTypeError as error:
            raise argparse.ArgumentError(self, str(error)) from None


def add_alias(parser: Any, old: str, new: argparse.Action, **changes: Any) -> argparse.Action:
    """Accept ``old``, a former spelling of option ``new``: same dest and parsing, hidden from ``--help``.

    ``changes`` override what differs (e.g. the former ``nargs=3`` list syntax).
    """
    kw: dict[str, Any] = {"dest": new.dest, "type": new.type, "choices": new.choices, "metavar": new.metavar}
    if isinstance(new, ListAction):
        kw.update(action=ListAction, count=new.count, element=new.element)
        kw.pop("type")
    elif new.nargs == 0:
        kw = {"dest": new.dest, "action": type(new)}
    elif isinstance(new, argparse._AppendAction):
        kw["action"] = "append"
    kw.update(changes)
    return parser.add_argument(old, default=argparse.SUPPRESS, help=argparse.SUPPRESS, **kw)


def aliases(parser: argparse.ArgumentParser) -> list[tuple[str, str]]:
    """(former spelling, current spelling) of every hidden alias of ``parser``."""
    visible = {a.dest: a.option_strings[-1] for a in parser._actions if a.option_strings and a.help != argparse.SUPPRESS}
    return [(flag, visible[a.dest]) for a in parser._actions if a.help == argparse.SUPPRESS and a.dest in visible
            for flag in a.option_strings]
