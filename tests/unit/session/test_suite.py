"""A run of many scenarios without the command line: refusals before anything is written,
the events it tells, the results table, and the exit-code policy."""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import pytest
from support import ROOT

from gbtest.errors import GbtestError
from gbtest.session.executors import Outcome
from gbtest.session.suite import (
    Begun,
    Event,
    FileRefused,
    Finished,
    Interrupted,
    Progress,
    Resuming,
    Row,
    RunReport,
    RunRequest,
    execute,
    exit_code,
    prepare,
    run_suite,
)

STALL = str(ROOT / "scenarios" / "stall_test.toml")
CLOSED = str(ROOT / "scenarios" / "paper_n12_closed_loop.toml")
LAUNCH = str(ROOT / "scenarios" / "launch_1_2_by_hand.toml")


def _report(*verdicts: str, **flags: bool) -> RunReport:
    rows = [Row(f"s{k}", v, "", "") for k, v in enumerate(verdicts)]
    return RunReport(rows, Path("r"), 0.0, 0.0, 0.0, **flags)


def test_exit_code_policy() -> None:
    assert exit_code(_report()) == 0
    assert exit_code(_report("pass", "xfail")) == 0  # an expected failure is no failure
    assert exit_code(_report("pass", "fail")) == 1
    assert exit_code(_report("error")) == 1  # a run that broke off
    assert exit_code(_report("fail", bad_input=True)) == 2
    assert exit_code(_report("fail", bad_input=True, infra=True)) == 3
    assert exit_code(_report("pass", infra=True, interrupted=True)) == 130
    assert _report("pass", "error", "pass").counts == {"pass": 2, "fail": 0, "xfail": 0,
                                                       "error": 1}  # fmt: skip


@pytest.mark.parametrize(
    "request_,message",
    [
        (RunRequest([STALL], controller="remote"), "--controller: expected virtual or hardware"),
        (RunRequest([STALL], model="quantum"), "--model: expected causal or acausal"),
        (RunRequest([STALL], jobs=2, cluster="local"), "-j: with --cluster the cluster's"),
        (RunRequest([STALL], against=ROOT / "nothing"), "--against: no folder"),
        (RunRequest([STALL], against=ROOT, time_tol=-1.0),
         "--time-tol: expected a time >= 0 s, got -1"),
        (RunRequest([STALL], resume=True), "--resume: name the run folder to resume with --out"),
        (RunRequest([STALL], variants=("ffff",)), "--variant: no variant with id ffff in"),
        (RunRequest([CLOSED], jobs=2, realtime=True),
         "-j/--cluster: hardware and real-time runs are serial"),
        (RunRequest([CLOSED], jobs=2, controller="hardware"),
         "-j/--cluster: hardware and real-time runs are serial"),
        (RunRequest([STALL], realtime=True), "--realtime: applies to none of the selected"),
    ],
)  # fmt: skip
def test_refusals_come_before_anything_is_written(
    request_: RunRequest, message: str, tmp_path: Path
) -> None:
    out = tmp_path / "r"
    with pytest.raises(GbtestError, match="^" + message.replace("(", r"\(")) as caught:
        prepare(dataclasses.replace(request_, out=None if request_.resume else out))
    assert caught.value.exit_code == 2
    assert not out.exists()


class _Stopping:
    """Runs the first job, then fails as told: an interrupt, or a bus that has gone."""

    ships = False

    def __init__(self, then: BaseException | GbtestError) -> None:
        self.then = then
        self.closed = False

    def run(
        self, work: Callable[[Any], Outcome], jobs: Sequence[Any], updates: Any = None
    ) -> Iterator[Outcome]:
        yield work(jobs[0])
        if isinstance(self.then, KeyboardInterrupt):
            raise self.then
        yield Outcome(jobs[1].index, error=self.then)  # type: ignore[arg-type]

    def close(self) -> None:
        self.closed = True


