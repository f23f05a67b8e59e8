"""gbtest command line: parse, call, print, exit codes (0 pass, 1 fail, 2 bad input, 3 infra).

Each command calls one function of ``gbtest.session`` (or of the package that does the job)
and prints what it returns or tells; the work and the decisions are made there."""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, TypeVar, cast

import typer

from gbtest import __version__
from gbtest.bench.grid import bench_grid
from gbtest.bench.identify import bench_identify, print_identify
from gbtest.bench.realtime import bench_realtime, print_realtime
from gbtest.bench.runs import bench_loop, bench_plant
from gbtest.bench.shifts import bench_shifts, print_shifts, shift_table
from gbtest.bench.sweep import bench_sweep
from gbtest.bench.vehicle import bench_vehicle, print_table
from gbtest.errors import GbtestError, InputError
from gbtest.faults.catalogue import catalogue
from gbtest.mechanics.gearbox import gearbox_of
from gbtest.mechanics.loader import load_network
from gbtest.paths import default_gearbox
from gbtest.run.realtime import DEFAULT_PRIORITY, RtSettings
from gbtest.scenario.load import collect
from gbtest.schema import Json
from gbtest.session import suite
from gbtest.session.build import Built, build_references
from gbtest.session.compare import to_json
from gbtest.session.compare_run import run_comparison
from gbtest.session.console import RunConsole, error_lines, results_table
from gbtest.session.diff import diff_runs
from gbtest.session.expression import parse
from gbtest.session.folders import open_recordings, rebuild_report
from gbtest.session.identify_run import IdentifyRequest, run_identification
from gbtest.session.init_project import init_project
from gbtest.session.node import open_node
from gbtest.session.options import one_of
from gbtest.session.selection import marked, matches, scenario_files, survey
from gbtest.session.tune import TuneRequest
from gbtest.session.tune import tune as run_tune
from gbtest.session.viewer import WEB_PORT
from gbtest.units import RPM

app = typer.Typer(
    help="gbtest: hardware-in-the-loop verification suite for automatic-gearbox controllers. "
    "Exit codes: 0 all passed, 1 a scenario failed, 2 bad usage or bad input, "
    "3 infrastructure (bus not available, controller not answering), 130 interrupted.",
    no_args_is_help=True,
    add_completion=True,  # --install-completion / --show-completion for the user's shell
    pretty_exceptions_enable=False,
    # markdown: a docstring's paragraphs are wrapped to the terminal (rich mode kept each
    # source line's break); brackets still need escaping, \\[sweep]
    rich_markup_mode="markdown",
)
bench_app = typer.Typer(help="Benchmarks: real-time factors and solver statistics.")
app.add_typer(bench_app, name="bench")
reference_app = typer.Typer(help="Golden reference traces, from the acausal reference model.")
app.add_typer(reference_app, name="reference")

T = TypeVar("T")
AsTable = Annotated[bool, typer.Option("--json", help="Print JSON instead of a table.")]
AsJson = Annotated[bool, typer.Option("--json", help="Print JSON.")]
Jobs = Annotated[int, typer.Option("-j", "--jobs", min=1, help="Worker processes.")]
Cluster = Annotated[
    str | None,
    typer.Option(
        "--cluster",
        help="Run on a Dask cluster: tcp://HOST:PORT of its scheduler, or local for a "
        'LocalCluster on this machine (needs the extra: pip install -e ".\\[cluster]").',
    ),
]
Workers = Annotated[
    int, typer.Option("--workers", min=1, help="--cluster local: worker processes.")
]
Bitrate = Annotated[int | None, typer.Option("--bitrate", help="Bus bit rate.")]


def _version(shown: bool) -> None:
    if shown:
        typer.echo(f"gbtest {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool,
        typer.Option("--version", callback=_version, is_eager=True, help="Print gbtest's version."),
    ] = False,
) -> None:
    """gbtest: hardware-in-the-loop verification suite for automatic-gearbox controllers.

    Exit codes: 0 all passed, 1 a scenario failed, 2 bad usage or bad input,
    3 infrastructure (bus not available, hardware not answering), 130 interrupted.
    """


def _guarded(fn: Callable[[], T]) -> T:
    """Run fn; turn a gbtest error into one line on stderr and its exit code."""
    try:
        return fn()
    except GbtestError as exc:
        _error(exc)
        raise typer.Exit(exc.exit_code) from None


def _error(exc: Exception) -> None:
    """One line per error (a file with several errors gives several lines)."""
    for line in error_lines(exc):
        typer.echo(line, err=True)


def _exit(code: int) -> None:
    if code:
        raise typer.Exit(code)


@app.command()
def gearbox(
    file: Annotated[
        Path | None,
        typer.Argument(help="Gearbox network file (default: reference/gearbox/zf5hp24.toml)."),
    ] = None,
    as_json: AsTable = False,
) -> None:
    """Print each gear's engaged elements, ratio and open-element slips, from the topology.

    Example: gbtest gearbox reference/gearbox/zf5hp24.toml"""
    path = file if file is not None else default_gearbox()
    gb = _guarded(lambda: gearbox_of(load_network(path)))
    gears: Json = {
        name: {"elements": k.elements, "ratio": k.ratio, "slip": k.slip}
        for name, k in gb.kinematics.items()
    }
    if as_json:
        typer.echo(json.dumps({"file": str(path), "gears": gears}, indent=2))
        return
    typer.echo(f"{path}: input {gb.input}, output {gb.output}")
    typer.echo("slip = w_b - w_a of each open element per unit input speed")
    typer.echo(f"{'gear':<5} {'elements':<10} {'ratio':>9}  slip")
    for name, k in gb.kinematics.items():
        ratio = "neutral" if k.ratio is None else f"{k.ratio:.4f}"
        slips = "  ".join(f"{e} {v:+.4f}" for e, v in k.slip.items())
        typer.echo(f"{name:<5} {'+'.join(k.elements):<10} {ratio:>9}  {slips}")


