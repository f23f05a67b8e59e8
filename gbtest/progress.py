"""How far the scenario this process runs has got in simulated time, for the live progress
line of ``gbtest run``, and where its trace so far can be read, for a live viewer.

The simulation loops call ``tick(t_s)`` as their time advances (the solvers' right-hand
side, the closed loop's controller cycle); it costs a clock read and returns at once unless
the session has set a sink and ``INTERVAL_S`` has passed since the last update. The session
sets the sink: in its own process it updates the live line, in a worker process it puts the
update on a queue to the client. A run without a sink (a test, ``gbtest compare``) pays
nothing more than the check.

A loop that records as it goes (the closed loop) ``offer``s its trace's rows from a row on;
a ``listen``er in this process (a live rerun recording) hears each update with that source,
and a loop paced to the wall clock hands it its slack before each deadline (``idle``).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

INTERVAL_S = 0.25  # between two updates of one scenario: the line is redrawn about as often


@dataclass(frozen=True)
class Update:
    """A scenario's progress: ``t_s`` of ``t_end_s`` simulated (``done``: it ended)."""

    index: int  # the task's position in the run
    name: str
    t_s: float
    t_end_s: float
    done: bool = False


Sink = Callable[[Update], None]
Rows = Callable[[int], Mapping[str, np.ndarray]]  # the trace's rows from row k on
# simulated s reached, the rows (if offered), whether the loop is paced to the wall clock
Listener = Callable[[float, Rows | None, bool], None]
Idle = Callable[[float], None]  # work for a paced loop's slack, given the seconds it has


@dataclass
class _Running:
    index: int
    name: str
    t_end_s: float
    next_wall: float = 0.0  # time.monotonic() of the next update due
    rows: Rows | None = None


_sink: Sink | None = None
_listener: Listener | None = None
_idle: Idle | None = None
_running: _Running | None = None


def set_sink(sink: Sink | None) -> None:
    """Where this process's updates go (None: nowhere)."""
    global _sink
    _sink = sink


def listen(listener: Listener | None) -> None:
    """Who in this process hears each update of the running scenario (None: nobody)."""
    global _listener
    _listener = listener


def on_idle(worker: Idle | None) -> None:
    """What a paced loop does while it waits for its next deadline (None: nothing)."""
    global _idle
    _idle = worker


def idle(slack_s: float) -> None:
    """A paced loop has ``slack_s`` before its next deadline: the listener's work fills it."""
    if _idle is not None:
        _idle(slack_s)


def offer(rows: Rows) -> None:
    """The running scenario's trace can be read from here as it runs."""
    if _running is not None:
        _running.rows = rows


@contextmanager
def running(index: int, name: str, t_end_s: float) -> Iterator[None]:
    """The scenario of task ``index`` runs inside: its start and its end are told at once,
    the ticks in between at most every ``INTERVAL_S``."""
    global _running
    _running = _Running(index, name, t_end_s, time.monotonic() + INTERVAL_S)
    if _sink is not None:
        _sink(Update(index, name, 0.0, t_end_s))
    try:
        yield
    finally:
        _running = None
        if _sink is not None:
            _sink(Update(index, name, t_end_s, t_end_s, done=True))


def tick(t_s: float, paced: bool = False) -> None:
    """The running scenario has reached ``t_s`` of simulated time (``paced``: in a loop
    paced to the wall clock, which a listener must not hold up: it works in ``idle``)."""
    run = _running
    if run is None or (_sink is None and _listener is None):
        return
    now = time.monotonic()
    if now < run.next_wall:
        return
    run.next_wall = now + INTERVAL_S
    if _sink is not None:
        _sink(Update(run.index, run.name, t_s, run.t_end_s))
    if _listener is not None:
        _listener(t_s, run.rows, paced)
