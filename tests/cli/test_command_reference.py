"""The README's command table is the parsers' own: a flag added to a verb shows up there, or this fails."""
from __future__ import annotations

from kagami.cli.reference import readme_section, table
from kagami.runtime.paths import project_root


def test_readme_command_table_matches_the_parsers():
    readme = (project_root() / "README.md").read_text()
    assert readme_section(readme) == table(), (
        "README.md's command table is out of date: run `python -m kagami.cli.reference --write`")


def test_the_table_names_every_flag_of_up_tap_and_status():
    text = table()
    for flag in ("--pipeline", "--cameras", "--seed", "--log-dir", "--no-table", "--duration",
                 "--timeout", "--quiet", "--wait", "--json"):
        assert f"`{flag}" in text, flag
