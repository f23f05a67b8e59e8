"""``gbtest reference build``: each plant scenario run on each plant model asked for (the
acausal reference and the causal model) and stored as its golden trace with its provenance
(``scoring.golden``), in a folder per model, on the executors of ``gbtest run`` (``-j 1``
here, ``-j N`` worker processes)."""

from __future__ import annotations

import os
import socket
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from gbtest.errors import GbtestError, SimulationError
from gbtest.run.runner import run_scenario
from gbtest.scenario.load import collect
from gbtest.scenario.model import Scenario
from gbtest.scoring import golden
from gbtest.scoring.signals import sets_of
from gbtest.session.executors import Outcome, make_executor, portable
from gbtest.session.selection import load_files

MODELS_BUILT = {"acausal": ("acausal",), "causal": ("causal",), "both": ("acausal", "causal")}


@dataclass(frozen=True)
class BuildTask:
    index: int
    scenario: Scenario
    folder: Path  # where the golden traces go (a folder per model below it)
    model: str

    @property
    def file(self) -> str:
        return self.scenario.file

    @property
    def key(self) -> str:
        return f"gbtest-golden-{self.model}-{self.scenario.name}-{self.index}"


def build_task(task: BuildTask) -> Outcome:
    """One golden trace, in a worker: its stored path as the result, or the gbtest error."""
    started, t0 = time.time(), time.perf_counter()
    out = Outcome(task.index, worker=f"{socket.gethostname()}:{os.getpid()}", started=started)
    sc = task.scenario
    try:
        r = run_scenario(sc, task.model)
        prov = golden.provenance(sc, r.stats, task.model)
        where = task.folder / task.model
        out.result = golden.store(where, sc.name, r.trace, prov, sets_of(sc).kept)
    except GbtestError as exc:
        out.error = portable(exc)
    except Exception as exc:  # a bug in one build must not stop the others
        out.error = SimulationError(f"{sc.file}: internal error: {type(exc).__name__}: {exc}")
    out.compute_s = time.perf_counter() - t0
    return out


@dataclass(frozen=True)
class Built:
    """A golden trace stored (``path``) or not (``error``), and the build's progress."""

    done: int
    total: int
    name: str
    model: str
    path: Path | None = None
    error: GbtestError | None = None


@dataclass(frozen=True)
class BuildReport:
    count: int  # plant scenarios, built or not
    folder: Path
    failed: bool  # a file did not load or a build failed

    @property
    def exit_code(self) -> int:
        return 2 if self.failed else 0


def build_references(
    paths: Sequence[str],
    folder: Path,
    jobs: int,
    refused: Callable[[Path, GbtestError], None],
    emit: Callable[[Built], None],
    models: str = "both",
) -> BuildReport:
    """Build the golden trace of every plant scenario of ``paths`` (drivetrain scenarios
    have none) on each of ``models`` (acausal, causal or both) into ``folder/<model>``;
    ``refused`` hears of each file that did not load (first), ``emit`` of each build as it
    finishes."""
    if models not in MODELS_BUILT:
        raise GbtestError(f"--model: expected acausal, causal or both, got {models!r}")
    loaded = load_files(collect(list(paths)))
    for f, exc in loaded.bad:
        refused(f, exc)
    plant = [v.scenario for v in loaded.variants if v.scenario.model != "drivetrain"]
    failed = bool(loaded.bad)
    executor = make_executor(jobs, None, 1)
    try:
        jobs_of = [(sc, m) for m in MODELS_BUILT[models] for sc in plant]
        tasks = [BuildTask(i, sc, folder, m) for i, (sc, m) in enumerate(jobs_of)]
        for done, outcome in enumerate(executor.run(build_task, tasks), 1):
            sc, m = jobs_of[outcome.index]
            emit(Built(done, len(tasks), sc.name, m, outcome.result, outcome.error))
            failed = failed or outcome.error is not None
    finally:
        executor.close()
    return BuildReport(len(tasks), folder, failed)