@app.command()
def run(
    paths: Annotated[
        list[str], typer.Argument(help="Scenario files, sweep files, folders of them, or globs.")
    ],
    keyword: Annotated[
        str | None,
        typer.Option(
            "-k",
            help="Run only the scenarios this expression selects: names joined by and, or, "
            "not and parentheses, each matching text in a scenario's name or tags or the "
            "start of its id, e.g. 'paper and not closed-loop' (selecting none: exit 2).",
        ),
    ] = None,
    marker: Annotated[
        str | None,
        typer.Option(
            "-m",
            help="Run only the scenarios whose tags this expression selects (whole "
            "tags, and/or/not), e.g. 'upshift and not fault'.",
        ),
    ] = None,
    last_failed: Annotated[
        bool,
        typer.Option(
            "--lf",
            help="Run only what the last run failed or broke off in (the newest run folder "
            "beside --out's, else in reports/); all if nothing failed.",
        ),
    ] = False,
    exitfirst: Annotated[
        bool, typer.Option("-x", help="Stop after the first failure (--maxfail 1).")
    ] = False,
    maxfail: Annotated[
        int | None,
        typer.Option("--maxfail", help="Stop after this many failed scenarios."),
    ] = None,
    variant: Annotated[
        list[str] | None,
        typer.Option(
            "--variant", help="Run only the variant with this id (or id prefix); repeatable."
        ),
    ] = None,
    out: Annotated[
        Path | None,
        typer.Option("--out", help="Report folder (default: a new folder under reports/)."),
    ] = None,
    controller: Annotated[
        str | None,
        typer.Option(
            "--controller",
            help="virtual (gbtest's EGS) or hardware (whatever answers on --bus, in real time).",
        ),
    ] = None,
    bus: Annotated[
        str | None,
        typer.Option(
            "--bus",
            help="INTERFACE:CHANNEL, e.g. socketcan:can0, serial:/dev/pts/3; config (python-"
            "can's own configuration) or config:SECTION (that section of it).",
        ),
    ] = None,
    bitrate: Bitrate = None,
    config: Annotated[
        Path | None,
        typer.Option("--config", help="gbtest config file with a \\[bus] table (--bus wins)."),
    ] = None,
    realtime: Annotated[
        bool, typer.Option("--realtime", help="Pace the loop to the wall clock.")
    ] = False,
    jobs: Jobs = 1,
    cluster: Cluster = None,
    workers: Workers = 2,
    model: Annotated[
        str | None,
        typer.Option("--model", help="Plant model for every plant scenario: causal or acausal."),
    ] = None,
    seed: Annotated[
        int | None,
        typer.Option("--seed", min=0, help="Seed of the random faults (default: the scenario's)."),
    ] = None,
    against: Annotated[
        Path | None,
        typer.Option(
            "--against",
            help="Score each run against its golden trace in this folder (reference/golden: "
            "its own model's, else the acausal reference's); a run that leaves the tube fails.",
        ),
    ] = None,
    report_only: Annotated[
        bool,
        typer.Option("--report-only", help="--against: report the deviations, fail nothing."),
    ] = False,
    p_tol: Annotated[
        float, typer.Option("--p-tol", help="--against: pressure tolerance of the tube, bar.")
    ] = 0.3,
    time_tol: Annotated[
        float, typer.Option("--time-tol", help="--against: time tolerance of the tube, s.")
    ] = 0.01,
    resume: Annotated[
        bool,
        typer.Option(
            "--resume",
            help="With --out: run only the scenarios whose result that folder lacks "
            "(same inputs, same id).",
        ),
    ] = False,
    rerun: Annotated[
        bool,
        typer.Option("--rerun", help="Write a rerun recording (rerun/SCENARIO.rrd) per scenario."),
    ] = False,
    rt_priority: Annotated[
        int | None,
        typer.Option(
            "--rt-priority",
            help="A paced run's SCHED_FIFO priority, 1-99 (default 80; 0: the normal "
            "scheduler). With it the loop's memory is locked and the garbage collector "
            "frozen; a setting the process may not have is said once and left out.",
        ),
    ] = None,
    cpu: Annotated[
        int | None,
        typer.Option(
            "--cpu", help="The CPU a paced run's loop is pinned to (default: the last one)."
        ),
    ] = None,
    rt_off: Annotated[
        bool,
        typer.Option("--rt-off", help="A paced run without any of the real-time settings."),
    ] = False,
    rerun_live: Annotated[
        str | None,
        typer.Option(
            "--rerun-live",
            help="Also stream each scenario to a rerun viewer as it runs (closed loops row by "
            "row, open loops as they end): auto (a native viewer where there is a display, "
            "else rerun's web viewer served here, its address printed), viewer, web, or the "
            "rerun+http://HOST:PORT/proxy address of a viewer already open. Implies --rerun.",
        ),
    ] = None,
    can_log: Annotated[
        str,
        typer.Option(
            "--can-log",
            help="CAN log format of closed-loop runs (can/SCENARIO.blf, .asc, .mf4): blf, "
            "asc, mf4, both (blf and asc) or all; one bus on one channel, at absolute times.",
        ),
    ] = "both",
    parameters: Annotated[
        Path | None,
        typer.Option(
            "--parameters",
            help="A file with a \\[parameters] table (gbtest identify's parameters.toml) that "
            "every scenario takes over its own: plant parameters by path.",
        ),
    ] = None,
    trace_format: Annotated[
        str,
        typer.Option(
            "--trace-format",
            help="Trace file format (traces/SCENARIO.npz, .mf4): npz, mf4 (ASAM MDF 4, for "
            "INCA, CANape and asammdf; run metadata in its header) or both.",
        ),
    ] = "both",
) -> None:
    """Run scenarios and sweeps, print a results table, write the reports (summary.json,
    junit.xml, report.html with a heat map per sweep, traces, CAN logs).

    A scenario with a \\[sweep] runs as one variant per combination of the swept values; a
    sweep file (\\[matrix]) crosses scenarios, faults, parameters and seeds. Each variant has
    a stable id (printed as it finishes, in summary.json): --variant ID runs it again.

    Exit code 0 when every scenario passed (or failed as expected), 1 when one failed,
    2 when a scenario file is bad (the others still run), 3 when the bus cannot be opened,
    the controller stops answering or the cluster does not answer, 130 when interrupted (the
    reports of the scenarios that finished stay, in every case).

    Example: gbtest run scenarios/ -j 2 --against reference/golden
    """
    request = suite.RunRequest(
        paths, keyword, tuple(variant or ()), out, controller, bus, bitrate, config, realtime,
        jobs, cluster, workers, model, seed, against, p_tol, time_tol, resume, rerun, can_log,
        report_only, marker, last_failed, 1 if exitfirst and maxfail is None else maxfail,
        trace_format, rerun_live, _rt_settings(rt_priority, cpu, rt_off), parameters,
    )  # fmt: skip
    planned = _guarded(lambda: suite.prepare(request))
    with RunConsole(live=False if planned.paced else None) as told:
        report = _guarded(lambda: suite.execute(planned, told))
    results_table(report)
    _exit(suite.exit_code(report))


