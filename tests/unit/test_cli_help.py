"""Every option of both console scripts (``ddpi-mav`` and each subcommand, ``sitl-stub``) has help that states its
default (or that it has none / is required) and, for a quantity, its unit; former spellings parse as the new ones."""

from __future__ import annotations

import argparse
import inspect
import re

import pytest

from ddpi_mav import __version__
from ddpi_mav.cli import COMMANDS, _top_parser, build_parser
from sitl_stub.__main__ import build_parser as stub_parser
from sitl_stub.cli_help import DEFAULT_STATEMENT, UNIT_SUFFIXES, HelpFormatter, unit_suffix

#: what a quantity without a unit suffix may name as its unit (or say it has none)
UNIT_WORDS = [*UNIT_SUFFIXES.values(), "1/s", "1/s^2", "normalised", "fraction", "factor", "integer", "unit"]


def all_parsers() -> dict[str, argparse.ArgumentParser]:
    parsers = {"ddpi-mav": _top_parser(), "sitl-stub": stub_parser()}
    parsers.update({f"ddpi-mav {name}": build_parser(name)[0] for name in COMMANDS})
    return parsers


def expanded_help(parser: argparse.ArgumentParser, action: argparse.Action) -> str:
    formatter = parser._get_formatter()
    assert isinstance(formatter, HelpFormatter), f"{parser.prog} does not use the dialect's help formatter"
    return formatter._expand_help(action)


def names_unit(text: str, unit: str) -> bool:
    """``unit`` appears in ``text`` as a unit, not inside another (``m`` in "m/s" or "it's" does not count)."""
    return re.search(r"(?:^|[\s(,])" + re.escape(unit) + r"(?=$|[\s),;:])", text) is not None


def is_number_type(convert) -> bool:
    """``type=`` of a number or a list of numbers (int, float or a parser annotated to return them)."""
    if convert is None or isinstance(convert, type):  # a class: int, float, str, Path
        return convert in (int, float)
    returns = str(inspect.signature(convert).return_annotation)
    words = set(re.findall(r"[A-Za-z_]+", returns)) - {"tuple"}
    return bool(words) and words <= {"float", "int"}


def is_quantity(action: argparse.Action) -> bool:
    element = getattr(action, "element", None)  # ListAction
    return any(unit_suffix(f) for f in action.option_strings) or is_number_type(action.type) or is_number_type(element)


def help_problems(parser: argparse.ArgumentParser) -> list[str]:
    problems = []
    for action in parser._actions:
        if isinstance(action, (argparse._HelpAction, argparse._VersionAction)) or action.help == argparse.SUPPRESS:
            continue
        name = "/".join(action.option_strings) or action.dest
        text = expanded_help(parser, action) if action.help else ""
        if not text:
            problems.append(f"{name}: no help")
            continue
        if action.option_strings and not DEFAULT_STATEMENT.search(text):
            problems.append(f"{name}: help states no default: {text!r}")
        suffix = next((unit_suffix(f) for f in action.option_strings if unit_suffix(f)), None)
        if suffix and not names_unit(text, UNIT_SUFFIXES[suffix]):
            problems.append(f"{name}: help does not name its unit {UNIT_SUFFIXES[suffix]!r}: {text!r}")
        elif is_quantity(action) and not any(names_unit(text, u) for u in UNIT_WORDS):
            problems.append(f"{name}: a number whose help names no unit: {text!r}")
    return problems


@pytest.mark.parametrize("prog", list(all_parsers()))
def test_every_option_states_its_default_and_unit(prog):
    problems = help_problems(all_parsers()[prog])
    assert not problems, f"{prog}:\n" + "\n".join(problems)


def test_the_check_catches_a_missing_default_and_a_missing_unit():
    parser = argparse.ArgumentParser(formatter_class=HelpFormatter)
    parser.add_argument("--timeout-s", type=float, default=None, help="how long to wait")
    parser.add_argument("--gain", type=float, default=2.0, help="a gain")
    parser.add_argument("--name")
    problems = "\n".join(help_problems(parser))
    assert "--timeout-s: help states no default" in problems and "unit 's'" in problems
    assert "--gain: a number whose help names no unit" in problems and "--name: no help" in problems


@pytest.mark.parametrize("prog", list(all_parsers()))
def test_every_hidden_option_is_an_alias_of_a_visible_one(prog):
    parser = all_parsers()[prog]
    visible = {a.dest for a in parser._actions if a.help != argparse.SUPPRESS}
    orphans = [a.option_strings for a in parser._actions if a.help == argparse.SUPPRESS and a.dest not in visible]
    assert not orphans


