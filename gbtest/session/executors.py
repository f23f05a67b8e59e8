"""Where the variants of a run execute: in this process (``-j 1``), in local worker
processes (``-j N``), or on a Dask cluster (``--cluster tcp://HOST:8786``, or ``--cluster
local`` for a ``distributed.LocalCluster`` on this machine).

Every executor runs a pure function of one job (``variant.run_task`` for a variant of
``gbtest run``, ``build.build_task`` for a golden trace of ``gbtest reference build``) and
yields each outcome as it finishes; what differs is only where the function runs. The
distributed engine is Dask's, an optional extra (``pip install -e ".[cluster]"``): gbtest
does not grow a scheduler of its own.
"""

from __future__ import annotations

import ctypes
import importlib
import logging
import multiprocessing
import os
import re
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any, Protocol, TypeVar

from gbtest import progress
from gbtest.errors import GbtestError, SimulationError

CONNECT_TIMEOUT_S = 10.0  # for a scheduler (and its first worker) to answer
# Jobs handed out ahead of their outcomes, per worker: enough that no worker waits for the
# client, few enough that the client (and a LocalCluster's scheduler, which runs in it)
# holds a bounded number of jobs and results whatever the sweep's size. An outcome is let
# go as soon as it is yielded.
AHEAD_PER_WORKER = 4
MIN_AHEAD = 8
_ADDRESS = re.compile(r"tcp://[^:/\s]+:\d+")


class ClusterUnavailable(GbtestError):
    """The Dask scheduler does not answer or has no workers (exit code 3: infrastructure)."""

    exit_code = 3


@dataclass
class Outcome:
    """What a worker returns: the result or the error, and where and when it ran."""

    index: int
    # what the job's function made (a ScenarioResult, a golden trace's path): the executors
    # carry any job's result, and each caller reads the one its function makes
    result: Any = None
    error: GbtestError | None = None
    files: dict[str, bytes] = field(default_factory=dict)  # shipped: path in the run folder
    worker: str = ""  # host:pid
    started: float = 0.0  # time.time() on the worker
    compute_s: float = 0.0  # the whole job on the worker, parse to written reports


def portable(exc: GbtestError) -> GbtestError:
    """The error as one that survives pickling (InputError's constructor takes three
    arguments, which unpickling would not give it), with its exit code and partial trace."""
    e = GbtestError(str(exc))
    e.exit_code = exc.exit_code
    for kept in ("trace", "can_messages", "can_start"):  # what the run recorded so far
        if getattr(exc, kept, None) is not None:
            setattr(e, kept, getattr(exc, kept))
    return e


class Job(Protocol):
    """What an executor needs of a job besides the function that runs it."""

    @property
    def index(self) -> int: ...  # its position in the list of jobs, returned in its outcome

    @property
    def file(self) -> str: ...  # where it came from, for the message when its worker dies

    @property
    def key(self) -> str: ...  # its name on a Dask scheduler


J = TypeVar("J", bound=Job)


class Executor(Protocol):
    ships: bool  # its workers do not share this machine's run folder: they return the files

    def run(
        self, work: Callable[[J], Outcome], jobs: Sequence[J], updates: progress.Sink | None = None
    ) -> Iterator[Outcome]:
        """Each job's outcome as it finishes; ``updates`` hears the running jobs' progress
        (gbtest.progress) where the executor can carry it."""
        ...

    def close(self) -> None: ...


class InProcess:
    """One variant after the other, here (and the only choice for hardware runs)."""

    ships = False

    def run(
        self, work: Callable[[J], Outcome], jobs: Sequence[J], updates: progress.Sink | None = None
    ) -> Iterator[Outcome]:
        progress.set_sink(updates)
        try:
            for job in jobs:
                yield work(job)
        finally:
            progress.set_sink(None)

    def close(self) -> None:
        pass