def test_a_run_tells_each_result_and_writes_the_summary(tmp_path: Path) -> None:
    events: list[Event] = []
    bad = tmp_path / "bad.toml"
    bad.write_text("[scenario]\nname = 1\n")
    report = run_suite(RunRequest([str(bad), STALL, LAUNCH], out=tmp_path / "r"), events.append)
    assert isinstance(events[0], FileRefused) and events[0].file == bad
    finished = [e for e in events[1:] if isinstance(e, Finished)]
    assert [(e.done, e.total, e.name, e.verdict) for e in finished] == [
        (1, 2, "stall_test", "pass"), (2, 2, "launch_1_2_by_hand", "pass")]  # fmt: skip
    assert finished[0].left_s is not None and finished[1].left_s is None
    assert events[1] == Begun(total=2, parallel=1)
    # in-process, each scenario's progress: its start at 0 s, its end, and ticks between
    told = [(e.update.name, e.update.t_s, e.update.done) for e in events if isinstance(e, Progress)]
    assert told[0] == ("stall_test", 0.0, False) and told[-1][0::2] == ("launch_1_2_by_hand", True)
    assert [(r.name, r.verdict) for r in report.rows] == [
        ("bad", "error"), ("stall_test", "pass"), ("launch_1_2_by_hand", "pass")]  # fmt: skip
    assert report.bad_input and exit_code(report) == 2
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert [e["name"] for e in summary["scenarios"]] == [r.name for r in report.rows]
    # resumed: the finished ones are kept (and shown as kept), the bad file is still bad
    events.clear()
    again = run_suite(RunRequest([str(bad), STALL, LAUNCH], out=tmp_path / "r", resume=True),
                      events.append)  # fmt: skip
    assert [type(e) for e in events] == [FileRefused, Resuming, Begun]
    assert events[1] == Resuming(kept=2, to_run=0)
    assert [r.notes for r in again.rows[1:]] == ["(kept)", "(kept)"]
    # only what this run does not select stays (a bad file's entry has no id: it goes)
    events.clear()
    run_suite(RunRequest([LAUNCH], out=tmp_path / "r", resume=True, seed=3), events.append)
    assert events[0] == Resuming(kept=0, to_run=1)
    entries = json.loads((tmp_path / "r" / "summary.json").read_text())["scenarios"]
    assert [(e["name"], e["seed"]) for e in entries] == [("launch_1_2_by_hand", 3),
                                                         ("stall_test", 0)]  # fmt: skip


@pytest.mark.parametrize("stop", ["interrupt", "infrastructure"])
def test_an_interrupted_or_broken_run_keeps_what_finished(stop: str, tmp_path: Path) -> None:
    gone = GbtestError("bus vcan9 has gone")
    gone.exit_code = 3
    executor = _Stopping(KeyboardInterrupt() if stop == "interrupt" else gone)
    suite = prepare(RunRequest([STALL, LAUNCH], out=tmp_path / "r"))
    events: list[Event] = []
    report = execute(dataclasses.replace(suite, executor=executor), events.append)
    assert executor.closed
    if stop == "interrupt":
        assert events[-1] == Interrupted(done=1, total=2) and exit_code(report) == 130
        assert [r.name for r in report.rows] == ["stall_test"]
    else:
        last = events[-1]
        assert isinstance(last, Finished) and last.error is gone and exit_code(report) == 3
        assert [r.verdict for r in report.rows] == ["pass", "error"]
    entries = json.loads((tmp_path / "r" / "summary.json").read_text())["scenarios"]
    assert entries[0]["name"] == "stall_test" and entries[0]["verdict"] == "pass"
    assert (tmp_path / "r" / "report.html").is_file()


def test_worker_processes_relay_their_scenarios_progress(tmp_path: Path) -> None:
    """-j 2: the ticks of a scenario running in a worker process reach the client while it
    runs (the acausal reference takes seconds for paper_n12, ticking four times a second)."""
    events: list[Event] = []
    req = RunRequest([str(ROOT / "scenarios" / "paper_n12.toml"), STALL], out=tmp_path / "r",
                     jobs=2, model="acausal")  # fmt: skip
    report = run_suite(req, events.append)
    assert exit_code(report) == 0
    ticks = [e for e in events if isinstance(e, Progress) and e.update.name == "paper_n12"]
    inside = [e.update.t_s for e in ticks if 0.0 < e.update.t_s < e.update.t_end_s]
    assert len(inside) >= 2 and max(inside) > 1.0, [e.update for e in ticks]
    assert ticks[-1].update.done
    finished = next(e for e in events if isinstance(e, Finished) and e.name == "paper_n12")
    assert events.index(ticks[1]) < events.index(finished)  # told while it ran
    assert all(e.left_s is not None for e in ticks[:-1])
