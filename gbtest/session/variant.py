"""One variant as a pure function of its inputs: ``run_task(task) -> Outcome``.

A ``Task`` carries everything a run depends on (the scenario document, the seed and the
options of the command line) and the id the client derived from them; the worker parses the
document itself, so it needs nothing but the installed package and the task. It checks that
it derives the same id: a worker with another gbtest version or other reference parameters
would return results that do not belong to that id.

The worker writes the trace, plots, CAN log and recording into the run folder where it
shares the client's file system (in-process, local processes, a LocalCluster); a remote
worker writes them into a temporary folder and ships the files back in the outcome.
"""

from __future__ import annotations

import hashlib
import os
import socket
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gbtest import __version__, progress
from gbtest.can.actuators import load_actuators
from gbtest.can.dbc import load_codec
from gbtest.can.record import write_logs
from gbtest.errors import GbtestError, SimulationError
from gbtest.hydraulics.circuit import load_circuit
from gbtest.paths import safe_name
from gbtest.report.html import scenario_plots
from gbtest.report.rerun import LiveRecording, write_rrd
from gbtest.run.runner import LoopChoice, ScenarioResult, judged, passed_unexpectedly, run_scenario
from gbtest.scenario.load import parse_scenario
from gbtest.scenario.model import Scenario
from gbtest.scenario.sweep import Swept
from gbtest.schema import Doc
from gbtest.scoring import golden
from gbtest.scoring.signals import sets_of
from gbtest.session.executors import Outcome, portable
from gbtest.session.run_folder import DISK_ERRNOS, write_failed
from gbtest.trace import Trace, save_trace, trace_path
from gbtest.trace_mf4 import save_mf4


@dataclass(frozen=True)
class RunOptions:
    """The command line's part of every task of a run."""

    loop: LoopChoice
    model: str | None = None  # --model for plant scenarios
    out: Path | None = None  # the run folder
    # golden folder, p_tol (bar), time_tol (s), report only (a run off the tube passes)
    against: tuple[Path, float, float, bool] | None = None
    rerun: bool = False
    ship: bool = False  # the worker does not share the run folder: return the files
    # all | failed | none: which variants get plots where they run (a large sweep's none:
    # report.html draws the few it shows from their traces)
    plots: str = "all"
    can_log: tuple[str, ...] = ("blf", "asc")  # the CAN log's formats (--can-log)
    trace_format: tuple[str, ...] = ("npz", "mf4")  # the trace's formats (--trace-format)
    live: str | None = None  # the rerun viewer each scenario streams to as it runs


@dataclass(frozen=True)
class Task:
    index: int  # position in the run's list of tasks
    doc: Doc  # the scenario document (a sweep variant's own)
    file: str  # where it came from, for messages
    name: str
    variant: dict[str, Swept]  # the swept values
    run_id: str  # as the client derived it
    options: RunOptions

    @property
    def key(self) -> str:
        """Its name on a Dask scheduler: the variant's id says what runs."""
        return f"gbtest-{self.run_id}-{self.index}"


def how(sc: Scenario, options: RunOptions) -> tuple[str | None, str | None]:
    """The plant model and the controller the command line chooses for this scenario, as the
    run id takes them."""
    model = options.model if sc.model != "drivetrain" else None
    controller = options.loop.controller if sc.controller != "none" else None
    return model, controller


def run_task(task: Task) -> Outcome:
    """Run one variant: parse, check the id, run, score, write (or ship) its reports."""
    started, t0 = time.time(), time.perf_counter()
    out = Outcome(task.index, worker=f"{socket.gethostname()}:{os.getpid()}", started=started)
    live = None
    try:
        sc = _scenario(task)
        opts = task.options
        live = _live(opts, task.name)
        with progress.running(task.index, task.name, sc.duration):
            if opts.ship and opts.out is not None:
                with tempfile.TemporaryDirectory(prefix="gbtest-") as tmp:
                    out.result = _run(sc, opts, Path(tmp), live)
                    out.files = _collect(Path(tmp))
                    _relocate(out.result, Path(tmp), opts.out)
            else:
                out.result = _run(sc, opts, opts.out, live)
    except GbtestError as exc:
        out.error = portable(exc)
    except Exception as exc:
        if isinstance(exc, OSError) and exc.errno in DISK_ERRNOS:
            # the run folder's disk: the variants after it cannot write either
            out.error = write_failed(task.options.out or Path("reports"), exc)
        else:  # a bug in one variant must not cost the others their reports
            out.error = SimulationError(f"{task.file}: internal error: {type(exc).__name__}: {exc}")
    finally:
        progress.listen(None)
        progress.on_idle(None)
        if live is not None:
            live.close()  # what a scenario that broke off had streamed stays in the viewer
    out.compute_s = time.perf_counter() - t0
    return out


def _live(opts: RunOptions, name: str) -> LiveRecording | None:
    """A live recording of the scenario, fed the rows of its trace at each progress update."""
    if opts.live is None:
        return None
    run = opts.out.name if opts.out is not None else "gbtest"
    live = LiveRecording(opts.live, name, run)

    def heard(t_s: float, rows: progress.Rows | None, paced: bool) -> None:
        if rows is None:
            return
        if paced:
            live.send_later(rows)  # in the loop's slack before its deadlines
        else:
            live.send(rows(live.rows_sent()))

    progress.listen(heard)
    progress.on_idle(live.work)
    return live


def _scenario(task: Task) -> Scenario:
    sc = parse_scenario(task.doc, task.file)
    sc.name, sc.variant = task.name, task.variant
    rid = sc.run_id(task.options.loop.seed, *how(sc, task.options))
    if rid != task.run_id:
        raise GbtestError(
            f"{task.file}: {task.name}: this worker derives id {rid}, the client {task.run_id}: "
            "install the same gbtest and reference data on every worker"
        )
    return sc