def _failed(job: Job, exc: BaseException) -> Outcome:
    """A worker that died (or could not take the job) must not cost the run its report."""
    err = SimulationError(f"{job.file}: worker failed: {type(exc).__name__}: {exc}")
    return Outcome(job.index, error=err)


PR_SET_PDEATHSIG = 1  # linux/prctl.h


def die_with_parent(parent: int | None = None) -> None:
    """In a worker process: end when the process that started it (``parent``; None: whichever
    it is now) ends, a SIGKILL included, instead of living on as an orphan blocked writing
    to a dead pipe. Linux has the kernel do it (``PR_SET_PDEATHSIG``); elsewhere a thread
    watches the parent's pid."""
    parent = os.getppid() if parent is None else parent
    if sys.platform == "linux":
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    else:
        threading.Thread(target=_watch_parent, args=(parent,), daemon=True).start()
    if os.getppid() != parent:  # it died before the kernel was told
        os._exit(1)


def _watch_parent(parent: int) -> None:
    while os.getppid() == parent:
        time.sleep(1.0)
    os._exit(1)


def _start_worker(parent: int, updates: Any) -> None:
    """A pool worker's start: it dies with the client, and its scenarios' progress goes on
    the client's queue (None: nowhere)."""
    die_with_parent(parent)
    progress.set_sink(updates.put if updates is not None else None)


def _relay(updates: Any, sink: progress.Sink) -> None:
    """In the client: the workers' progress from their queue to ``sink``, until a None."""
    while (update := updates.get()) is not None:
        sink(update)


Fut = TypeVar("Fut")


def _hand_out(futures: dict[Fut, J], waiting: Iterator[J], ahead: int,
              submit: Callable[[J], Fut]) -> None:  # fmt: skip
    """Submit jobs until ``ahead`` are out."""
    while len(futures) < ahead:
        job = next(waiting, None)
        if job is None:
            return
        futures[submit(job)] = job


class Processes:
    """Worker processes on this machine (concurrent.futures), which die with this one."""

    ships = False

    def __init__(self, jobs: int) -> None:
        self.jobs = jobs

    def run(
        self, work: Callable[[J], Outcome], jobs: Sequence[J], updates: progress.Sink | None = None
    ) -> Iterator[Outcome]:
        # forked: the workers start with gbtest imported and are this process's children,
        # which die_with_parent relies on (a fork server would be their parent instead)
        context: Any = multiprocessing.get_context("fork" if sys.platform == "linux" else None)
        queue = context.Queue() if updates is not None else None
        relay = None
        if queue is not None and updates is not None:
            relay = threading.Thread(target=_relay, args=(queue, updates), daemon=True)
            relay.start()
        try:
            with ProcessPoolExecutor(
                max_workers=self.jobs, mp_context=context, initializer=_start_worker,
                initargs=(os.getpid(), queue),
            ) as pool:  # fmt: skip
                futures: dict[Future[Outcome], J] = {}
                waiting = iter(jobs)
                ahead = max(MIN_AHEAD, AHEAD_PER_WORKER * self.jobs)
                try:
                    _hand_out(futures, waiting, ahead, lambda job: pool.submit(work, job))
                    while futures:
                        done, _ = wait(futures, return_when=FIRST_COMPLETED)
                        for fut in sorted(done, key=lambda f: futures[f].index):
                            job = futures.pop(fut)
                            _hand_out(futures, waiting, ahead, lambda job: pool.submit(work, job))
                            try:
                                outcome = fut.result()
                            except Exception as exc:
                                outcome = _failed(job, exc)
                            del fut  # its result goes with the outcome
                            yield outcome
                finally:
                    for fut in futures:
                        fut.cancel()
        finally:
            if queue is not None and relay is not None:
                queue.put(None)
                relay.join(timeout=1.0)

    def close(self) -> None:
        pass