def _rt_settings(priority: int | None, cpu: int | None, off: bool) -> RtSettings | None:
    """--rt-priority, --cpu, --rt-off: None where none is given (the defaults)."""
    if off:
        return RtSettings.off()
    if priority is None and cpu is None:
        return None
    return RtSettings(priority=DEFAULT_PRIORITY if priority is None else priority, cpu=cpu)


@app.command()
def report(
    run_dir: Annotated[Path, typer.Argument(help="A run folder (with summary.json).")],
) -> None:
    """Rebuild report.html of a run from its summary.json and stored traces.

    Example: gbtest report reports/RUN (the folder gbtest run printed)"""
    typer.echo(str(_guarded(lambda: rebuild_report(run_dir))))


@app.command()
def diff(
    run_a: Annotated[Path, typer.Argument(help="Reference run folder.")],
    run_b: Annotated[Path, typer.Argument(help="Run folder compared with it.")],
    p_tol: Annotated[float, typer.Option("--p-tol", help="Pressure tube, bar.")] = 0.3,
    time_tol: Annotated[float, typer.Option("--time-tol", help="Time tube, s.")] = 0.01,
    as_json: AsTable = False,
) -> None:
    """Pressure and speed deviations between two runs, scenario by scenario (e.g. hardware
    against virtual EGS, causal against acausal): RMS, maximum, where, tube verdict;
    pressures in bar, speeds in rpm (SI in --json). Exit code 1 when a signal leaves the
    tube.

    Example: gbtest diff reports/acausal reports/causal --p-tol 0.5"""
    result = _guarded(lambda: diff_runs(run_a, run_b, p_tol, time_tol))
    violated = any(not d["tube_ok"] for sig in result["scenarios"].values() for d in sig.values())
    if as_json:
        typer.echo(json.dumps(result, indent=2))
        _exit(1 if violated else 0)
        return
    typer.echo(f"{run_b} against {run_a}; tube +-{p_tol:g} bar, +-{time_tol:g} s")
    typer.echo(f"{'scenario':<30} {'signal':<9} {'rms':>9} {'max':>9} {'t_max s':>8}  tube")
    for name, signals in result["scenarios"].items():
        for sig, d in signals.items():
            scale, unit = (RPM, "rpm") if d["unit"] == "rad/s" else (1.0, d["unit"])
            rms, most = cast(float, d["rms"]) / scale, cast(float, d["max"]) / scale
            typer.echo(
                f"{name:<30} {sig:<9} {rms:>9.4g} {most:>9.4g} "
                f"{d['t_max']:>8.3f}  {'ok' if d['tube_ok'] else 'violated'} {unit}"
            )
    _exit(1 if violated else 0)


@app.command()
def view(
    run_dir: Annotated[Path, typer.Argument(help="A run folder written with --rerun.")],
    scenario: Annotated[
        str | None, typer.Argument(help="One scenario's recording (default: all of them).")
    ] = None,
    web: Annotated[
        bool,
        typer.Option("--web", help="Serve rerun's web viewer here instead (until Ctrl-C)."),
    ] = False,
    web_port: Annotated[
        int | None, typer.Option("--web-port", help="The web viewer's HTTP port (default 9090).")
    ] = None,
) -> None:
    """Open the rerun viewer on a run's recordings: a native window, or with --web rerun's
    web viewer served on this machine for a browser (where there is no display, say on a
    bench PC reached over ssh). Without a display and without --web: exit code 3 and what to
    run instead.

    Example: gbtest view reports/RUN paper_n12_closed_loop (a run with --rerun)"""
    files, shown = _guarded(
        lambda: open_recordings(run_dir, scenario, web, web_port if web_port else WEB_PORT)
    )
    if shown.page is None or shown.process is None:
        typer.echo(f"opened {len(files)} recording(s) in the rerun viewer")
        return
    typer.echo(f"serving {len(files)} recording(s) to the web viewer at {shown.page} "
               "(Ctrl-C stops)")  # fmt: skip
    try:
        shown.process.wait()
    except KeyboardInterrupt:
        pass
    finally:
        shown.stop()


