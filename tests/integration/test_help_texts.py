"""The --help texts: typer renders them as rich markup, where a bracketed word such as a
TOML table's name is a style tag and vanishes unless escaped."""

from __future__ import annotations

import itertools

import pytest
from typer.testing import CliRunner

from gbtest.cli import app

SHOWN = {
    ("run",): [
        "[sweep]",
        "[matrix]",
        "[bus] table",
        ".[cluster]",
        "rerun/SCENARIO.rrd",
        "beside --out's",
    ],
    ("egs",): ["[bus] table"],
    ("compare",): ["load effect", "compare table of reference/scoring.toml"],
    ("bench", "sweep"): [".[cluster]"],
    ("bench", "grid"): [".[cluster]"],
}


@pytest.mark.parametrize("command", sorted(SHOWN))
def test_bracketed_names_survive_the_markup(command: tuple[str, ...]) -> None:
    res = CliRunner().invoke(app, [*command, "--help"], env={"COLUMNS": "400"})
    assert res.exit_code == 0, res.output
    text = " ".join(res.output.split())
    for words in SHOWN[command]:
        assert words in text, (command, words)


COMMANDS = [("gearbox",), ("run",), ("report",), ("diff",), ("view",), ("check",), ("list",),
            ("compare",), ("egs",), ("reference", "build"), ("bench", "plant"),
            ("bench", "loop"), ("bench", "sweep"), ("bench", "grid"), ("bench", "realtime"),
            ("bench", "shifts"), ("bench", "vehicle")]  # fmt: skip


@pytest.mark.parametrize("command", COMMANDS)
def test_every_command_shows_an_example_in_wrapped_paragraphs(command: tuple[str, ...]) -> None:
    res = CliRunner().invoke(app, [*command, "--help"], env={"COLUMNS": "80"})
    assert res.exit_code == 0, res.output
    assert f"Example: gbtest {' '.join(command)}" in res.output
    # a paragraph fills its lines: no line of the description ends after a word or two
    # while the next goes on (rich's markup mode kept every line break of the docstring)
    lines = [ln.strip() for ln in res.output.split("╭")[0].splitlines()]
    short = [
        a for a, b in itertools.pairwise(lines)
        if a and b and len(a) < 40 and not a.startswith(("Usage", "Example"))
        and not b.startswith("Example")
    ]  # fmt: skip
    assert not short, short


def test_version_python_m_and_shell_completion() -> None:
    import subprocess
    import sys

    from support import ROOT

    from gbtest import __version__

    res = CliRunner().invoke(app, ["--version"])
    assert res.exit_code == 0 and res.stdout.strip() == f"gbtest {__version__}"
    run = subprocess.run([sys.executable, "-m", "gbtest", "--version"], cwd=ROOT,
                         capture_output=True, text=True, timeout=60)  # fmt: skip
    assert run.returncode == 0 and run.stdout.strip() == f"gbtest {__version__}"
    # the shell named, not detected: typer looks for it among the parent processes, and a
    # test run started in the background (CI, nohup) has none
    import os

    env = {**os.environ, "_TYPER_COMPLETE_TEST_DISABLE_SHELL_DETECTION": "1",
           "PYTHONPATH": str(ROOT)}  # fmt: skip
    command = [sys.executable, "-m", "gbtest", "--show-completion", "bash"]
    shown = subprocess.run(command, cwd=ROOT, env=env, capture_output=True, text=True,
                           timeout=60)  # fmt: skip
    assert shown.returncode == 0, shown.stderr
    assert "complete -o default -F _gbtest_completion gbtest" in shown.stdout, shown.stdout
