"""docs/cli.md is what ``python -m ddpi_mav.cli_doc`` prints: the page cannot drift from the parsers."""

import subprocess
import sys
from pathlib import Path

from ddpi_mav.cli_doc import render

PAGE = Path(__file__).resolve().parents[2] / "docs" / "cli.md"


def test_docs_cli_md_is_the_generated_page():
    assert PAGE.read_text(encoding="utf-8") == render(), \
        "docs/cli.md differs from the parsers: run `python -m ddpi_mav.cli_doc > docs/cli.md`"


def test_the_page_names_every_command_and_a_renamed_flag_once_as_former():
    page = render()
    for title in ("## ddpi-mav collect", "## ddpi-mav train", "## sitl-stub", "## Former spellings"):
        assert title in page
    assert "| `ddpi-mav collect` | `--rate-hz` | `--setpoint-rate-hz` |" in page
    assert page.count("`--rate-hz") == 4  # only in the former-spellings table (record, collect, fly, example)


def test_the_generator_runs_as_a_module():
    out = subprocess.run([sys.executable, "-m", "ddpi_mav.cli_doc"], capture_output=True, text=True, check=True)
    assert out.stdout == render()