def trace_digest(trace: Trace) -> str:
    """SHA-256 over every signal's name, dtype, shape and bytes: equal traces, equal digest."""
    h = hashlib.sha256()
    for key in sorted(trace):
        a = np.ascontiguousarray(trace[key])
        h.update(f"{key}|{a.dtype.str}|{a.shape}".encode())
        h.update(a.tobytes())
    return h.hexdigest()[:16]


def _run(
    sc: Scenario, opts: RunOptions, out: Path | None, live: LiveRecording | None = None
) -> ScenarioResult:
    """The scenario run, scored; with a report folder its trace, plots, CAN log and
    recording written there (and dropped from the result: they need not travel back)."""
    r = run_scenario(sc, opts.model if sc.model != "drivetrain" else None, loop=opts.loop)
    r.stats["trace_sha256"] = trace_digest(r.trace)
    if opts.against is not None:
        folder, p_tol, time_tol, report_only = opts.against
        found = golden.load(folder, sc.name, r.model)
        if found is not None:
            r.against = golden.score(r.trace, *found, p_tol, time_tol, sets_of(sc).scored)
            if not report_only:
                fail(r, golden.tube_failures(r.against))
    if out is None:
        return r
    t0 = time.perf_counter()
    r.trace_files = write_traces(out, r, opts.trace_format)
    r.trace_file = next(iter(r.trace_files.values()))
    if opts.plots == "all" or (opts.plots == "failed" and r.verdict != "pass"):
        faults = [f.as_dict() for f in sc.faults]
        checks = [c.to_json() for c in r.checks]
        r.plot_svg = scenario_plots(sc.name, r.shifts, faults, r.trace, sets_of(sc), checks,
                                    r.emergency)  # fmt: skip
    if opts.rerun or live is not None:
        events, frames = _timeline(sc, r)
        write_rrd(out / "rerun" / f"{safe_name(sc.name)}.rrd", sc.name, r.trace, events, frames)
        if live is not None:
            live.finish(r.trace, events, frames)
    r.trace = {}
    if r.can_messages:
        r.can_log = write_logs(out / "can" / trace_path(out, sc.name).stem, r.can_messages,
                               r.can_start, opts.can_log)  # fmt: skip
        r.can_messages = []
    r.stats["report_s"] = time.perf_counter() - t0
    return r


def write_traces(out: Path, r: ScenarioResult, formats: tuple[str, ...]) -> dict[str, Path]:
    """The run's trace in each format, NPZ first (what gbtest reads back); the MF4 with the
    run's metadata in its header."""
    sc, path = r.scenario, trace_path(out, r.scenario.name)
    written: dict[str, Path] = {}
    if "npz" in formats:
        written["npz"] = save_trace(path, r.trace)
    if "mf4" in formats:
        meta = {"scenario": sc.name, "file": sc.file, "description": sc.description,
                "model": r.model, "controller": r.controller, "seed": r.seed,
                "id": sc.run_id(r.seed, r.model, r.controller), "verdict": r.verdict,
                "gbtest": __version__, "written": time.strftime("%Y-%m-%dT%H:%M:%S%z")}  # fmt: skip
        written["mf4"] = save_mf4(path.with_suffix(".mf4"), r.trace, meta)
    return written


def fail(r: ScenarioResult, failures: list[str]) -> None:
    """More failures of a scored run, judged again with its own (``runner.judged``)."""
    if not failures:
        return
    own = [f for f in r.failures if f != passed_unexpectedly(r.scenario)]
    r.verdict, r.failures = judged(r.scenario, own + failures)


def _collect(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


def _relocate(r: ScenarioResult, tmp: Path, out: Path) -> None:
    """The result's file paths, from the worker's temporary folder to the run folder."""
    if r.trace_file is not None:
        r.trace_file = out / r.trace_file.relative_to(tmp)
    r.trace_files = {fmt: out / path.relative_to(tmp) for fmt, path in r.trace_files.items()}
    r.can_log = {fmt: out / path.relative_to(tmp) for fmt, path in r.can_log.items()}


def _timeline(
    sc: Scenario, r: ScenarioResult
) -> tuple[list[tuple[float, str]], list[tuple[float, str]]]:
    """The text logs of a recording: fault, shift, emergency and mode events; CAN frames."""
    events: list[tuple[float, str]] = []
    for f in sc.faults:
        events.append((f.start, f"FAULT {f.label} on"))
        if f.end != float("inf"):
            events.append((f.end, f"FAULT {f.label} off"))
    for s in r.shifts:
        events.append((s["t_command"], f"shift {s['frm']}->{s['to']} commanded"))
        events.append((s["t_command"] + s["shift_s"], f"shift {s['frm']}->{s['to']} synchronised"))
    if r.emergency is not None:
        events.append((r.emergency, "EMERGENCY program entered"))
    events += [(t, f"{el}: {old} -> {new}") for t, el, old, new in r.events]
    frames: list[tuple[float, str]] = []
    if r.can_messages:
        codec = load_codec(load_actuators(load_circuit(sc.network).actuators).dbc)  # its gearbox's
        for m in r.can_messages:
            fr = codec.by_id.get(m.arbitration_id)
            label = fr.name if fr else hex(m.arbitration_id)
            side = "rx" if m.is_rx else "tx"
            frames.append((m.timestamp, f"{side} {label} {bytes(m.data).hex(' ')}"))
    return sorted(events), frames
