"""What ``gbtest run`` tells on the terminal while it runs, and its results table.

On a terminal (stderr a tty, not a dumb one): a line per finished scenario with its verdict
in colour, and below them a live block, redrawn four times a second, with each running
scenario's simulated time of its total and its wall time so far, and the run's count and
time left. Piped (CI logs, ``| tee``): plain lines only, one per finished scenario, and one
for a scenario still running after ``HEARTBEAT_S`` since its last, so a log never goes
silent for minutes. A run paced to the wall clock (real time, a hardware controller) gets
the plain lines on a terminal too: a redraw from another thread would cost it deadlines.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from types import TracebackType

from rich.console import Console, Group
from rich.live import Live
from rich.markup import escape
from rich.text import Text

from gbtest import progress
from gbtest.errors import MESSAGE_CHARS, clipped
from gbtest.session import suite
from gbtest.session.rows import MAX_ROWS, VERDICTS

HEARTBEAT_S = 30.0  # piped: a running scenario's line at least this often
VERDICT_STYLE = {"pass": "green", "fail": "bold red", "xfail": "yellow", "error": "magenta"}


def error_lines(exc: BaseException) -> list[str]:
    """An error as the command line prints it: one line per line of its message."""
    return [f"gbtest: error: {clipped(line, MESSAGE_CHARS)}" for line in str(exc).splitlines()]


def duration(seconds: float) -> str:
    m, s = divmod(round(seconds), 60)
    return f"{m} min {s:02d} s" if m else f"{s} s"


@dataclass
class _Running:
    name: str
    t_s: float
    t_end_s: float
    since: float  # time.monotonic() of its start
    told: float  # when its last plain line was printed


class RunConsole:
    """The ``emit`` of ``suite.execute``: called from the client's thread and from the relay
    of the worker processes' progress."""

    def __init__(
        self, console: Console | None = None, live: bool | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:  # fmt: skip
        self.console = console or Console(stderr=True, highlight=False)
        self.live = (
            live
            if live is not None
            else (self.console.is_terminal and not self.console.is_dumb_terminal)
        )
        self.clock = clock
        self.running: dict[int, _Running] = {}
        self.ended: set[int] = set()
        self.done = self.total = 0
        self.left_s: float | None = None
        self._live: Live | None = None

    def __enter__(self) -> RunConsole:
        if self.live:
            self._live = Live(self, console=self.console, refresh_per_second=4, transient=True)
            self._live.start()
        return self

    def __exit__(
        self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        if self._live is not None:
            self._live.stop()
            self._live = None

    def __call__(self, event: suite.Event) -> None:
        match event:
            case suite.FileRefused(error=err):
                self._error(err)
            case suite.Begun(total=total):
                self.total = total
            case suite.Resuming(kept=kept, to_run=to_run):
                self._say(f"resuming: {kept} kept, {to_run} to run")
            case suite.Progress(update=u, left_s=left):
                self._progress(u, left)
            case suite.Finished():
                self._finished(event)
            case suite.Interrupted(done=done, total=total):
                self._say(f"gbtest: interrupted: {done} of {total} scenarios ran")
            case suite.Note(text=text):
                self._say(f"gbtest: {text}")

    def _say(self, line: str, style: str | None = None) -> None:
        if self.live:
            self.console.print(escape(line), style=style, soft_wrap=True)
        else:
            self.console.file.write(line + "\n")
            self.console.file.flush()

    def _error(self, exc: BaseException) -> None:
        for line in error_lines(exc):
            self._say(line, "red")

    def _progress(self, u: progress.Update, left: float | None) -> None:
        now = self.clock()
        self.left_s = left
        if u.done or u.index in self.ended:
            self.running.pop(u.index, None)
            return
        run = self.running.get(u.index)
        if run is None:
            run = self.running[u.index] = _Running(u.name, u.t_s, u.t_end_s, now, now)
        run.t_s = u.t_s
        if not self.live and now - run.told >= HEARTBEAT_S:
            run.told = now
            self._say(
                f"  ... {u.name}: {u.t_s:.1f} of {u.t_end_s:g} s simulated, "
                f"{duration(now - run.since)}{self._left()}"
            )

    def _finished(self, ev: suite.Finished) -> None:
        self.ended.add(ev.index)
        self.running.pop(ev.index, None)
        self.done, self.total, self.left_s = ev.done, ev.total, ev.left_s
        if ev.error is not None:
            self._error(ev.error)
        took = f"  {ev.wall_s:.1f} s" if ev.wall_s is not None else ""
        ident = f"  id {ev.run_id}" if ev.run_id else ""
        head = f"[{ev.done}/{ev.total}] "
        tail = f" {ev.name}{took}{ident}{self._left()}"
        if self.live:
            line = Text(head)
            line.append(f"{ev.verdict:<5}", style=VERDICT_STYLE.get(ev.verdict))
            line.append(tail)
            self.console.print(line, soft_wrap=True)
        else:
            self._say(f"{head}{ev.verdict:<5}{tail}")

    def _left(self) -> str:
        return f"  ~{duration(self.left_s)} left" if self.left_s is not None else ""

    def __rich__(self) -> Group:
        """The live block: a line per running scenario, then the run's count."""
        now = self.clock()
        lines = []
        for run in list(self.running.values()):
            share = run.t_s / run.t_end_s if run.t_end_s > 0 else 0.0
            lines.append(
                Text(
                    f"  running {run.name}: {run.t_s:5.1f} of {run.t_end_s:g} s simulated "
                    f"({share:4.0%}), {duration(now - run.since)}"
                )
            )
        lines.append(Text(f"  {self.done} of {self.total} done{self._left()}", style="dim"))
        return Group(*lines)


def results_table(report: suite.RunReport, console: Console | None = None) -> None:
    """The results table and the counts line, on stdout; each column as wide as its
    longest entry, the verdicts in colour on a terminal."""
    out = console or Console(highlight=False)
    colour = out.is_terminal and not out.is_dumb_terminal
    name_w = max([len(r.name) for r in report.rows] + [len("scenario")])
    gears_w = max([len(r.gears) for r in report.rows] + [len("gears")])
    verdict_w = max([len(v) for v in VERDICTS] + [len("verdict")])

    def line(name: str, verdict: str, gears: str, notes: str, style: str | None) -> None:
        text = Text(f"{name:<{name_w}}  ")
        text.append(f"{verdict:<{verdict_w}}", style=style if colour else None)
        text.append(f"  {gears:<{gears_w}}  {notes}".rstrip())
        if colour:
            out.print(text, soft_wrap=True)
        else:
            out.file.write(text.plain + "\n")

    line("scenario", "verdict", "gears", "notes", None)
    for r in report.rows:
        line(r.name, r.verdict, r.gears, r.notes, VERDICT_STYLE.get(r.verdict))
    if report.unlisted:
        line(f"({report.unlisted} more not listed: a run of more than {MAX_ROWS} lists only "
             f"what did not pass, at most {MAX_ROWS}; summary.json has every one)", "", "", "",
             None)  # fmt: skip
    counts = ", ".join(f"{n} {v}" for v, n in report.counts.items() if n)
    summary = (
        f"{counts}  ->  {report.out}  ({report.total_s:.1f} s; scenarios "
        f"{report.work_s:.1f} s, reports {report.writing_s:.1f} s)"
    )
    if colour:
        out.print(escape(summary), soft_wrap=True)
    else:
        out.file.write(summary + "\n")
        out.file.flush()