@app.command()
def check(
    paths: Annotated[
        list[str], typer.Argument(help="Scenario files, folders of them, or glob patterns.")
    ],
) -> None:
    """Validate scenario files without running them: one line per error.

    Exit code 0 when every file is valid, 2 when one is not or the paths name none.

    Example: gbtest check scenarios/
    """
    files = _guarded(lambda: scenario_files(paths))
    bad = 0
    for s in survey(files):
        if s.error is not None:
            _error(s.error)
            bad += 1
            continue
        info, found = s.sweep, s.variants
        if info is not None and info.matrix:  # a sweep file: its variants come from others
            axes = ", ".join(f"{a} ({len(v)})" for a, v in info.axes.items())
            typer.echo(f"ok  {info.file}  (sweep {info.name}: {axes}; {len(found)} variants)")
            continue
        sc = found[0].scenario
        more = f", {len(found)} variants" if len(found) > 1 else ""
        n = len(sc.faults)
        faults = f", {n} fault{'s' if n > 1 else ''}" if n else ""
        typer.echo(
            f"ok  {sc.file}  ({sc.name.split('[')[0]}, {sc.model}, controller {sc.controller}"
            f"{faults}{more})"
        )
    typer.echo(f"{len(files) - bad} valid, {bad} bad")
    _exit(2 if bad else 0)


@app.command("list")
def list_scenarios(
    paths: Annotated[
        list[str] | None, typer.Argument(help="Scenario files or folders (default: scenarios/).")
    ] = None,
    what: Annotated[str, typer.Option("--what", help="scenarios, faults or all.")] = "all",
    keyword: Annotated[
        str | None,
        typer.Option("-k", help="Only the scenarios this expression selects, as run -k."),
    ] = None,
    marker: Annotated[
        str | None, typer.Option("-m", help="Only the scenarios whose tags it selects, as run -m.")
    ] = None,
) -> None:
    """List the scenarios (model, controller, tags, description) and the fault catalogue
    (each fault with what it targets, its parameters and the reaction it should provoke).

    Example: gbtest list --what faults; gbtest list -k 'paper and not closed-loop'"""
    _guarded(lambda: one_of("--what", what, ("scenarios", "faults", "all")))
    k = _guarded(lambda: parse(keyword, "-k")) if keyword else None
    m = _guarded(lambda: parse(marker, "-m")) if marker else None
    if what in ("scenarios", "all"):
        files = _guarded(lambda: collect(paths or ["scenarios"]))
        typer.echo("scenarios:")
        for s in survey(files):
            if s.error is not None:
                typer.echo(f"  {s.file}: invalid: {str(s.error).splitlines()[0]}")
                continue
            info, found = s.sweep, s.variants
            found = [v for v in found if matches(v.scenario, "", k) and marked(v.scenario, m)]
            if not found:
                continue
            if info is not None and info.matrix:
                typer.echo(f"  {info.name:<30} {'sweep':<17} {info.description} "
                           f"({len(found)} variants)")  # fmt: skip
                continue
            sc = found[0].scenario
            flag = "  [xfail]" if sc.xfail else ""
            more = f" ({len(found)} variants)" if len(found) > 1 else ""
            name = sc.name.split("[")[0]
            typer.echo(
                f"  {name:<30} {sc.model:<8} {sc.controller:<8} {sc.description}{flag}{more}"
            )
            if sc.tags:
                typer.echo(f"  {'':<30} tags: {', '.join(sc.tags)}")
    if what in ("faults", "all"):
        typer.echo("faults:")
        for key, spec in _guarded(catalogue).items():
            params = ", ".join(
                f"{p.name} ({p.unit}{'' if p.default is None else f', default {p.default:g}'})"
                for p in spec.params.values()
            )
            typer.echo(f"  {key:<30} on a {spec.targets:<9} {spec.description}")
            if params:
                typer.echo(f"  {'':<30} parameters: {params}")
            typer.echo(f"  {'':<30} reaction: {spec.reaction}")


UNITS = {"p/": (1e5, "bar"), "x/": (1e-3, "mm"), "w/": (1.0, "rad/s"), "v/": (1.0, "m/s"),
         "a/": (1.0, "m/s²"), "T/": (1.0, "N·m")}  # fmt: skip


