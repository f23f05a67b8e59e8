"""``gbtest run``: many scenarios and sweeps from the command line's options to a report
folder, as two steps.

``prepare(request)`` checks the options and the files, selects the variants (-k,
--variant), plans a resumed run and chooses the executor; every refusal is a
``GbtestError`` raised before anything is written. ``execute(suite, emit)`` runs the
variants, writes summary.json, junit.xml and report.html, tells ``emit`` what happens as it
happens (the events below) and returns the results table and the timings;
``exit_code(report)`` says what the shell gets.

A Ctrl-C stops the run and keeps the reports of what finished (exit code 130).
"""

from __future__ import annotations

import dataclasses
import time
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from gbtest import progress
from gbtest.can.record import CAN_LOG_FORMATS
from gbtest.errors import GbtestError, InputError
from gbtest.paths import is_dir
from gbtest.plant.models import MODELS
from gbtest.report.html import MAX_SWEEP_PLOTS, build_html
from gbtest.report.rerun import _rr as rerun_sdk
from gbtest.report.summary import SummaryWriter, new_run_dir, read_earlier
from gbtest.run import realtime
from gbtest.run.realtime import RtSettings
from gbtest.run.runner import LoopChoice
from gbtest.scenario.load import parameters_from, read_parameter_file
from gbtest.scenario.model import Scenario
from gbtest.schema import Entry, Json
from gbtest.session import resume, viewer
from gbtest.session.eta import Estimate, Job
from gbtest.session.executors import Executor, Outcome, make_executor
from gbtest.session.options import bus_choice, check_tolerances, one_of
from gbtest.session.rows import VERDICTS, Row, Rows
from gbtest.session.run_folder import FolderLock, WriteFailed, check_writable, write_failed
from gbtest.session.selection import Loaded, Pick, load_files, scenario_files, select
from gbtest.session.variant import RunOptions, Task, how, run_task
from gbtest.trace import TRACE_FORMATS

CONTROLLERS = ("virtual", "hardware")


@dataclass(frozen=True)
class RunRequest:
    """The options of ``gbtest run`` (None: not given)."""

    paths: list[str]
    keyword: str | None = None  # -k
    variants: tuple[str, ...] = ()  # --variant, ids or id prefixes
    out: Path | None = None
    controller: str | None = None
    bus: str | None = None
    bitrate: int | None = None
    config: Path | None = None
    realtime: bool = False
    jobs: int = 1
    cluster: str | None = None
    workers: int = 2
    model: str | None = None
    seed: int | None = None
    against: Path | None = None
    p_tol: float = 0.3  # bar
    time_tol: float = 0.01  # s
    resume: bool = False
    rerun: bool = False
    can_log: str = "both"  # blf | asc | both
    report_only: bool = False  # --against: a run off its golden's tube does not fail
    marker: str | None = None  # -m: an expression over tags
    last_failed: bool = False  # --lf: only the scenarios the last run failed
    maxfail: int | None = None  # -x / --maxfail N: stop after this many failures
    trace_format: str = "both"  # npz | mf4 | both
    rerun_live: str | None = None  # auto | viewer | web | the address of a viewer open
    rt: RtSettings | None = None  # a paced run's real-time settings (None: the defaults)
    parameters: Path | None = None  # --parameters: a [parameters] file over every scenario's


# What execute tells as it goes.
@dataclass(frozen=True)
class FileRefused:
    """A file that did not load (the others run)."""

    file: Path
    error: GbtestError


@dataclass(frozen=True)
class Begun:
    """The variants start: how many, how many at once."""

    total: int
    parallel: int


@dataclass(frozen=True)
class Resuming:
    kept: int
    to_run: int


@dataclass(frozen=True)
class Finished:
    """A variant finished: its verdict (or error), and the run's progress."""

    done: int
    total: int
    name: str
    verdict: str  # pass | fail | xfail | error
    run_id: str
    wall_s: float | None = None  # None for an error
    left_s: float | None = None  # at the pace so far; None when nothing is known
    error: GbtestError | None = None
    index: int = -1  # its task's, as in its progress updates


