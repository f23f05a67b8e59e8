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
from dataclasses import dataclass, field

# Wall seconds per simulated second before a scenario of the kind has finished on this
# machine [E]: `gbtest bench plant` and `bench loop` figures on a laptop of two cores.
DEFAULT_S_PER_SIM_S = {"acausal": 1.0, "causal": 0.05, "drivetrain": 0.05}
FALLBACK_S_PER_SIM_S = 0.5  # a model the table does not know [E]


@dataclass
class _Cost:
    warm: list[float] = field(default_factory=list)  # s per simulated s, kernels compiled
    first: list[float] = field(default_factory=list)  # a worker's first scenario


@dataclass(frozen=True)
class Job:
    """What the estimate knows of a scenario before it runs."""

    kind: str  # "model/controller"
    duration_s: float  # simulated


class Estimate:
    """Told of starts, progress and ends (from any thread); says the time left."""

    def __init__(self, jobs: list[Job], workers: int) -> None:
        self.jobs = jobs
        self.workers = max(1, workers)
        self._lock = threading.Lock()
        self._reached: dict[int, float] = {}  # running job: simulated s reached
        self._ended: set[int] = set()
        self._costs: dict[str, _Cost] = {}
        self._seen_workers: set[str] = set()

    def progressed(self, index: int, t_s: float) -> None:
        with self._lock:
            if index not in self._ended:
                self._reached[index] = t_s

    def finished(self, index: int, wall_s: float | None, worker: str) -> None:
        """Job ``index`` ended after ``wall_s`` on ``worker`` (None: it broke off)."""
        with self._lock:
            self._ended.add(index)
            self._reached.pop(index, None)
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
            pending = [
                (job, self._reached.get(i, 0.0))
                for i, job in enumerate(self.jobs)
                if i not in self._ended
            ]
            if not pending:
                return None
            each = [self.rate(job.kind) * max(job.duration_s - t, 0.0) for job, t in pending]
        # the work spread over the workers, but no sooner than the longest single scenario
        return max(sum(each) / min(self.workers, len(each)), max(each))