@app.command()
def compare(
    reference: Annotated[str, typer.Argument(help="Reference model: acausal or causal.")],
    other: Annotated[str, typer.Argument(help="Model compared with it: causal or acausal.")],
    scenario: Annotated[
        Path | None, typer.Argument(help="Scenario file (default: scenarios/paper_n12.toml).")
    ] = None,
    as_json: AsTable = False,
    out: Annotated[
        Path | None,
        typer.Option("--out", help="Folder for traces, compare.json and the p_A/p_E plot."),
    ] = None,
    p_tol: Annotated[
        float, typer.Option("--p-tol", help="Pressure tolerance of the tube, bar.")
    ] = 0.3,
    time_tol: Annotated[
        float, typer.Option("--time-tol", help="Time tolerance of the tube, s.")
    ] = 0.01,
) -> None:
    """Run one scenario on both plant models and show where and by how much they differ.

    Per signal: RMS and maximum deviation, the time window of the largest deviation and the
    tolerance-tube verdict; plus, per model, every window where a pressure sagged below its
    set point while an element filled (the load effect only the acausal model shows, such
    as the paper's dip of p_A while E fills), labelled with the filling element. Writes both
    traces, compare.json and pA_pE.svg (the paper's Figs. 13/14: the cylinders are the
    compare table of reference/scoring.toml; a gearbox without them gets no plot). SI units in
    JSON; bar in the table.

    Example: gbtest compare acausal causal scenarios/paper_n12_load_effect.toml
    """
    done = _guarded(lambda: run_comparison(reference, other, scenario, out, p_tol, time_tol))
    if as_json:
        typer.echo(json.dumps(to_json(done.result), indent=2))
        return
    typer.echo(
        f"{done.scenario.name}: {other} against {reference}; tube +-{p_tol:g} bar, +-{time_tol:g} s"
    )
    typer.echo(f"{'signal':<14} {'rms':>10} {'max':>10} {'t_max s':>8}  {'window s':<15} tube")
    for name, d in done.result["deviations"].items():
        scale, unit = UNITS.get(name[:2], (1.0, ""))
        win = f"{d.window[0]:.3f}-{d.window[1]:.3f}"
        typer.echo(
            f"{name:<14} {d.rms / scale:>10.4g} {d.max / scale:>10.4g} {d.t_max:>8.3f}  "
            f"{win:<15} {'ok' if d.tube_ok else 'violated'} {unit}"
        )
    for m, sags in done.result["load_effect"].items():
        typer.echo(f"load effect ({m}): " + ("none" if not sags else f"{len(sags)} sags"))
        for sag in sags:
            typer.echo(f"  {sag.describe()}")
    typer.echo(f"{', '.join(f.name for f in done.files)} in {done.out}")


@app.command()
def identify(
    recording: Annotated[
        Path, typer.Argument(help="Recording: a trace (.npz, .mf4) or a CAN log (.blf, .asc).")
    ],
    scenario: Annotated[
        Path, typer.Option("--scenario", help="Scenario of the plant and its starting state.")
    ],
    fit: Annotated[
        str,
        typer.Option(
            "--fit", help="Parameter paths to fit, comma-separated (circuit.cylinder.E.stroke)."
        ),
    ],
    signals: Annotated[
        str | None,
        typer.Option(
            "--signals",
            help="Recorded signals to fit against, comma-separated (default: the speeds and "
            "the oil temperature of reference/identify.toml that the recording has).",
        ),
    ] = None,
    starts: Annotated[int, typer.Option("--starts", min=1, help="Starting points.")] = 1,
    jobs: Jobs = 1,
    cluster: Cluster = None,
    workers: Workers = 2,
    seed: Annotated[int, typer.Option("--seed", min=0, help="Draws the extra starts.")] = 0,
    model: Annotated[str, typer.Option("--model", help="Plant model: causal or acausal.")] = (
        "causal"
    ),
    validate: Annotated[
        Path | None,
        typer.Option("--validate", help="A second recording to check the fitted plant on."),
    ] = None,
    out: Annotated[
        Path | None,
        typer.Option("--out", help="Output folder (default: reports/identify/RECORDING)."),
    ] = None,
    check_model: Annotated[
        str,
        typer.Option(
            "--check-model",
            help="Run the fitted values on this model too and print its RMS error: acausal "
            "(the reference, default), causal, or none.",
        ),
    ] = "acausal",
) -> None:
    r"""Fit plant parameters to a recording: the scenario's plant, driven by the recording's
    own actuator commands and driver inputs, reproduces its recorded outputs.

    Prints each estimate with its 95 % interval and says what the recording cannot tell
    apart; writes identify.json, parameters.toml (a \[parameters] table for a scenario, a
    sweep or gbtest run --parameters) and identify.html (recorded, nominal and fitted
    signals, the residuals). A fit's plant runs go side by side to -j worker processes or
    to a Dask cluster's workers (--cluster), which read the scenario's files at the paths
    they have here. Exit 2 for a path or signal the files or the recording do not have, 3
    when the cluster does not answer.

    Example: gbtest identify bench.npz --scenario scenarios/paper_n12.toml --fit
    circuit.cylinder.E.stroke,network.brake.E.cgeo -j 2
    """
    req = IdentifyRequest(
        recording, scenario, [p.strip() for p in fit.split(",") if p.strip()],
        [s.strip() for s in signals.split(",") if s.strip()] if signals else None,
        starts, jobs, cluster, workers, seed, model, validate, out,
        None if check_model == "none" else check_model,
    )  # fmt: skip
    done = _guarded(lambda: run_identification(req, lambda line: typer.echo(f"  {line}")))
    typer.echo(f"{'parameter':<34} {'nominal':>11} {'estimate':>11} {'95 %':>10}")
    for u, e, ci in zip(done.fit.unknowns, done.fit.estimate, done.fit.interval, strict=True):
        typer.echo(f"{u.path:<34} {u.nominal:>11.5g} {e:>11.5g} {'±' + format(ci, '.3g'):>10}")
    for note in done.fit.notes:
        typer.echo(f"note: {note}")
    for s, (a, b) in done.fit.rms.items():
        typer.echo(f"rms {s}: {a:.4g} nominal, {b:.4g} fitted")
    check = done.summary.get("reference_check")
    if isinstance(check, dict):
        for s, v in check["rms"].items():
            typer.echo(f"rms {s} on the {check['model']} model: {v['nominal']:.4g} nominal, "
                       f"{v['fitted']:.4g} fitted")  # fmt: skip
    val = done.summary.get("validation")
    if isinstance(val, dict):
        for s, v in val["rms"].items():
            typer.echo(f"validation rms {s}: {v['nominal']:.4g} nominal, {v['fitted']:.4g} fitted")
    typer.echo(
        f"{done.fit.evaluations} plant runs; {', '.join(f.name for f in done.files)} in {done.out}"
    )