@dataclass(frozen=True)
class Progress:
    """A running variant's simulated time (from any thread: the client's or the relay of the
    worker processes' updates), and the run's time left."""

    update: progress.Update
    left_s: float | None


@dataclass(frozen=True)
class Interrupted:
    done: int
    total: int


@dataclass(frozen=True)
class Note:
    """Something the run tells once: what --lf found, why it stopped early."""

    text: str


Event = FileRefused | Resuming | Begun | Finished | Progress | Interrupted | Note


@dataclass
class RunReport:
    rows: list[Row]  # bad files first, then the selected variants in the files' order
    out: Path
    total_s: float  # the whole run, from the options checked to report.html written
    work_s: float  # the scenarios' run time
    writing_s: float  # the reports' share of it, and the client's writing
    interrupted: bool = False
    infra: bool = False  # the bus, the controller or the cluster went away
    bad_input: bool = False  # a bad file, or a variant with bad input
    # every verdict's count where ``rows`` lists only some (a large run: ``session.rows``)
    tally: dict[str, int] | None = None

    @property
    def counts(self) -> dict[str, int]:
        if self.tally is not None:
            return {v: self.tally.get(v, 0) for v in VERDICTS}
        return {v: sum(1 for r in self.rows if r.verdict == v) for v in VERDICTS}

    @property
    def unlisted(self) -> int:
        """The variants the rows leave out (passes of a large run, failures past the cap)."""
        return sum(self.counts.values()) - len(self.rows)


def exit_code(report: RunReport) -> int:
    """130 interrupted (128 + SIGINT, as shells report it), 3 infrastructure, 2 bad input,
    1 a scenario failed or broke off, else 0."""
    if report.interrupted:
        return 130
    if report.infra:
        return 3
    if report.bad_input:
        return 2
    counts = report.counts
    return 1 if counts["fail"] or counts["error"] else 0


@dataclass
class Suite:
    """A run checked and planned, its executor ready."""

    request: RunRequest
    loaded: Loaded
    picks: list[Pick]
    plan: resume.Plan
    options: RunOptions  # the command line's part of the tasks, without the run folder
    executor: Executor
    sweeps: Json  # each sweep's layout for the report, earlier ones included
    t_start: float  # when the options were taken
    told: str | None = None  # what --lf found, to tell as the run begins

    @property
    def paced(self) -> bool:
        """Whether the run is paced to the wall clock (real time, a hardware controller):
        nothing may redraw a screen from another thread while it runs."""
        return (
            self.request.realtime
            or self.options.loop.controller == "hardware"
            or any(s.pick.scenario.controller == "hardware" for s in self.plan.todo)
        )

    @property
    def parallel(self) -> int:
        """How many variants run at once."""
        return self.request.workers if self.request.cluster is not None else self.request.jobs


