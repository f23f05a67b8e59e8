"""The --help texts: typer renders them as rich markup, where a bracketed word such as a
TOML table's name is a style tag and vanishes unless escaped."""

from __future__ import annotations

import pytest
from typer.testing import CliRunner

from gbtest.cli import app

SHOWN = {
    ("run",): ["[sweep]", "[matrix]", "[bus] table", ".[cluster]"],
    ("egs",): ["[bus] table"],
    ("compare",): ["load effect", "compare table of reference/scoring.toml"],
    ("bench", "sweep"): [".[cluster]"],
}


@pytest.mark.parametrize("command", sorted(SHOWN))
def test_bracketed_names_survive_the_markup(command: tuple[str, ...]) -> None:
    res = CliRunner().invoke(app, [*command, "--help"], env={"COLUMNS": "400"})
    assert res.exit_code == 0, res.output
    text = " ".join(res.output.split())
    for words in SHOWN[command]:
        assert words in text, (command, words)