@app.command()
def tune(
    target: Annotated[Path, typer.Argument(help="Sweep file or scenario: the conditions.")],
    param: Annotated[
        str,
        typer.Option(
            "--param",
            help="Fields to tune, comma-separated, as a sweep names them "
            "(calibration.fill.E.fast_s).",
        ),
    ],
    objective: Annotated[
        str, typer.Option("--objective", help="Shift KPI to minimise, its worst over all.")
    ] = "peak_jerk",
    shift: Annotated[
        str | None, typer.Option("--shift", help="The shifts judged, FROM-TO (default: all).")
    ] = None,
    bounds: Annotated[
        list[str] | None,
        typer.Option(
            "--bounds", help="PATH=LO:HI for a tuned field (default: start/4 .. start*4)."
        ),
    ] = None,
    grid: Annotated[int, typer.Option("--grid", min=2, help="Scan points per field.")] = 7,
    jobs: Jobs = 1,
    cluster: Cluster = None,
    workers: Workers = 2,
    out: Annotated[
        Path | None, typer.Option("--out", help="Output folder (default: reports/tune/TARGET).")
    ] = None,
) -> None:
    """Tune EGS application parameters against a shift-quality objective over conditions.

    Every candidate runs every condition (the variants of a sweep: oil temperatures, loads,
    pedals); the objective is the worst judged shift's KPI, and the limits of reference/
    scoring.toml for each shift's type and the conditions' own expectations are
    constraints. Prints the start, the optimum and what each condition gained, and the
    trade-off curve of the scan; writes tune.json and optimum.toml (the fields it set, as a
    scenario writes them). The runs go side by side to -j worker processes or to a Dask
    cluster's workers (--cluster), which read the conditions' files at the paths they have
    here. Exit 1 when no candidate meets every constraint, 2 for a bad request, 3 when the
    cluster does not answer.

    Example: gbtest tune sweeps/tune_fig15_e_fill.toml --param calibration.fill.E.fast_s
    --shift 1-2 --bounds calibration.fill.E.fast_s=0.02:0.14 -j 2
    """
    paths = [p.strip() for p in param.split(",") if p.strip()]
    req = TuneRequest(target, paths, objective, shift, _guarded(lambda: _bounds(bounds or [])),
                      grid, jobs, out, cluster, workers)  # fmt: skip
    done = _guarded(lambda: run_tune(req, lambda line: typer.echo(f"  {line}")))
    typer.echo(f"{'condition':<44} {'start':>9} {'optimum':>9}  {objective}; slip s; peak bar")
    for a, b in zip(done.start.judged, done.best.judged, strict=True):
        typer.echo(f"{a.condition:<44} {_num(a.objective):>9} {_num(b.objective):>9}  "
                   f"{_num(a.slip_s)} -> {_num(b.slip_s)}; "
                   f"{_num(a.oncoming_peak_bar)} -> {_num(b.oncoming_peak_bar)}")  # fmt: skip
        for v in b.violations:
            typer.echo(f"  still: {v}")
    typer.echo("trade-off (scan): " + "; ".join(
        f"{', '.join(f'{x:.4g}' for x in c.x)} -> {_num(c.objective)}"
        f"{'' if c.feasible else ' (infeasible)'}" for c in done.scanned))  # fmt: skip
    best = ", ".join(f"{p} = {x:.4g}" for p, x in zip(done.params, done.best.x, strict=True))
    verdict = "feasible" if done.best.feasible else "infeasible"
    files = ", ".join(f.name for f in done.files)
    typer.echo(f"optimum: {best} ({verdict}); {done.evaluations} runs; {files} in {done.out}")
    _exit(0 if done.best.feasible else 1)


def _num(v: float | None) -> str:
    return "-" if v is None or not math.isfinite(v) else f"{v:.3g}"


def _bounds(specs: list[str]) -> dict[str, tuple[float, float]]:
    out = {}
    for spec in specs:
        path, _, span = spec.partition("=")
        lo, _, hi = span.partition(":")
        try:
            out[path.strip()] = (float(lo), float(hi))
        except ValueError:
            raise InputError("", "--bounds", f"expected PATH=LO:HI, got {spec!r}") from None
    return out


@reference_app.command("build")
def reference_build(
    paths: Annotated[
        list[str] | None,
        typer.Argument(help="Scenario files or folders (default: scenarios/)."),
    ] = None,
    out: Annotated[Path, typer.Option("--out", help="Folder of the golden traces.")] = Path(
        "reference/golden"
    ),
    jobs: Jobs = 1,
    model: Annotated[
        str,
        typer.Option("--model", help="Plant model of the golden traces: acausal, causal or both."),
    ] = "both",
) -> None:
    """Run each plant scenario on the acausal reference and on the causal model and store
    its golden traces (the pressures, speeds, acceleration and gear) with their provenance:
    model, gbtest version, parameter hash, solver tolerances; in OUT/acausal and OUT/causal.
    `gbtest run --against OUT` scores each run against its own model's golden trace (the
    acausal one where its model has none) and fails a run that leaves its tube.

    Example: gbtest reference build -j 2"""
    built = _guarded(
        lambda: build_references(
            paths or ["scenarios"], out, jobs, lambda _, e: _error(e), _built, model
        )
    )
    typer.echo(f"{built.count} golden traces in {built.folder}")
    _exit(built.exit_code)