def prepare(req: RunRequest) -> Suite:
    """Check the options and the files, select and plan; nothing is written yet."""
    t_start = time.perf_counter()
    one_of("--controller", req.controller, CONTROLLERS)
    one_of("--model", req.model, MODELS)
    one_of("--can-log", req.can_log, tuple(CAN_LOG_FORMATS))
    one_of("--trace-format", req.trace_format, tuple(TRACE_FORMATS))
    if req.cluster is not None and req.jobs > 1:
        raise GbtestError("-j: with --cluster the cluster's workers run the variants "
                          "(--workers N for a local one)")  # fmt: skip
    rt = req.rt if req.rt is not None else RtSettings()
    realtime.check(rt)
    choice = LoopChoice(req.controller, bus_choice(req.bus, req.bitrate, req.config),
                        req.realtime, req.seed, rt)  # fmt: skip
    if req.rerun or req.rerun_live is not None:
        rerun_sdk()  # the SDK is an extra: say so before running anything
    if req.rerun_live is not None:
        viewer.check(req.rerun_live)
    against = None
    if req.against is not None:
        if not is_dir(req.against):
            raise GbtestError(f"--against: no folder {req.against}")
        check_tolerances(req.p_tol, req.time_tol)
        against = (req.against, req.p_tol, req.time_tol, req.report_only)
    files = scenario_files(req.paths)
    if req.resume and req.out is None:
        raise GbtestError("--resume: name the run folder to resume with --out")
    earlier: list[Entry] = []
    old_sweeps: Entry = {}
    if req.resume and req.out is not None:
        earlier, old_sweeps = read_earlier(req.out)
    options = RunOptions(choice, req.model, None, against, req.rerun or req.rerun_live is not None,
                         can_log=CAN_LOG_FORMATS[req.can_log],
                         trace_format=TRACE_FORMATS[req.trace_format])  # fmt: skip
    overlay = read_parameter_file(req.parameters) if req.parameters is not None else None
    with parameters_from(overlay):
        loaded = load_files(files, req.model)
    seeded = next((v for v in loaded.variants if "seed" in v.scenario.variant), None)
    if req.seed is not None and seeded is not None:
        raise GbtestError(f"--seed: the sweep {seeded.sweep} has a seed axis of its own "
                          "(matrix.seeds): leave --seed out")  # fmt: skip
    ids = [v.scenario.run_id(req.seed, *how(v.scenario, options)) for v in loaded.variants]
    wanted = [w.lower() for w in req.variants]
    names, told = last_failures(req.out) if req.last_failed else (None, None)
    picks = select(loaded.variants, ids, req.keyword, wanted, req.marker, names)
    if wanted and not picks:
        raise GbtestError(f"--variant: no variant with id {', '.join(wanted)} in "
                          f"{' '.join(req.paths)}")  # fmt: skip
    chosen = " ".join(f"{o} {v!r}" for o, v in (("-k", req.keyword), ("-m", req.marker)) if v)
    if chosen and not picks and not loaded.bad:
        raise GbtestError(f"{chosen}: selects none of the {len(loaded.variants)} "
                          f"scenarios in {' '.join(req.paths)} (name, tag or id)")  # fmt: skip
    if names is not None and not picks and not loaded.bad:
        raise GbtestError(f"--lf: none of the scenarios the last run failed ({told}) is in "
                          f"{' '.join(req.paths)}")  # fmt: skip
    if req.maxfail is not None and req.maxfail < 1:
        raise GbtestError(f"--maxfail: expected a number of failures >= 1, got {req.maxfail}")
    if picks:
        refuse_idle_options(req, [p.scenario for p in picks])
        refuse_twins([p.scenario for p in picks])
    planned = resume.plan(picks, earlier, first=len(loaded.bad))
    hardware = choice.controller == "hardware" or any(
        s.pick.scenario.controller == "hardware" for s in planned.todo
    )
    if (req.jobs > 1 or req.cluster is not None) and (hardware or req.realtime):
        raise GbtestError(
            "-j/--cluster: hardware and real-time runs are serial (one bus, paced to the wall "
            "clock): run them without -j and --cluster"
        )
    # last: every other refusal says more about what the user asked for
    check_writable(req.out if req.out is not None else Path("reports"))
    executor = make_executor(req.jobs, req.cluster, req.workers)
    sweeps = {**old_sweeps, **{name: info.as_dict() for name, info in loaded.sweeps.items()}}
    return Suite(req, loaded, picks, planned, options, executor, sweeps, t_start, told)