@contextmanager
def _sigint_ignored() -> Iterator[None]:
    """Processes started inside inherit SIGINT ignored. A terminal's Ctrl-C reaches the whole
    process group: the client alone should handle it (cancel, close the cluster, keep the
    reports), not each worker with a traceback of its own."""
    try:
        old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    except ValueError:  # not the main thread: leave the signals alone
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


# On two cores every background task of a worker slows the variants it runs beside.
LOCAL_CLUSTER_CONFIG = {
    # forked, not spawned, workers start with gbtest, numpy and scipy imported, as -j's pool
    # workers do (spawned ones import them again: about 1 s each)
    "distributed.worker.multiprocessing-method": "fork",
    # the nannies' memory checks (10 Hz), the system monitor (2 Hz) and the statistical
    # profiler (100 Hz) take CPU beside the variants; a sweep needs none of them
    "distributed.worker.memory.monitor-interval": "2s",
    "distributed.admin.system-monitor.interval": "5s",
    "distributed.worker.profile.enabled": False,
    # each worker dies with this process (a SIGKILL of it included) from its start on
    "distributed.worker.preload": ["gbtest.session.dask_preload"],
}


class DaskCluster:
    """A Dask scheduler's workers: a LocalCluster of worker processes on loopback, or any
    scheduler at tcp://HOST:PORT whose workers have gbtest installed."""

    def __init__(self, address: str, workers: int = 2) -> None:
        try:
            # untyped for mypy: Dask's constructors carry no annotations
            distributed: Any = importlib.import_module("distributed")
        except ImportError:
            raise GbtestError(
                '--cluster: needs Dask\'s distributed scheduler: pip install -e ".[cluster]"'
            ) from None
        self.cluster: Any = None
        if address == "local":
            # one thread per worker process: a variant is CPU-bound Python. The scheduler's
            # HTTP server takes any free port (its default 8787 may be another cluster's).
            dask: Any = importlib.import_module("dask")
            try:
                with _sigint_ignored(), dask.config.set(LOCAL_CLUSTER_CONFIG):
                    self.cluster = distributed.LocalCluster(
                        n_workers=workers, threads_per_worker=1, processes=True,
                        host="127.0.0.1", dashboard_address=":0", silence_logs=logging.ERROR,
                    )  # fmt: skip
            except (OSError, RuntimeError, TimeoutError) as exc:
                raise ClusterUnavailable(
                    f"--cluster local: the LocalCluster did not start ({type(exc).__name__}: {exc})"
                ) from None
            address = self.cluster.scheduler_address
            self.ships = False  # its workers share this machine's run folder
        elif _ADDRESS.fullmatch(address):
            self.ships = True  # a remote worker's file system is not ours
        else:
            raise GbtestError(f"--cluster: {address!r}: expected tcp://HOST:PORT or local")
        self.address = address
        try:
            self.client: Any = distributed.Client(address, timeout=CONNECT_TIMEOUT_S)
        except (OSError, TimeoutError) as exc:
            self.close()
            raise ClusterUnavailable(
                f"--cluster {address}: no Dask scheduler answers "
                f"within {CONNECT_TIMEOUT_S:g} s ({type(exc).__name__})"
            ) from None
        try:
            self.client.wait_for_workers(1, timeout=CONNECT_TIMEOUT_S)
        except (OSError, TimeoutError):
            self.close()
            raise ClusterUnavailable(
                f"--cluster {address}: the scheduler has no workers after {CONNECT_TIMEOUT_S:g} s"
            ) from None

    def run(
        self, work: Callable[[J], Outcome], jobs: Sequence[J], updates: progress.Sink | None = None
    ) -> Iterator[Outcome]:
        # a cluster's workers tell nothing before they finish: ``updates`` hears nothing
        completed: Any = importlib.import_module("distributed").as_completed()
        futures: dict[Any, J] = {}
        waiting = iter(jobs)
        workers = len(self.client.scheduler_info().get("workers", {})) or 1
        ahead = max(MIN_AHEAD, AHEAD_PER_WORKER * workers)

        def submit(job: J) -> Any:
            # the jobs' keys name what runs in the scheduler's view
            fut = self.client.submit(work, job, key=job.key, pure=False)
            completed.add(fut)
            return fut

        try:
            _hand_out(futures, waiting, ahead, submit)
            for fut in completed:
                job = futures.pop(fut)
                _hand_out(futures, waiting, ahead, submit)
                try:
                    outcome = fut.result()
                except Exception as exc:
                    outcome = _failed(job, exc)
                # dropped, the future lets the scheduler and its worker forget the result
                fut.release()
                del fut
                yield outcome
        finally:
            self.client.cancel(list(futures))

    def close(self) -> None:
        client = getattr(self, "client", None)
        if client is not None:
            client.close()
        if self.cluster is not None:
            self.cluster.close()
            self.cluster = None