def _built(b: Built) -> None:
    if b.error is not None:
        _error(b.error)
    else:
        typer.echo(f"[{b.done}/{b.total}] {b.name} ({b.model}) -> {b.path}", err=True)


@app.command()
def egs(
    bus: Annotated[
        str | None,
        typer.Option(
            "--bus", help="INTERFACE:CHANNEL to serve, e.g. socketcan:vcan0; or config:SECTION."
        ),
    ] = None,
    config: Annotated[
        Path | None, typer.Option("--config", help="gbtest config file with a \\[bus] table.")
    ] = None,
    bitrate: Bitrate = None,
    duration: Annotated[
        float | None, typer.Option("--duration", help="Stop after this many seconds.")
    ] = None,
    circuit: Annotated[
        Path | None,
        typer.Option(
            "--circuit",
            help="Hydraulic circuit whose controller to serve: its DBC, actuator table and "
            "calibration (default: reference/hydraulics/zf5hp24.toml).",
        ),
    ] = None,
) -> None:
    """Run gbtest's virtual EGS as a CAN node in real time (until Ctrl-C), e.g. for
    `gbtest run --controller hardware` in another process or on a bench.

    Example: gbtest egs --bus socketcan:vcan0"""
    node = _guarded(lambda: open_node(bus, bitrate, config, circuit))
    typer.echo(
        f"virtual EGS on {node.spec}, {1 / node.cal.cycle_s:.0f} Hz; Ctrl-C stops it", err=True
    )
    _guarded(lambda: node.serve(duration))


@app.command()
def init(
    folder: Annotated[Path, typer.Argument(help="Folder of the new project (made if missing).")],
    force: Annotated[
        bool,
        typer.Option(
            "--force",
            help="Write into a folder that is not empty: the starter's files replace those of "
            "the same names, the others stay.",
        ),
    ] = False,
) -> None:
    """Make a starter project to edit: the example scenarios and sweeps, the fault catalogue,
    the reference data (parameter sets, topologies, circuits, the DBC, scoring limits, golden
    traces) and a README.md that says what to run.

    Run gbtest from the new folder: its reference/ and faults/ are then the ones gbtest reads,
    so an edited parameter is the one a run uses. A folder with anything in it is refused
    (exit 2) unless --force.

    Example: gbtest init gearbox-tests && cd gearbox-tests && gbtest run scenarios/
    """
    written = _guarded(lambda: init_project(folder, force))
    names = ", ".join(p.name + ("/" if p.is_dir() else "") for p in written)
    typer.echo(f"gbtest project in {folder}: {names}")
    typer.echo(f"next: cd {folder} && gbtest run scenarios/")


def _figures(res: Json, as_json: bool) -> None:
    """A benchmark's figures, as JSON or one per line."""
    if as_json:
        typer.echo(json.dumps(res, indent=2))
        return
    for k, v in res.items():
        typer.echo(f"{k:28s} {v:.4g}" if isinstance(v, float) else f"{k:28s} {v}")


BenchCpu = Annotated[
    int | None,
    typer.Option(
        "--cpu",
        help="The CPU the benchmark runs on (default: the last one; -1: wherever the "
        "scheduler puts it). On a shared machine runs moved between CPUs differ by up to 2x; "
        "pinned, by about a tenth.",
    ),
]


@bench_app.command("plant")
def bench_plant_cmd(
    scenario: Annotated[Path, typer.Option("--scenario", help="Scenario to run.")] = Path(
        "scenarios/paper_n12.toml"
    ),
    as_json: AsJson = False,
    repeats: Annotated[int, typer.Option("--repeats", min=1, help="Causal runs to time.")] = 5,
    cpu: BenchCpu = None,
) -> None:
    """Causal plant RTF at 1 kHz and each part of its step in µs (causal_part_*); acausal RTF
    with BDF, LSODA and Radau on its compiled evaluation, and with BDF on the Python one
    (GBTEST_ACAUSAL_JIT=off), each with its solver effort; the compiled evaluation's first-use
    cost (numba compiles it or loads its cache). It runs on one CPU (--cpu).

    Example: gbtest bench plant --json"""
    _figures(_guarded(lambda: bench_plant(scenario, repeats, cpu)), as_json)


@bench_app.command("loop")
def bench_loop_cmd(
    scenario: Annotated[
        Path, typer.Option("--scenario", help="Closed-loop scenario to run.")
    ] = Path("scenarios/paper_n12_closed_loop.toml"),
    as_json: AsJson = False,
    repeats: Annotated[int, typer.Option("--repeats", min=1, help="Runs to time.")] = 3,
    profile: Annotated[
        bool,
        typer.Option(
            "--profile",
            help="One more run with its parts timed: µs per controller cycle of the plant, "
            "the controller, the I/O unit's and the EGS's send and receive, the bus and the "
            "loop (the RTF comes from the runs without timers).",
        ),
    ] = False,
    cpu: BenchCpu = None,
) -> None:
    """Closed loop in lock-step (causal plant, virtual EGS, CAN on the lock-step bus): RTF;
    with --profile, where a controller cycle's time goes. It runs on one CPU (--cpu).

    Example: gbtest bench loop --profile"""
    _figures(_guarded(lambda: bench_loop(scenario, repeats, profile, cpu)), as_json)