def last_failures(out: Path | None) -> tuple[set[str] | None, str]:
    """--lf: the names of the scenarios the last run failed or broke off in (None: it had
    none, run them all, as pytest does), and what it was: the newest run folder beside
    --out's (runs live side by side), else the newest in reports/."""
    base = out.parent if out is not None else Path("reports")
    runs = sorted(
        (p.parent for p in base.glob("*/summary.json") if out is None or p.parent != out),
        key=lambda p: p.stat().st_mtime,
    )
    if not runs:
        raise GbtestError(f"--lf: no earlier run in {base}/ to take the failures of")
    last = runs[-1]
    earlier, _ = read_earlier(last)
    failed = {e["name"] for e in earlier if e.get("verdict") in ("fail", "error")}
    if not failed:
        return None, f"{last}: none failed, running all"
    return failed, f"{last}: {len(failed)} failed"


def refuse_twins(scenarios: Sequence[Scenario]) -> None:
    """Two scenarios of one run with the same name are refused (exit 2): their traces, CAN
    logs and report sections are named after it and would overwrite each other."""
    seen: dict[str, str] = {}
    for sc in scenarios:
        if sc.name in seen:
            raise InputError(sc.file, "scenario.name", f"{sc.name!r} is also the name of a "
                             f"scenario in {seen[sc.name]}: names must differ in one run, "
                             "their reports would overwrite each other")  # fmt: skip
        seen[sc.name] = sc.file


def refuse_idle_options(req: RunRequest, scenarios: Sequence[Scenario]) -> None:
    """An option that none of the selected scenarios can honour is refused (exit 2), not
    ignored: `--controller hardware` on open-loop scenarios would run them without any
    controller and pass, and a bench user would believe the controller had."""
    closed = any(sc.controller != "none" for sc in scenarios)
    plants = any(sc.model != "drivetrain" for sc in scenarios)
    hardware = closed and (
        req.controller == "hardware" or any(sc.controller == "hardware" for sc in scenarios)
    )
    bus = "--bus" if req.bus is not None else "--config" if req.config is not None else "--bitrate"
    paced = req.realtime or hardware
    open_loop = "they are open loop (controller = 'none'): their inputs drive the actuators"
    for flag, given, applies, why in (
        (f"--controller {req.controller}", req.controller is not None, closed,
         f"{open_loop}, no controller runs"),
        ("--realtime", req.realtime, closed, f"{open_loop}; only a closed loop is paced"),
        (f"--model {req.model}", req.model is not None, plants,
         "they run on the drivetrain model, which has no plant to choose"),
        (bus, req.bus is not None or req.config is not None or req.bitrate is not None,
         hardware, "none runs against a hardware controller (--controller hardware)"),
        ("--rt-priority/--cpu/--rt-off", req.rt is not None, paced,
         "none is paced to the wall clock (--realtime, or a hardware controller)"),
    ):  # fmt: skip
        if given and not applies:
            named = ", ".join(sc.name for sc in scenarios[:3])
            more = f" and {len(scenarios) - 3} more" if len(scenarios) > 3 else ""
            raise GbtestError(f"{flag}: applies to none of the selected scenarios "
                              f"({named}{more}): {why}")  # fmt: skip


def run_suite(req: RunRequest, emit: Callable[[Event], None]) -> RunReport:
    return execute(prepare(req), emit)


def execute(suite: Suite, emit: Callable[[Event], None]) -> RunReport:
    """Run the planned variants, write the reports, tell ``emit`` as it goes; the run
    folder is locked while it does."""
    req, executor = suite.request, suite.executor
    shown = None
    if req.rerun_live is not None:
        try:
            shown = viewer.for_run(req.rerun_live)
        except BaseException:
            executor.close()
            raise
        emit(Note(f"streaming to the rerun viewer {shown.url}" if shown.page is None else
                  f"streaming to rerun's web viewer: open {shown.page} (served while the run "
                  "lasts; gbtest view RUN --web shows the recordings afterwards)"))  # fmt: skip
    try:
        return _locked(suite, emit, shown.url if shown is not None else None)
    finally:
        if shown is not None:
            shown.stop()