X = TypeVar("X")
R = TypeVar("R")
_held: Any = None  # a worker process's shared object (Batches)


def _hold(shared: object) -> None:
    global _held
    _held = shared


def _attempt(fn: Callable[[Any, Any], Any], shared: Any, x: Any) -> tuple[bool, Any]:
    """fn(shared, x), or the gbtest error it raised as one that survives pickling (an
    InputError would break a process pool, and Dask would log its traceback)."""
    try:
        return True, fn(shared, x)
    except GbtestError as exc:
        return False, portable(exc)


def _attempt_held(call: tuple[Callable[[Any, Any], Any], Any]) -> tuple[bool, Any]:
    fn, x = call
    return _attempt(fn, _held, x)


def _results(attempts: Iterable[tuple[bool, Any]]) -> list[Any]:
    out = []
    for ok, value in attempts:
        if not ok:
            raise value
        out.append(value)
    return out


class Batches:
    """``fn(shared, x)`` for each ``x`` of a batch, the results in order: here, in ``jobs``
    worker processes, or on a Dask cluster (``cluster``: local or tcp://HOST:PORT, as
    ``gbtest run --cluster``); ``shared`` (a fit's problem: scenario, recording, plant
    parameters) goes to each worker once. For searches that need a whole batch before the
    next (a fit's Jacobian, a tuning scan), where the executors above stream a run's
    variants. The workers read the files ``shared`` and ``x`` name at the paths they have
    here: a LocalCluster, or hosts that share this machine's checkout at the same path."""

    def __init__(
        self, shared: object, jobs: int = 1, cluster: str | None = None, workers: int = 2
    ) -> None:
        self.shared = shared
        self._pool: ProcessPoolExecutor | None = None
        self._dask: DaskCluster | None = None
        if cluster is not None:
            self._dask = DaskCluster(cluster, workers)
            try:
                self._remote = self._dask.client.scatter(shared, broadcast=True)
            except BaseException:
                self._dask.close()
                raise
        elif jobs > 1:
            self._pool = ProcessPoolExecutor(jobs, initializer=_hold, initargs=(shared,))

    def map(self, fn: Callable[[Any, X], R], xs: Sequence[X]) -> list[R]:
        if self._dask is not None:
            client = self._dask.client
            futures = [client.submit(_attempt, fn, self._remote, x, pure=False) for x in xs]
            try:
                return _results(client.gather(futures))
            finally:
                client.cancel(futures)  # none left on the scheduler, whatever happened
        if self._pool is not None:
            return _results(self._pool.map(_attempt_held, [(fn, x) for x in xs]))
        return [fn(self.shared, x) for x in xs]

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown()
        if self._dask is not None:
            self._dask.close()


def make_executor(jobs: int, cluster: str | None, workers: int) -> Executor:
    """-j N worker processes, or a Dask cluster (local, or tcp://HOST:PORT)."""
    if cluster is not None:
        return DaskCluster(cluster, workers)
    return Processes(jobs) if jobs > 1 else InProcess()
