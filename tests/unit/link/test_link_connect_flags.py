"""The connection flags are the same on every command that connects (record, collect, fly) and on the stub."""

import pytest

from ddpi_mav.cli import build_parser
from ddpi_mav.commands.connect_flags import vehicle_options
from sitl_stub.__main__ import build_parser as stub_parser


@pytest.mark.parametrize("command", ["record", "collect", "fly"])
def test_every_connecting_command_takes_sysid_compid_signing_key_and_identity(command, tmp_path):
    parser, _ = build_parser(command)
    extra = ["--policy", "pd"] if command == "fly" else []
    args = parser.parse_args(["-o", str(tmp_path / "x.mcap"), "--sysid", "7", "--compid", "1", "--identity", "gcs",
                              "--signing-key", str(tmp_path / "k"), *extra])
    assert vehicle_options(args) == {"sysid": 7, "compid": 1, "signing_key": tmp_path / "k", "identity": "gcs"}
    old = parser.parse_args(["-o", "x.mcap", "--signing-key-file", "k2", *extra])   # the stub's former name
    assert str(old.signing_key) == "k2" and old.identity == "onboard" and old.sysid is None


@pytest.mark.parametrize("bad", [["--sysid", "0"], ["--sysid", "256"], ["--compid", "x"], ["--identity", "pilot"]])
def test_bad_ids_are_usage_errors(bad, capsys):
    parser, _ = build_parser("record")
    with pytest.raises(SystemExit) as exit_info:
        parser.parse_args(["-o", "x.mcap", *bad])
    assert exit_info.value.code == 2


def test_the_stub_takes_the_same_signing_flag_name():
    for flag in ("--signing-key", "--signing-key-file"):
        assert stub_parser().parse_args([flag, "key.bin"]).signing_key_file == "key.bin"
    assert "--signing-key-file" not in stub_parser().format_help()