def _locked(suite: Suite, emit: Callable[[Event], None], live: str | None) -> RunReport:
    req, executor = suite.request, suite.executor
    out = req.out if req.out is not None else Path("reports")
    lock = FolderLock(out)
    try:
        out = req.out if req.out is not None else new_run_dir(Path("reports"))
        out.mkdir(parents=True, exist_ok=True)
        lock = FolderLock(out).acquire()
        writer = SummaryWriter(out, suite.plan.entries(), suite.sweeps)
    except OSError as exc:
        executor.close()
        lock.release()
        raise GbtestError(f"--out {out}: cannot write: {exc.strerror or exc}") from None
    except BaseException:
        executor.close()
        lock.release()
        raise
    try:
        return _execute(suite, emit, out, writer, live)
    finally:
        lock.release()


def _execute(
    suite: Suite, emit: Callable[[Event], None], out: Path, writer: SummaryWriter,
    live: str | None,
) -> RunReport:  # fmt: skip
    req, todo, executor = suite.request, suite.plan.todo, suite.executor
    rows = Rows(len(suite.loaded.bad) + len(suite.plan.kept) + len(todo))
    for k in suite.plan.kept:
        rows.put(k.position, _kept_row(k))
    report = RunReport([], out, 0.0, 0.0, 0.0)
    for n, (f, exc) in enumerate(suite.loaded.bad):
        emit(FileRefused(f, exc))
        writer.add_error(str(f), f.stem, str(exc), position=n)
        rows.put(n, Row(f.stem, "error", "", str(exc).splitlines()[0]))
        report.bad_input = True
    if req.resume and suite.plan.entries():  # also when only unselected entries stay
        emit(Resuming(len(suite.picks) - len(todo), len(todo)))
    if suite.told is not None:
        emit(Note(f"--lf: {suite.told}"))
    tasks = _tasks(suite, out, live)
    estimate = Estimate([_job(s.pick.scenario, suite.options) for s in todo], suite.parallel)

    def updated(u: progress.Update) -> None:
        estimate.progressed(u.index, u.t_s)
        emit(Progress(u, estimate.left_s()))

    done = failures = 0
    told: set[str] = set()  # the real-time settings a variant could not have, said
    report_s = 0.0  # the reports' share of the scenarios' run time
    failed: WriteFailed | None = None
    emit(Begun(len(todo), suite.parallel))
    try:
        for outcome in executor.run(run_task, tasks, updated):
            done += 1
            slot = todo[outcome.index]
            wall_s = outcome.result.wall_s if outcome.error is None else None
            # the whole job, its reports' writing included: what the time left is made of
            estimate.finished(outcome.index, outcome.compute_s if wall_s is not None else None,
                              outcome.worker)  # fmt: skip
            left = estimate.left_s()
            _store(out, outcome.files)
            row = _record(writer, slot, outcome, suite.options.can_log)
            rows.put(slot.position, row)
            emit(Finished(done, len(todo), row.name, row.verdict, slot.pick.run_id, wall_s,
                          left, outcome.error, outcome.index))  # fmt: skip
            refused = _refused(outcome)
            if refused and refused not in told:
                told.add(refused)  # once a run: every paced variant would say the same
                emit(Note(f"real-time settings left out: {refused}"))
            failures += row.verdict in ("fail", "error")
            if req.maxfail is not None and failures >= req.maxfail and done < len(todo):
                emit(Note(f"stopped after {failures} failed (--maxfail {req.maxfail}): "
                          f"{len(todo) - done} not run"))  # fmt: skip
                break
            if outcome.error is not None:
                if outcome.error.exit_code == 3:
                    report.infra = True
                    break  # the bus or the controller is gone: the rest cannot run either
                report.bad_input = report.bad_input or outcome.error.exit_code == 2
                continue
            report.work_s += outcome.result.wall_s
            report_s += outcome.result.stats.get("report_s", 0.0)
    except KeyboardInterrupt:
        emit(Interrupted(done, len(todo)))
        report.interrupted = True
    except OSError as exc:  # the disk filled (or failed) under the run
        failed = write_failed(out, exc)
    finally:
        executor.close()
        try:
            writer.close()
        except OSError as exc:
            failed = failed or write_failed(out, exc)
    if failed is not None:
        raise failed
    t_html = time.perf_counter()
    build_html(out, writer.plots)
    report.writing_s = report_s + writer.write_s + time.perf_counter() - t_html
    report.total_s = time.perf_counter() - suite.t_start
    report.rows, report.tally = rows.listed(), rows.tally
    return report