def _stub(argv):
    return vars(stub_parser().parse_args(argv))


def _ddpi(command, argv):
    return vars(build_parser(command)[0].parse_args(argv))


FLIGHT = ["-o", "x.mcap"]
#: (parse, former spelling, current spelling): both give the same namespace
RENAMES = [
    (lambda a: _ddpi("collect", FLIGHT + a), ["--rate-hz", "50"], ["--setpoint-rate-hz", "50"]),
    (lambda a: _ddpi("fly", FLIGHT + ["--policy", "pd"] + a), ["--rate-hz", "250"], ["--setpoint-rate-hz", "250"]),
    (lambda a: _ddpi("record", FLIGHT + a), ["--rate-hz", "ATTITUDE=100", "--rate-hz", "HEARTBEAT=0"],
     ["--message-rate-hz", "ATTITUDE=100", "--message-rate-hz", "HEARTBEAT=0"]),
    (lambda a: _ddpi("example", ["linear"] + a), ["--rate-hz", "200"], ["--sample-rate-hz", "200"]),
    (lambda a: _ddpi("collect", FLIGHT + a), ["--explore-pos-amp", "0.35"], ["--explore-pos-amp-m-s2", "0.35"]),
    (lambda a: _ddpi("collect", FLIGHT + a), ["--explore-down-amp", "0.05"], ["--explore-down-amp-m-s2", "0.05"]),
    (lambda a: _ddpi("record", FLIGHT + a), ["--signing-key-file", "k"], ["--signing-key", "k"]),
    (_stub, ["--max-thrust-n", "50"], ["--thrust-max-n", "50"]),
    (_stub, ["--max-torque-nm", "1", "1", "0.2"], ["--torque-max-nm", "1,1,0.2"]),
    (_stub, ["--drag-linear", "0.5"], ["--drag-linear-n-s-m", "0.5"]),
    (_stub, ["--drag-angular", "0.01"], ["--drag-angular-nm-s-rad", "0.01"]),
    (_stub, ["--inertia-kgm2", "1", "2", "3"], ["--inertia-kgm2", "1,2,3"]),
    (_stub, ["--wind-ned-m-s", "-1", "0", "0.5"], ["--wind-ned-m-s", "-1,0,0.5"]),
    (_stub, ["--home", "47.4", "8.5", "500"], ["--home", "47.4,8.5,500"]),
    (_stub, ["--signing-key-file", "k"], ["--signing-key", "k"]),
]


@pytest.mark.parametrize("parse, old, new", RENAMES, ids=[" ".join(r[1][:1] + r[2][:1]) for r in RENAMES])
def test_a_former_spelling_parses_to_the_same_value(parse, old, new):
    assert parse(old) == parse(new) != parse([])


def test_former_spellings_are_hidden_from_help():
    text = stub_parser().format_help() + build_parser("collect")[0].format_help()
    for old in ("--max-thrust-n", "--max-torque-nm", "--drag-linear ", "--rate-hz", "--explore-pos-amp "):
        assert old not in text


def test_lists_are_comma_separated_and_may_start_with_a_minus_sign():
    assert _stub(["--wind-ned-m-s", "-1.5,0,-2e-1"])["wind_ned_m_s"] == (-1.5, 0.0, -0.2)
    assert _ddpi("collect", FLIGHT + ["--start-ned-m", "-1,0,-3"])["start_ned_m"] == (-1.0, 0.0, -3.0)
    with pytest.raises(SystemExit):
        stub_parser().parse_args(["--wind-ned-m-s", "1,0"])


@pytest.mark.parametrize("parser", [_top_parser, stub_parser], ids=["ddpi-mav", "sitl-stub"])
def test_version(parser, capsys):
    with pytest.raises(SystemExit) as exit_info:
        parser().parse_args(["--version"])
    assert exit_info.value.code == 0 and capsys.readouterr().out.split()[1] == __version__


def test_a_renamed_stub_flag_is_a_toml_key_too(tmp_path):
    from sitl_stub.__main__ import config_from_args
    from sitl_stub.params import VehicleParams

    toml = tmp_path / "stub.toml"
    toml.write_text("[vehicle]\nthrust_max_n = 50.0\ntorque_max_nm = [1.0, 1.0, 0.2]\n")
    params = config_from_args(stub_parser().parse_args(["--config", str(toml)])).params
    assert params == VehicleParams(max_thrust_n=50.0, max_torque_nm=(1.0, 1.0, 0.2))
    assert VehicleParams.from_mapping({"thrust_max_n": 50.0}) == VehicleParams(max_thrust_n=50.0)