@bench_app.command("identify")
def bench_identify_cmd(
    scenario: Annotated[
        Path, typer.Option("--scenario", help="Open-loop scenario the recording is made of.")
    ] = Path("scenarios/paper_n12.toml"),
    jobs: Jobs = 2,
    seed: Annotated[int, typer.Option("--seed", min=0, help="The recording's noise.")] = 1,
    as_json: AsJson = False,
) -> None:
    """Identification on a synthetic recording with a known truth (E's fill volume,
    friction and seal leakage, EDS5's lag changed by 20-30 %; the car's signals with sensor
    noise and CAN quantisation): plant runs per fit, wall time serially and with -j N, each
    estimate's error beside its 95 % interval, and what the signals cannot tell.

    Example: gbtest bench identify -j 2"""
    res = _guarded(lambda: bench_identify(scenario, jobs, seed))
    if as_json:
        typer.echo(json.dumps(res, indent=2))
    else:
        print_identify(res)


@bench_app.command("sweep")
def bench_sweep_cmd(
    sweep: Annotated[Path, typer.Option("--sweep", help="Sweep file to run.")] = Path(
        "sweeps/failure_matrix.toml"
    ),
    workers: Annotated[
        int, typer.Option("--workers", min=2, help="Worker processes (-j, LocalCluster).")
    ] = 2,
    repeats: Annotated[
        int, typer.Option("--repeats", min=1, help="Rounds; each mode keeps its fastest.")
    ] = 1,
    as_json: AsJson = False,
) -> None:
    """A sweep end to end in-process, with -j N and on a LocalCluster of N workers:
    throughput, speed-ups, overhead per variant. Needs the extra: pip install -e ".\\[cluster]".

    Example: gbtest bench sweep -j 2"""
    _figures(_guarded(lambda: bench_sweep(sweep, workers, repeats)), as_json)


@bench_app.command("grid")
def bench_grid_cmd(
    sweep: Annotated[
        Path, typer.Option("--sweep", help="Sweep file whose first axes make the grids.")
    ] = Path("sweeps/fill_grid_A.toml"),
    variants: Annotated[
        list[int] | None,
        typer.Option(
            "--variants",
            help="Grid sizes to run, each the product of the sweep's first axes (repeatable; "
            "default 1000 and 10000).",
        ),
    ] = None,
    mode: Annotated[
        str, typer.Option("--mode", help="cluster (a LocalCluster) or processes (-j).")
    ] = "cluster",
    workers: Annotated[int, typer.Option("--workers", min=1, help="Worker processes.")] = 2,
    as_json: AsJson = False,
) -> None:
    """A generated grid at scale: each size run end to end by gbtest run (a fresh process, on a
    LocalCluster or with -j), its variants per second, and the client's peak resident size,
    its size when the first result came (the variants loaded) and what running and reporting
    added beyond it. 10,000 variants take a few minutes on two cores. The cluster mode needs
    the extra: pip install -e ".\\[cluster]".

    Example: gbtest bench grid --variants 1000 --variants 10000 --mode processes"""
    sizes = variants or [1000, 10000]
    _figures(_guarded(lambda: bench_grid(sweep, sizes, mode, workers)), as_json)


@bench_app.command("realtime")
def bench_realtime_cmd(
    seconds: Annotated[
        float, typer.Option("--seconds", min=0.1, help="Wall-clock time of each run.")
    ] = 20.0,
    scenario: Annotated[
        Path, typer.Option("--scenario", help="Closed-loop scenario to drive.")
    ] = Path("scenarios/part_load_upshifts.toml"),
    load: Annotated[
        bool, typer.Option("--load/--no-load", help="Also with a busy process on another CPU.")
    ] = True,
    settings: Annotated[
        str,
        typer.Option("--settings", help="Which runs: both (off and on), on or off."),
    ] = "both",
    as_json: AsJson = False,
) -> None:
    """Real-time mode at 1 kHz, with and without the real-time settings (SCHED_FIFO, locked
    memory, one CPU, the garbage collector frozen), idle and with a competing load that it
    starts and stops itself: deadline misses, lateness percentiles, the longest stall and
    when it happened, step time, and what each run got of the settings.

    Example: gbtest bench realtime --seconds 300 (the issue's 5 minutes per run)"""
    _guarded(lambda: one_of("--settings", settings, ("both", "on", "off")))
    res = _guarded(lambda: bench_realtime(scenario, seconds, load, settings))
    if as_json:
        typer.echo(json.dumps(res, indent=2))
    else:
        print_realtime(res)


@bench_app.command("shifts")
def bench_shifts_cmd(as_json: AsJson = False) -> None:
    """Shift quality over the suite's closed-loop shifts (about 30 s): each shift's inertia
    phase, peak jerk and shift time, and per kind (part- and full-load upshifts, downshifts,
    garage shifts) their range beside a production calibration's.

    Example: gbtest bench shifts --json"""
    if as_json:
        typer.echo(json.dumps(_guarded(bench_shifts), indent=2))
    else:
        print_shifts(_guarded(shift_table))


@bench_app.command("vehicle")
def bench_vehicle_cmd(
    wet: Annotated[
        float, typer.Option("--wet", min=0.05, max=1.2, help="The wet road's grip (road/friction).")
    ] = 0.5,
    as_json: AsJson = False,
) -> None:
    """The reference car at the road (closed loop, causal): launch acceleration, 0-100 km/h,
    wheel slip on a wet road, 80-120 km/h kickdown, top speed with and without the limiter,
    the causal line pressure's offset from the acausal reference's; fill times at -20, 20 and
    80 °C oil beside the EGS52 high-fill times, and the oil's warming at converter stall.
    Each figure beside what the real car does.

    Example: gbtest bench vehicle
    """
    res = _guarded(lambda: bench_vehicle(wet))
    if as_json:
        _figures(res, as_json)
    else:
        print_table(res)


def main() -> None:
    # one name however it is started (python -m gbtest included): the usage lines and the
    # completion script name the command a user types
    app(prog_name="gbtest")


if __name__ == "__main__":
    main()