def _refused(outcome: Outcome) -> str:
    """The real-time settings a paced variant asked for and could not have, and why."""
    stats = outcome.result.realtime if outcome.error is None else None
    settings = stats.get("settings", {}) if isinstance(stats, dict) else {}
    return "; ".join(settings.get("refused", [])) if isinstance(settings, dict) else ""


def _kept_row(kept: resume.Kept) -> Row:
    e = kept.entry
    notes = "; ".join(e.get("failures", []))
    gears = " ".join(e.get("gear_sequence", []))
    return Row(kept.pick.scenario.name, e["verdict"], gears, f"(kept) {notes}".strip())


def _tasks(suite: Suite, out: Path, live: str | None) -> list[Task]:
    """One task per variant to run; a large sweep's get no plots where they run: report.html
    shows at most MAX_SWEEP_PLOTS of its variants' and draws those from their traces (a
    variant's plots take ~0.5 s, a short variant's run 10 ms); ``live``: the viewer they
    stream to."""
    ships = suite.executor.ships
    options = {
        plots: dataclasses.replace(suite.options, out=out, ship=ships, plots=plots, live=live)
        for plots in ("all", "none")
    }
    sizes = Counter(v.sweep for v in suite.loaded.variants)
    tasks = []
    for i, slot in enumerate(suite.plan.todo):
        v, sc = slot.pick.variant, slot.pick.scenario
        plots = "none" if v.sweep is not None and sizes[v.sweep] > MAX_SWEEP_PLOTS else "all"
        tasks.append(Task(i, v.doc, sc.file, sc.name, sc.variant, slot.pick.run_id,
                          options[plots]))  # fmt: skip
    return tasks


def _record(
    writer: SummaryWriter, slot: resume.Slot, outcome: Outcome, can_log: tuple[str, ...]
) -> Row:
    """One finished variant into the summary; its line of the table."""
    v, sc, rid, k = slot.pick.variant, slot.pick.scenario, slot.pick.run_id, slot.position
    of_sweep = {"sweep": v.sweep} if v.sweep else {}  # the heat maps find it by this
    if outcome.error is not None:
        err = outcome.error
        where = {"id": rid, "variant": sc.variant, **of_sweep}
        frames = getattr(err, "can_messages", None)
        can = (frames, getattr(err, "can_start", 0.0), can_log) if frames else None
        writer.add_error(sc.file, sc.name, str(err), getattr(err, "trace", None), k, where, can)
        return Row(sc.name, "error", "", str(err).splitlines()[0])
    r = outcome.result
    ran = {"worker": outcome.worker, "started": round(outcome.started, 4),
           "compute_s": round(outcome.compute_s, 4)}  # fmt: skip
    writer.add(r, k, {"id": rid, "run": ran, **of_sweep})
    return Row(sc.name, r.verdict, " ".join(r.gear_sequence), "; ".join(r.failures))


def _store(out: Path, files: dict[str, bytes]) -> None:
    """Files a remote worker shipped back, into the run folder (and nowhere else)."""
    for rel, data in files.items():
        path = Path(rel)
        if path.is_absolute() or ".." in path.parts:
            continue
        (out / path).parent.mkdir(parents=True, exist_ok=True)
        (out / path).write_bytes(data)


def _job(sc: Scenario, options: RunOptions) -> Job:
    """What the estimate of the time left knows of a variant before it runs."""
    model, controller = how(sc, options)
    return Job(f"{model or sc.model}/{controller or sc.controller}", sc.duration)
