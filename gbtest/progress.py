"""How far the scenario this process runs has got in simulated time, for the live progress
line of ``gbtest run``.

The simulation loops call ``tick(t_s)`` as their time advances (the solvers' right-hand
side, the closed loop's controller cycle); it costs a clock read and returns at once unless
the session has set a sink and ``INTERVAL_S`` has passed since the last update. The session
sets the sink: in its own process it updates the live line, in a worker process it puts the
update on a queue to the client. A run without a sink (a test, ``gbtest compare``) pays
nothing more than the check.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass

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


@dataclass
class _Running:
    index: int
    name: str
    t_end_s: float
    next_wall: float = 0.0  # time.monotonic() of the next update due


_sink: Sink | None = None
_running: _Running | None = None


def set_sink(sink: Sink | None) -> None:
    """Where this process's updates go (None: nowhere)."""
    global _sink
    _sink = sink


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


def tick(t_s: float) -> None:
    """The running scenario has reached ``t_s`` of simulated time."""
    run = _running
    if run is None or _sink is None:
        return
    now = time.monotonic()
    if now < run.next_wall:
        return
    run.next_wall = now + INTERVAL_S
    _sink(Update(run.index, run.name, t_s, run.t_end_s))
