"""The time a run has left: what its scenarios still have to simulate, at what the finished
ones of the same kind cost per simulated second.

Counting scenarios is 8× off on a suite that mixes the acausal reference (a second of wall
time per simulated second) with causal runs (a few hundredths of one), and when the first
scenario of each worker carries the compilation of the kernels. So each kind (the model and
the controller a scenario runs with) has its own cost, each worker's first scenario counts
only until the worker has finished another, and a running scenario's share already simulated
is taken off.
"""

from __future__ import annotations

import statistics
import threading
from collections import Counter, deque
from dataclasses import dataclass, field

# Wall seconds per simulated second before a scenario of the kind has finished on this
# machine [E]: `gbtest bench plant` and `bench loop` figures on a laptop of two cores.
DEFAULT_S_PER_SIM_S = {"acausal": 1.0, "causal": 0.05, "drivetrain": 0.05}
FALLBACK_S_PER_SIM_S = 0.5  # a model the table does not know [E]


RECENT = 200  # the finished scenarios of a kind whose costs its rate is the median of


@dataclass
class _Cost:
    # s per simulated s of the kind's latest scenarios, kernels compiled (``warm``) and each
    # worker's first: a sweep of 10,000 keeps its latest RECENT, not 10,000
    warm: deque[float] = field(default_factory=lambda: deque(maxlen=RECENT))
    first: deque[float] = field(default_factory=lambda: deque(maxlen=RECENT))


@dataclass(frozen=True)
class Job:
    """What the estimate knows of a scenario before it runs."""

    kind: str  # "model/controller"
    duration_s: float  # simulated


class Estimate:
    """Told of starts, progress and ends (from any thread); says the time left. It keeps,
    per kind, how many of the scenarios not yet started have each duration, so the time
    left costs the same to work out after 10 scenarios as after 10,000."""

    def __init__(self, jobs: list[Job], workers: int) -> None:
        self.jobs = jobs
        self.workers = max(1, workers)
        self._lock = threading.Lock()
        self._reached: dict[int, float] = {}  # running job: simulated s reached
        self._ended = bytearray(len(jobs))  # 1: the job ended
        self._waiting: dict[str, Counter[float]] = {}  # kind: durations of jobs not started
        for job in jobs:
            self._waiting.setdefault(job.kind, Counter())[job.duration_s] += 1
        self._pending = len(jobs)
        self._costs: dict[str, _Cost] = {}
        self._seen_workers: set[str] = set()

    def _started(self, index: int) -> None:
        job = self.jobs[index]
        waiting = self._waiting[job.kind]
        waiting[job.duration_s] -= 1
        if not waiting[job.duration_s]:
            del waiting[job.duration_s]

    def progressed(self, index: int, t_s: float) -> None:
        with self._lock:
            if self._ended[index]:
                return
            if index not in self._reached:
                self._started(index)
            self._reached[index] = t_s

    def finished(self, index: int, wall_s: float | None, worker: str) -> None:
        """Job ``index`` ended after ``wall_s`` on ``worker`` (None: it broke off)."""
        with self._lock:
            if self._ended[index]:
                return
            self._ended[index] = 1
            self._pending -= 1
            if self._reached.pop(index, None) is None:
                self._started(index)
            job = self.jobs[index]
            if wall_s is None or job.duration_s <= 0:
                return
            cost = self._costs.setdefault(job.kind, _Cost())
            first = worker not in self._seen_workers
            self._seen_workers.add(worker)
            (cost.first if first else cost.warm).append(wall_s / job.duration_s)

    def rate(self, kind: str) -> float:
        """Wall seconds per simulated second of a kind."""
        cost = self._costs.get(kind)
        if cost is not None and (cost.warm or cost.first):
            return statistics.median(cost.warm or cost.first)
        return DEFAULT_S_PER_SIM_S.get(kind.split("/")[0], FALLBACK_S_PER_SIM_S)

    def left_s(self) -> float | None:
        """Wall time left (None when nothing is left)."""
        with self._lock:
            if not self._pending:
                return None
            rates = {kind: self.rate(kind) for kind in self._waiting}
            running = [rates[self.jobs[i].kind] * max(self.jobs[i].duration_s - t, 0.0)
                       for i, t in self._reached.items()]  # fmt: skip
            total = sum(running) + sum(
                rates[kind] * d * n for kind, waiting in self._waiting.items()
                for d, n in waiting.items()
            )  # fmt: skip
            longest = max(
                [*running] + [rates[kind] * max(waiting) for kind, waiting in
                              self._waiting.items() if waiting] + [0.0]
            )  # fmt: skip
            pending = self._pending
        # the work spread over the workers, but no sooner than the longest single scenario
        return max(total / min(self.workers, pending), longest)
