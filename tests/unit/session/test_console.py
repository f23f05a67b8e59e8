"""What gbtest run shows as it runs: a live block on a terminal, plain lines when piped, a
results table whose columns fit their contents."""

from __future__ import annotations

import io
from pathlib import Path

from rich.console import Console

from gbtest.progress import Update
from gbtest.session.console import HEARTBEAT_S, RunConsole, results_table
from gbtest.session.rows import MAX_ROWS, Rows
from gbtest.session.suite import Begun, Finished, Progress, Row, RunReport


class Clock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def _plain() -> tuple[RunConsole, io.StringIO, Clock]:
    out, clock = io.StringIO(), Clock()
    return RunConsole(Console(file=out), live=False, clock=clock), out, clock


def test_piped_a_long_scenario_gets_a_line_every_heartbeat_and_nothing_between() -> None:
    told, out, clock = _plain()
    told(Begun(2, 1))
    told(Progress(Update(0, "paper_n12", 0.0, 20.0), 60.0))
    clock.now += HEARTBEAT_S - 1
    told(Progress(Update(0, "paper_n12", 5.0, 20.0), 45.0))
    assert out.getvalue() == ""
    clock.now += 2
    told(Progress(Update(0, "paper_n12", 6.0, 20.0), 40.0))
    assert out.getvalue() == "  ... paper_n12: 6.0 of 20 s simulated, 31 s  ~40 s left\n"
    told(Finished(1, 2, "paper_n12", "fail", "abc", 42.0, 95.0, None, 0))
    last = out.getvalue().splitlines()[-1]
    assert last == "[1/2] fail  paper_n12  42.0 s  id abc  ~1 min 35 s left"
    assert "\x1b[" not in out.getvalue()  # no colour into a pipe


def test_on_a_terminal_a_live_block_shows_each_running_scenario_and_the_time_left() -> None:
    out, clock = io.StringIO(), Clock()
    console = Console(file=out, force_terminal=True, width=120, color_system="standard")
    told = RunConsole(console, clock=clock)
    assert told.live
    told(Begun(3, 2))
    told(Progress(Update(0, "paper_n12", 0.0, 5.0), 30.0))
    told(Progress(Update(1, "kickdown_launch", 0.0, 12.0), 30.0))
    clock.now += 12
    told(Progress(Update(1, "kickdown_launch", 6.0, 12.0), 20.0))
    console.print(told)
    block = out.getvalue()
    assert "running paper_n12:   0.0 of 5 s simulated (  0%), 12 s" in block
    assert "running kickdown_launch:   6.0 of 12 s simulated ( 50%), 12 s" in block
    assert "0 of 3 done  ~20 s left" in block
    out.truncate(0)
    told(Finished(1, 3, "paper_n12", "pass", "", 1.0, 18.0, None, 0))
    assert "\x1b[32mpass" in out.getvalue()  # the verdict in colour
    told(Progress(Update(0, "paper_n12", 5.0, 5.0, done=True), 18.0))  # late: ignored
    out.truncate(0)
    console.print(told)
    assert "paper_n12" not in out.getvalue() and "1 of 3 done" in out.getvalue()


def test_the_results_table_columns_fit_their_longest_entry() -> None:
    rows = [Row("a", "pass", "N 1 2 3 4 5 4 3 2 1", ""),
            Row("a_much_longer_name", "fail", "1", "peak_jerk 12 m/s³ exceeds max 10")]  # fmt: skip
    out = io.StringIO()
    results_table(RunReport(rows, Path("r"), 1.0, 1.0, 0.1), Console(file=out))
    lines = out.getvalue().splitlines()
    assert lines[0].split() == ["scenario", "verdict", "gears", "notes"]
    gears_at = lines[0].index("gears")
    assert {line[gears_at - 2 : gears_at] for line in lines[:3]} == {"  "}
    assert lines[1][gears_at:] == "N 1 2 3 4 5 4 3 2 1"
    notes_at = lines[0].index("notes")
    assert lines[2][notes_at:] == "peak_jerk 12 m/s³ exceeds max 10"
    assert lines[3].startswith("1 pass, 1 fail  ->  r")


def test_a_large_run_lists_its_failures_and_counts_the_rest() -> None:
    rows = Rows(MAX_ROWS + 1000)
    for k in range(MAX_ROWS + 1000):
        rows.put(k, Row(f"v{k}", "fail" if k % 3 == 0 else "pass", "", "why"))
    listed = rows.listed()
    # the first MAX_ROWS failures by position, no pass
    assert [r.name for r in listed] == [f"v{k}" for k in range(0, 3 * MAX_ROWS, 3)]
    report = RunReport(listed, Path("r"), 1.0, 1.0, 0.1, tally=rows.tally)
    failed = len(range(0, MAX_ROWS + 1000, 3))
    assert report.counts == {"pass": MAX_ROWS + 1000 - failed, "fail": failed, "xfail": 0,
                             "error": 0}  # fmt: skip
    out = io.StringIO()
    results_table(report, Console(file=out))
    lines = out.getvalue().splitlines()
    assert len(lines) == 1 + MAX_ROWS + 2
    assert lines[-2].startswith(f"({1000} more not listed: a run of more than {MAX_ROWS}")
    assert lines[-1].startswith(f"{MAX_ROWS + 1000 - failed} pass, {failed} fail  ->  r")
    small = Rows(3)  # a small run lists every line, passes too
    for k, v in enumerate(("pass", "fail", "pass")):
        small.put(k, Row(f"s{k}", v, "", ""))
    assert [r.verdict for r in small.listed()] == ["pass", "fail", "pass"]
