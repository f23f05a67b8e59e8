"""Executors run any job's function: in this process or in worker processes, and a job
that breaks its worker costs that job an error, not the run."""

from __future__ import annotations

import os
import pickle
from dataclasses import dataclass

import pytest

from gbtest.errors import GbtestError, InputError
from gbtest.session.executors import (
    Batches,
    InProcess,
    Outcome,
    Processes,
    make_executor,
    portable,
)


@dataclass(frozen=True)
class _Job:
    index: int
    file: str = "job.toml"

    @property
    def key(self) -> str:
        return f"job-{self.index}"


def _square(job: _Job) -> Outcome:
    if job.index == 2:
        raise RuntimeError("the worker lost this job")
    return Outcome(job.index, result=(job.index**2, os.getpid()))


def test_in_process_runs_in_order_here() -> None:
    ex = make_executor(1, None, 2)
    assert isinstance(ex, InProcess) and not ex.ships
    outcomes = list(ex.run(_square, [_Job(0), _Job(1), _Job(3)]))
    assert [o.result for o in outcomes] == [(0, os.getpid()), (1, os.getpid()), (9, os.getpid())]


def test_processes_turn_a_lost_job_into_its_error() -> None:
    ex = make_executor(2, None, 2)
    assert isinstance(ex, Processes)
    outcomes = {o.index: o for o in ex.run(_square, [_Job(k) for k in range(4)])}
    assert set(outcomes) == {0, 1, 2, 3}
    lost = outcomes.pop(2).error
    assert lost is not None and lost.exit_code == 1
    assert str(lost) == "job.toml: worker failed: RuntimeError: the worker lost this job"
    assert all(o.error is None and o.result[0] == o.index**2 for o in outcomes.values())
    assert all(o.result[1] != os.getpid() for o in outcomes.values())  # they ran elsewhere


def test_an_error_travels_between_processes_with_its_exit_code_and_partial_trace() -> None:
    # InputError's constructor takes three arguments: plain pickling would call it with one
    # (unless a library such as distributed has patched exception pickling)
    err = InputError("s.toml", "scenario.name", "expected a string")
    err.exit_code = 3
    err.trace = {"t": [0.0, 0.001]}  # type: ignore[attr-defined]
    back = pickle.loads(pickle.dumps(portable(err)))
    assert type(back) is GbtestError and str(back) == "s.toml: scenario.name: expected a string"
    assert back.exit_code == 3 and back.trace == {"t": [0.0, 0.001]}


def _scaled(shared: dict[str, float], x: float) -> tuple[float, int]:
    if x < 0.0:
        raise InputError("point.toml", "x", f"expected x >= 0, got {x:g}")
    return shared["k"] * x, os.getpid()


def test_a_batch_gives_each_points_result_in_order_wherever_it_runs() -> None:
    shared = {"k": 3.0}
    xs = [0.5, 1.0, 2.0, 4.0, 8.0]
    want = [3.0 * x for x in xs]
    seen: dict[str, set[int]] = {}
    for where, kwargs in (("here", {}), ("processes", {"jobs": 2}),
                          ("cluster", {"cluster": "local", "workers": 2})):  # fmt: skip
        batch = Batches(shared, **kwargs)  # type: ignore[arg-type]
        try:
            got = batch.map(_scaled, xs)
            # a point's error comes back as the error it is, one line, the batch usable
            with pytest.raises(GbtestError, match=r"point\.toml: x: expected x >= 0, got -1"):
                batch.map(_scaled, [1.0, -1.0])
            assert batch.map(_scaled, [1.0])[0][0] == 3.0
        finally:
            batch.close()
        assert [v for v, _ in got] == want, where
        seen[where] = {pid for _, pid in got}
    assert seen["here"] == {os.getpid()}
    # in other processes, which had the shared object without its being an argument
    assert os.getpid() not in seen["processes"] | seen["cluster"]
