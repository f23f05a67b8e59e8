"""gbtest command line: parse, call, print, exit codes (0 pass, 1 fail, 2 bad input, 3 infra)."""

from __future__ import annotations

import contextlib
import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any, TypeVar

import typer

from gbtest.errors import GbtestError

app = typer.Typer(
    help="gbtest: hardware-in-the-loop verification suite for automatic-gearbox controllers. "
    "Exit codes: 0 all passed, 1 a scenario failed, 2 bad usage or bad input, "
    "3 infrastructure (bus not available, controller not answering), 130 interrupted.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

T = TypeVar("T")


@app.callback()
def _root() -> None:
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
    for line in str(exc).splitlines():
        typer.echo(f"gbtest: error: {line}", err=True)


def _load_all(files: list[Path]) -> tuple[list[Any], list[tuple[Path, GbtestError]]]:
    """Every scenario (sweeps expanded) of the files, and the files that are bad."""
    variants, bad, _ = _load_variants(files)
    return [v.scenario for v in variants], bad


@app.command()
def gearbox(
    file: Annotated[
        Path | None,
        typer.Argument(help="Gearbox network file (default: reference/gearbox/zf5hp24.toml)."),
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON instead of a table.")] = False,
) -> None:
    """Print each gear's engaged elements, ratio and open-element slips, from the topology."""
    from gbtest.mechanics.gearbox import gearbox_of
    from gbtest.mechanics.loader import load_network
    from gbtest.paths import default_gearbox

    def run() -> None:
        path = file if file is not None else default_gearbox()
        gb = gearbox_of(load_network(path))
        gears: dict[str, Any] = {
            name: {"elements": k.elements, "ratio": k.ratio, "slip": k.slip}
            for name, k in gb.kinematics.items()
        }
        if as_json:
            typer.echo(json.dumps({"file": str(path), "gears": gears}, indent=2))
            return
        typer.echo(f"{path}: input {gb.input}, output {gb.output}")
        typer.echo("slip = w_b - w_a of each open element per unit input speed")
        typer.echo(f"{'gear':<5} {'elements':<10} {'ratio':>9}  slip")
        for name, g in gears.items():
            ratio = "neutral" if g["ratio"] is None else f"{g['ratio']:.4f}"
            slips = "  ".join(f"{e} {v:+.4f}" for e, v in g["slip"].items())
            typer.echo(f"{name:<5} {'+'.join(g['elements']):<10} {ratio:>9}  {slips}")

    _guarded(run)


@app.command()
def run(
    paths: Annotated[
        list[str], typer.Argument(help="Scenario files, sweep files, folders of them, or globs.")
    ],
    keyword: Annotated[
        str | None,
        typer.Option(
            "-k",
            help="Run only scenarios whose name or tags contain this text, or whose id "
            "starts with it.",
        ),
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
        typer.Option("--bus", help="INTERFACE:CHANNEL, e.g. socketcan:can0, serial:/dev/pts/3."),
    ] = None,
    bitrate: Annotated[int | None, typer.Option("--bitrate", help="Bus bit rate.")] = None,
    config: Annotated[
        Path | None,
        typer.Option("--config", help="gbtest config file with a [bus] table (--bus wins)."),
    ] = None,
    realtime: Annotated[
        bool, typer.Option("--realtime", help="Pace the loop to the wall clock.")
    ] = False,
    jobs: Annotated[int, typer.Option("-j", "--jobs", min=1, help="Worker processes.")] = 1,
    cluster: Annotated[
        str | None,
        typer.Option(
            "--cluster",
            help="Run on a Dask cluster: tcp://HOST:PORT of its scheduler, or local for a "
            'LocalCluster on this machine (needs the extra: pip install -e ".[cluster]").',
        ),
    ] = None,
    workers: Annotated[
        int, typer.Option("--workers", min=1, help="--cluster local: worker processes.")
    ] = 2,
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
            help="Score each run against its golden trace in this folder (reference/golden).",
        ),
    ] = None,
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
        typer.Option(
            "--rerun", help="Write a rerun recording (rerun/<scenario>.rrd) per scenario."
        ),
    ] = False,
) -> None:
    """Run scenarios and sweeps, print a results table, write the reports (summary.json,
    junit.xml, report.html with a heat map per sweep, traces, CAN logs).

    A scenario with a [sweep] runs as one variant per combination of the swept values; a
    sweep file ([matrix]) crosses scenarios, faults, parameters and seeds. Each variant has
    a stable id (printed as it finishes, in summary.json): --variant ID runs it again.

    Exit code 0 when every scenario passed (or failed as expected), 1 when one failed,
    2 when a scenario file is bad (the others still run), 3 when the bus cannot be opened,
    the controller stops answering or the cluster does not answer, 130 when interrupted (the
    reports of the scenarios that finished stay, in every case).
    """
    from gbtest.can.bus import bus_from_config, parse_bus
    from gbtest.report.html import MAX_SWEEP_PLOTS
    from gbtest.report.summary import SummaryWriter, new_run_dir, read_earlier
    from gbtest.run.runner import LoopChoice
    from gbtest.scenario.load import collect
    from gbtest.session.variant import RunOptions, Task, how, run_task

    if controller not in (None, "virtual", "hardware"):
        typer.echo("gbtest: error: --controller: expected virtual or hardware", err=True)
        raise typer.Exit(2)
    if model not in (None, "causal", "acausal"):
        typer.echo("gbtest: error: --model: expected causal or acausal", err=True)
        raise typer.Exit(2)
    if cluster is not None and jobs > 1:
        typer.echo("gbtest: error: -j: with --cluster the cluster's workers run the variants "
                   "(--workers N for a local one)", err=True)  # fmt: skip
        raise typer.Exit(2)
    spec = None
    if bus:
        spec = _guarded(lambda: parse_bus(bus, bitrate))
    elif config is not None:
        spec = _guarded(lambda: bus_from_config(str(config)))
    t_start = time.perf_counter()
    choice = LoopChoice(controller, spec, realtime, seed)
    if rerun:
        from gbtest.report.rerun import _rr

        _guarded(_rr)  # the SDK is an extra: say so before running anything
    vs = None
    if against is not None:
        if not against.is_dir():
            typer.echo(f"gbtest: error: --against: no folder {against}", err=True)
            raise typer.Exit(2)
        if not (p_tol >= 0.0 and time_tol >= 0.0):
            typer.echo("gbtest: error: --p-tol, --time-tol: expected values >= 0", err=True)
            raise typer.Exit(2)
        vs = (against, p_tol, time_tol)
    files = _guarded(lambda: collect(paths))
    if not files:
        typer.echo(f"gbtest: error: no scenario files in {' '.join(paths)}", err=True)
        raise typer.Exit(2)
    if resume and out is None:
        typer.echo("gbtest: error: --resume: name the run folder to resume with --out", err=True)
        raise typer.Exit(2)
    earlier: dict[str, tuple[int, dict[str, Any]]] = {}  # id -> (position, entry)
    old_sweeps: dict[str, Any] = {}
    if resume and out is not None:
        old, old_sweeps = _guarded(lambda: read_earlier(out))
        earlier = {e["id"]: (j, e) for j, e in enumerate(old)}
    base = RunOptions(choice, model, None, vs, rerun)
    loaded, bad_files, layouts = _load_variants(files)
    seeded = next((v for v in loaded if "seed" in v.scenario.variant), None)
    if seed is not None and seeded is not None:
        typer.echo(f"gbtest: error: --seed: the sweep {seeded.sweep} has a seed axis of its "
                   "own (matrix.seeds): leave --seed out", err=True)  # fmt: skip
        raise typer.Exit(2)
    ids = [v.scenario.run_id(seed, *how(v.scenario, base)) for v in loaded]
    wanted = [w.lower() for w in variant or []]
    selected = [
        (v, rid)
        for v, rid in zip(loaded, ids, strict=True)
        if _selected(v.scenario, rid, keyword) and (not wanted or any(map(rid.startswith, wanted)))
    ]
    if wanted and not selected:
        typer.echo(f"gbtest: error: --variant: no variant with id {', '.join(wanted)} in "
                   f"{' '.join(paths)}", err=True)  # fmt: skip
        raise typer.Exit(2)
    rows: dict[float, tuple[str, str, str, str]] = {}
    todo: list[tuple[int, Any, str]] = []  # (position in the file order, variant, id)
    kept: list[tuple[float, dict[str, Any]]] = []
    for k, (v, rid) in enumerate(selected):
        before = earlier.pop(rid, None)
        if before is None or before[1].get("verdict") not in ("pass", "fail", "xfail"):
            todo.append((k, v, rid))
            continue
        kept.append((k, before[1]))
        notes = "; ".join(before[1].get("failures", []))
        gears = " ".join(before[1].get("gear_sequence", []))
        rows[k] = (v.scenario.name, before[1]["verdict"], gears, f"(kept) {notes}".strip())
    # what this run does not select stays as the earlier run left it, after the rest; a
    # scenario run again under other settings replaces its old entry (and trace file)
    running = {v.scenario.name for _, v, _ in todo}
    kept += [(1e6 + j, e) for j, e in earlier.values() if e.get("name") not in running]
    hardware = choice.controller == "hardware" or any(
        v.scenario.controller == "hardware" for _, v, _ in todo
    )
    if (jobs > 1 or cluster is not None) and (hardware or realtime):
        typer.echo("gbtest: error: -j/--cluster: hardware and real-time runs are serial (one "
                   "bus, paced to the wall clock): run them without -j and --cluster",
                   err=True)  # fmt: skip
        raise typer.Exit(2)
    from gbtest.session.executors import make_executor

    executor = _guarded(lambda: make_executor(jobs, cluster, workers))
    out_dir = out if out is not None else new_run_dir(Path("reports"))
    out_dir.mkdir(parents=True, exist_ok=True)
    sweeps = {**old_sweeps, **{name: info.as_dict() for name, info in layouts.items()}}
    writer = SummaryWriter(out_dir, kept, sweeps)
    bad_input = infra = False
    for n, (f, exc) in enumerate(bad_files):
        _error(exc)
        writer.add_error(str(f), f.stem, str(exc), position=-1.0 - len(bad_files) + n)
        rows[-1.0 - len(bad_files) + n] = (f.stem, "error", "", str(exc).splitlines()[0])
        bad_input = True
    if resume and kept:
        typer.echo(f"resuming: {len(selected) - len(todo)} kept, {len(todo)} to run", err=True)
    sizes = {name: sum(1 for v in loaded if v.sweep == name) for name in layouts}
    options = {
        plots: RunOptions(choice, model, out_dir, vs, rerun, executor.ships, plots)
        for plots in ("all", "failed")
    }
    tasks = [
        Task(i, v.doc, v.scenario.file, v.scenario.name, v.scenario.variant, rid,
             options["failed" if sizes.get(v.sweep or "", 0) > MAX_SWEEP_PLOTS else "all"])
        for i, (_, v, rid) in enumerate(todo)
    ]  # fmt: skip
    done = 0
    interrupted = False
    work_s = report_s = 0.0  # the scenarios' run time, and the reports' share of it
    t_loop = time.perf_counter()
    try:
        for outcome in executor.run(run_task, tasks):
            done += 1
            k, v, rid = todo[outcome.index]
            sc = v.scenario
            left = _eta(time.perf_counter() - t_loop, done, len(todo))
            _store(out_dir, outcome.files)
            of_sweep = {"sweep": v.sweep} if v.sweep else {}  # the heat maps find it by this
            if outcome.error is not None:
                err = outcome.error
                _error(err)
                where = {"id": rid, "variant": sc.variant, **of_sweep}
                writer.add_error(sc.file, sc.name, str(err), getattr(err, "trace", None), k, where)
                rows[k] = (sc.name, "error", "", str(err).splitlines()[0])
                _progress(done, len(todo), sc.name, "error", None, rid, left)
                if err.exit_code == 3:
                    infra = True
                    break  # the bus or the controller is gone: the rest cannot run either
                bad_input = bad_input or err.exit_code == 2
                continue
            r = outcome.result
            ran = {"worker": outcome.worker, "started": round(outcome.started, 4),
                   "compute_s": round(outcome.compute_s, 4)}  # fmt: skip
            writer.add(r, k, {"run": ran, **of_sweep})
            work_s += r.wall_s
            report_s += r.stats.get("report_s", 0.0)
            gears = " ".join(r.gear_sequence)
            rows[k] = (sc.name, r.verdict, gears, "; ".join(r.failures))
            _progress(done, len(todo), sc.name, r.verdict, r.wall_s, rid, left)
    except KeyboardInterrupt:
        typer.echo(f"gbtest: interrupted: {done} of {len(todo)} scenarios ran", err=True)
        interrupted = True
    finally:
        executor.close()
        writer.close()
    rows = dict(sorted(rows.items()))
    from gbtest.report.html import build_html

    t_html = time.perf_counter()
    build_html(out_dir, writer.plots)
    writing = report_s + writer.write_s + time.perf_counter() - t_html
    total = time.perf_counter() - t_start
    table = list(rows.values())
    width = max([len(r[0]) for r in table] + [8])
    typer.echo(f"{'scenario':<{width}}  {'verdict':<7}  {'gears':<12}  notes")
    for name, verdict, gears, notes in table:
        typer.echo(f"{name:<{width}}  {verdict:<7}  {gears:<12}  {notes}")
    counts = {v: sum(1 for r in table if r[1] == v) for v in ("pass", "fail", "xfail", "error")}
    typer.echo(
        ", ".join(f"{n} {v}" for v, n in counts.items() if n)
        + f"  ->  {out_dir}  ({total:.1f} s; scenarios {work_s:.1f} s, reports {writing:.1f} s)"
    )
    if interrupted:
        raise typer.Exit(130)  # 128 + SIGINT, as shells report an interrupted command
    if infra:
        raise typer.Exit(3)
    if bad_input:
        raise typer.Exit(2)
    if counts["fail"] or counts["error"]:
        raise typer.Exit(1)


def _load_variants(files: list[Path]) -> tuple[list[Any], list[tuple[Path, GbtestError]], Any]:
    """Every variant of the files (sweeps expanded), the files that are bad, and the layout
    of each sweep by name."""
    from gbtest.session.matrix import load_variants

    variants: list[Any] = []
    bad: list[tuple[Path, GbtestError]] = []
    layouts: dict[str, Any] = {}
    for f in files:
        try:
            found, info = load_variants(f)
        except GbtestError as exc:
            bad.append((f, exc))
            continue
        variants += found
        if info is not None:
            layouts[info.name] = info
    return variants, bad, layouts


def _selected(sc: Any, rid: str, keyword: str | None) -> bool:
    """-k: the text in the scenario's name or one of its tags, or the start of its id (a
    number inside an id would pick unrelated variants)."""
    return (
        not keyword
        or keyword in sc.name
        or rid.startswith(keyword)
        or any(keyword in t for t in sc.tags)
    )


def _store(out: Path, files: dict[str, bytes]) -> None:
    """Files a remote worker shipped back, into the run folder (and nowhere else)."""
    for rel, data in files.items():
        path = Path(rel)
        if path.is_absolute() or ".." in path.parts:
            continue
        (out / path).parent.mkdir(parents=True, exist_ok=True)
        (out / path).write_bytes(data)


def _eta(elapsed: float, done: int, total: int) -> float | None:
    """Time left at the pace so far (None when nothing is left or nothing is known)."""
    return elapsed / done * (total - done) if 0 < done < total else None


def _progress(
    done: int,
    total: int,
    name: str,
    verdict: str,
    wall_s: float | None,
    rid: str = "",
    left: float | None = None,
) -> None:
    took = f"  {wall_s:.1f} s" if wall_s is not None else ""
    ident = f"  id {rid}" if rid else ""
    eta = ""
    if left is not None:
        m, s = divmod(round(left), 60)
        eta = f"  ~{m} min {s:02d} s left" if m else f"  ~{s} s left"
    typer.echo(f"[{done}/{total}] {verdict:<5} {name}{took}{ident}{eta}", err=True)


@app.command()
def report(
    run_dir: Annotated[Path, typer.Argument(help="A run folder (with summary.json).")],
) -> None:
    """Rebuild report.html of a run from its summary.json and stored traces."""
    from gbtest.errors import InputError
    from gbtest.report.html import build_html

    def run() -> None:
        if not (run_dir / "summary.json").is_file():
            raise InputError(str(run_dir), "", "no summary.json: not a gbtest run folder")
        typer.echo(str(build_html(run_dir)))

    _guarded(run)


@app.command()
def diff(
    run_a: Annotated[Path, typer.Argument(help="Reference run folder.")],
    run_b: Annotated[Path, typer.Argument(help="Run folder compared with it.")],
    p_tol: Annotated[float, typer.Option("--p-tol", help="Pressure tube, bar.")] = 0.3,
    time_tol: Annotated[float, typer.Option("--time-tol", help="Time tube, s.")] = 0.01,
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON instead of a table.")] = False,
) -> None:
    """Pressure and speed deviations between two runs, scenario by scenario (e.g. hardware
    against virtual EGS, causal against acausal): RMS, maximum, where, tube verdict."""
    from gbtest.scoring.golden import diff_runs

    if not (p_tol >= 0.0 and time_tol >= 0.0):
        typer.echo("gbtest: error: --p-tol, --time-tol: expected values >= 0", err=True)
        raise typer.Exit(2)
    result = _guarded(lambda: diff_runs(run_a, run_b, p_tol, time_tol))
    if as_json:
        typer.echo(json.dumps(result, indent=2))
        return
    typer.echo(f"{run_b} against {run_a}; tube +-{p_tol:g} bar, +-{time_tol:g} s")
    typer.echo(f"{'scenario':<30} {'signal':<9} {'rms':>9} {'max':>9} {'t_max s':>8}  tube")
    for name, signals in result["scenarios"].items():
        for sig, d in signals.items():
            typer.echo(
                f"{name:<30} {sig:<9} {d['rms']:>9.4g} {d['max']:>9.4g} {d['t_max']:>8.3f}  "
                f"{'ok' if d['tube_ok'] else 'violated'} {d['unit']}"
            )


@app.command()
def view(
    run_dir: Annotated[Path, typer.Argument(help="A run folder written with --rerun.")],
    scenario: Annotated[
        str | None, typer.Argument(help="One scenario's recording (default: all of them).")
    ] = None,
) -> None:
    """Open the rerun viewer on a run's recordings."""
    import shutil
    import subprocess

    from gbtest.errors import InputError
    from gbtest.paths import safe_name

    def run() -> None:
        files = sorted((run_dir / "rerun").glob("*.rrd"))
        if scenario is not None:
            files = [f for f in files if f.stem == safe_name(scenario)]
        if not files:
            what = f"for {scenario!r} " if scenario else ""
            raise InputError(str(run_dir), "", f"no rerun recording {what}(run with --rerun)")
        viewer = shutil.which("rerun")
        if viewer is None:
            raise InputError(str(run_dir), "", "the rerun viewer is not installed (rerun-sdk)")
        typer.echo(f"opening {len(files)} recording(s) in the rerun viewer")
        subprocess.Popen([viewer, *map(str, files)])

    _guarded(run)


@app.command()
def check(
    paths: Annotated[
        list[str], typer.Argument(help="Scenario files, folders of them, or glob patterns.")
    ],
) -> None:
    """Validate scenario files without running them: one line per error.

    Exit code 0 when every file is valid, 2 when one is not.
    """
    from gbtest.scenario.load import collect
    from gbtest.session.matrix import load_variants

    files = _guarded(lambda: collect(paths))
    bad = 0
    for f in files:
        try:
            found, info = load_variants(f)
        except GbtestError as exc:
            _error(exc)
            bad += 1
            continue
        variants = [v.scenario for v in found]
        if info is not None and info.matrix:  # a sweep file: its variants come from others
            axes = ", ".join(f"{a} ({len(v)})" for a, v in info.axes.items())
            typer.echo(f"ok  {info.file}  (sweep {info.name}: {axes}; {len(found)} variants)")
            continue
        sc = variants[0]
        more = f", {len(variants)} variants" if len(variants) > 1 else ""
        n = len(sc.faults)
        faults = f", {n} fault{'s' if n > 1 else ''}" if n else ""
        typer.echo(
            f"ok  {sc.file}  ({sc.name.split('[')[0]}, {sc.model}, controller {sc.controller}"
            f"{faults}{more})"
        )
    typer.echo(f"{len(files) - bad} valid, {bad} bad")
    if bad:
        raise typer.Exit(2)


@app.command("list")
def list_scenarios(
    paths: Annotated[
        list[str] | None, typer.Argument(help="Scenario files or folders (default: scenarios/).")
    ] = None,
    what: Annotated[str, typer.Option("--what", help="scenarios, faults or all.")] = "all",
) -> None:
    """List the scenarios (model, controller, tags, description) and the fault catalogue
    (each fault with what it targets, its parameters and the reaction it should provoke)."""
    from gbtest.scenario.load import collect
    from gbtest.session.matrix import load_variants

    if what not in ("scenarios", "faults", "all"):
        typer.echo("gbtest: error: --what: expected scenarios, faults or all", err=True)
        raise typer.Exit(2)
    if what in ("scenarios", "all"):
        files = _guarded(lambda: collect(paths or ["scenarios"]))
        typer.echo("scenarios:")
        for f in files:
            try:
                found, info = load_variants(f)
            except GbtestError as exc:
                typer.echo(f"  {f}: invalid: {str(exc).splitlines()[0]}")
                continue
            variants = [v.scenario for v in found]
            if info is not None and info.matrix:
                typer.echo(f"  {info.name:<30} {'sweep':<17} {info.description} "
                           f"({len(found)} variants)")  # fmt: skip
                continue
            sc = variants[0]
            flag = "  [xfail]" if sc.xfail else ""
            more = f" ({len(variants)} variants)" if len(variants) > 1 else ""
            name = sc.name.split("[")[0]
            typer.echo(
                f"  {name:<30} {sc.model:<8} {sc.controller:<8} {sc.description}{flag}{more}"
            )
            if sc.tags:
                typer.echo(f"  {'':<30} tags: {', '.join(sc.tags)}")
    if what in ("faults", "all"):
        from gbtest.faults.catalogue import catalogue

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


@app.command()
def compare(
    reference: Annotated[str, typer.Argument(help="Reference model: acausal or causal.")],
    other: Annotated[str, typer.Argument(help="Model compared with it: causal or acausal.")],
    scenario: Annotated[
        Path | None, typer.Argument(help="Scenario file (default: scenarios/paper_n12.toml).")
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON instead of a table.")] = False,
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
    tolerance-tube verdict; plus the dip of p_A while E fills (the load effect only the
    acausal model shows). Writes both traces, compare.json and pA_pE.svg (the paper's
    Figs. 13/14). SI units in JSON; bar in the table.
    """
    from gbtest.plant.models import MODELS
    from gbtest.report.summary import new_run_dir
    from gbtest.scenario.load import load_scenario
    from gbtest.session.compare import compare_models, to_json, write

    def run() -> None:
        from gbtest.errors import InputError

        for label, m in (("reference", reference), ("other", other)):
            if m not in MODELS:
                raise InputError("", label, f"{m!r} is no plant model; expected acausal or causal")
        if not time_tol > 0.0:
            raise InputError("", "--time-tol", f"expected a time > 0 s, got {time_tol:g}")
        if not p_tol >= 0.0:
            raise InputError("", "--p-tol", f"expected a pressure >= 0 bar, got {p_tol:g}")
        path = scenario if scenario is not None else Path("scenarios/paper_n12.toml")
        sc = load_scenario(path)
        if sc.model == "drivetrain":
            raise InputError(sc.file, "scenario.model", "compare needs a plant scenario")
        result = compare_models(sc, (reference, other), p_tol=p_tol * 1e5, time_tol=time_tol)
        out_dir = out if out is not None else new_run_dir(Path("reports"), "compare-")
        write(result, out_dir)
        if as_json:
            typer.echo(json.dumps(to_json(result), indent=2))
            return
        typer.echo(
            f"{sc.name}: {other} against {reference}; tube +-{p_tol:g} bar, +-{time_tol:g} s"
        )
        typer.echo(f"{'signal':<14} {'rms':>10} {'max':>10} {'t_max s':>8}  {'window s':<15} tube")
        units = {"p/": (1e5, "bar"), "x/": (1e-3, "mm"), "w/": (1.0, "rad/s"), "v/": (1.0, "m/s")}
        units |= {"a/": (1.0, "m/s²"), "T/": (1.0, "N·m")}
        for name, d in result["deviations"].items():
            scale, unit = units.get(name[:2], (1.0, ""))
            win = f"{d.window[0]:.3f}-{d.window[1]:.3f}"
            typer.echo(
                f"{name:<14} {d.rms / scale:>10.4g} {d.max / scale:>10.4g} {d.t_max:>8.3f}  "
                f"{win:<15} {'ok' if d.tube_ok else 'violated'} {unit}"
            )
        for m, dip in result["dips"].items():
            typer.echo(
                f"dip of p_{dip.cylinder} while {dip.filling} fills ({m}): "
                f"{dip.depth / 1e5:.3f} bar at {dip.t_min:.3f} s "
                f"(fill {dip.t_start:.3f}-{dip.t_end:.3f} s)"
            )
        typer.echo(f"traces, compare.json and pA_pE.svg in {out_dir}")

    _guarded(run)


bench_app = typer.Typer(help="Benchmarks: real-time factors and solver statistics.")


def _figures(res: dict[str, Any], as_json: bool) -> None:
    """A benchmark's figures, as JSON or one per line."""
    if as_json:
        typer.echo(json.dumps(res, indent=2))
        return
    for k, v in res.items():
        typer.echo(f"{k:28s} {v:.4g}" if isinstance(v, float) else f"{k:28s} {v}")


app.add_typer(bench_app, name="bench")

reference_app = typer.Typer(help="Golden reference traces, from the acausal reference model.")
app.add_typer(reference_app, name="reference")


def _build_one(sc: Any, folder: Path) -> Any:
    """One golden trace, in a worker: the stored path, or the gbtest error."""
    from gbtest.errors import SimulationError
    from gbtest.run.runner import run_scenario
    from gbtest.scoring import golden

    try:
        r = run_scenario(sc, "acausal")
        return golden.store(folder, sc.name, r.trace, golden.provenance(sc, r.stats))
    except GbtestError as exc:
        return exc
    except Exception as exc:  # a bug in one build must not stop the others
        return SimulationError(f"{sc.file}: internal error: {type(exc).__name__}: {exc}")


@reference_app.command("build")
def reference_build(
    paths: Annotated[
        list[str] | None,
        typer.Argument(help="Scenario files or folders (default: scenarios/)."),
    ] = None,
    out: Annotated[Path, typer.Option("--out", help="Folder of the golden traces.")] = Path(
        "reference/golden"
    ),
    jobs: Annotated[int, typer.Option("-j", "--jobs", min=1, help="Worker processes.")] = 1,
) -> None:
    """Run each plant scenario on the acausal reference and store its golden trace (the
    pressures, speeds, acceleration and gear) with its provenance: gbtest version, parameter
    hash, solver tolerances. `gbtest run --against FOLDER` scores runs against them."""
    from concurrent.futures import ProcessPoolExecutor

    from gbtest.scenario.load import collect

    files = _guarded(lambda: collect(paths or ["scenarios"]))
    scenarios, bad = _load_all(files)
    for _, exc in bad:
        _error(exc)
    plant = [sc for sc in scenarios if sc.model != "drivetrain"]
    failed = bool(bad)
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        results = pool.map(_build_one, plant, [out] * len(plant))
        for k, (sc, res) in enumerate(zip(plant, results, strict=True), 1):
            if isinstance(res, GbtestError):
                _error(res)
                failed = True
                continue
            typer.echo(f"[{k}/{len(plant)}] {sc.name} -> {res}", err=True)
    typer.echo(f"{len(plant)} golden traces in {out}")
    if failed:
        raise typer.Exit(2)


@bench_app.command("plant")
def bench_plant_cmd(
    scenario: Annotated[Path, typer.Option("--scenario", help="Scenario to run.")] = Path(
        "scenarios/paper_n12.toml"
    ),
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False,
    repeats: Annotated[int, typer.Option("--repeats", min=1, help="Causal runs to time.")] = 5,
) -> None:
    """Causal plant RTF at 1 kHz; acausal RTF with BDF and LSODA and their solver effort."""
    from gbtest.bench.runs import bench_plant

    def run() -> None:
        res = bench_plant(scenario, repeats)
        _figures(res, as_json)

    _guarded(run)


@bench_app.command("loop")
def bench_loop_cmd(
    scenario: Annotated[
        Path, typer.Option("--scenario", help="Closed-loop scenario to run.")
    ] = Path("scenarios/paper_n12_closed_loop.toml"),
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False,
    repeats: Annotated[int, typer.Option("--repeats", min=1, help="Runs to time.")] = 3,
) -> None:
    """Closed loop in lock-step (causal plant, virtual EGS, CAN on the virtual bus): RTF."""
    from gbtest.bench.runs import bench_loop

    def run() -> None:
        res = bench_loop(scenario, repeats)
        _figures(res, as_json)

    _guarded(run)


@app.command()
def egs(
    bus: Annotated[
        str | None, typer.Option("--bus", help="INTERFACE:CHANNEL to serve, e.g. socketcan:vcan0.")
    ] = None,
    config: Annotated[
        Path | None, typer.Option("--config", help="gbtest config file with a [bus] table.")
    ] = None,
    bitrate: Annotated[int | None, typer.Option("--bitrate", help="Bus bit rate.")] = None,
    duration: Annotated[
        float | None, typer.Option("--duration", help="Stop after this many seconds.")
    ] = None,
) -> None:
    """Run gbtest's virtual EGS as a CAN node in real time (until Ctrl-C), e.g. for
    `gbtest run --controller hardware` in another process or on a bench."""
    from gbtest.can.bus import bus_from_config, open_port, parse_bus
    from gbtest.can.dbc import Codec
    from gbtest.egs.calibration import load_calibration
    from gbtest.egs.node import serve
    from gbtest.errors import InputError
    from gbtest.paths import reference_file

    def run() -> None:
        if bus:
            spec = parse_bus(bus, bitrate)
        elif config is not None:
            spec = bus_from_config(str(config))
        else:
            raise InputError("", "--bus", "expected --bus INTERFACE:CHANNEL or --config FILE")
        codec = Codec(reference_file("gearbox.dbc"))
        cal = load_calibration(reference_file("egs", "calibration.toml"))
        handle = open_port(spec)
        typer.echo(f"virtual EGS on {spec}, {1 / cal.cycle_s:.0f} Hz; Ctrl-C stops it", err=True)
        with contextlib.suppress(KeyboardInterrupt):
            serve(handle, codec, cal, duration)

    _guarded(run)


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
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False,
) -> None:
    """A sweep end to end in-process, with -j N and on a LocalCluster of N workers:
    throughput, speed-ups, overhead per variant. Needs the extra: pip install -e ".[cluster]"."""
    from gbtest.bench.sweep import bench_sweep

    def run() -> None:
        _figures(bench_sweep(sweep, workers, repeats), as_json)

    _guarded(run)


@bench_app.command("realtime")
def bench_realtime_cmd(
    seconds: Annotated[float, typer.Option("--seconds", min=0.1, help="Wall-clock run.")] = 60.0,
    scenario: Annotated[
        Path, typer.Option("--scenario", help="Closed-loop scenario to drive.")
    ] = Path("scenarios/part_load_upshifts.toml"),
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False,
) -> None:
    """Real-time mode at 1 kHz: deadline misses, step-time and lateness percentiles."""
    from gbtest.bench.runs import bench_realtime

    def run() -> None:
        res = bench_realtime(scenario, seconds)
        _figures(res, as_json)

    _guarded(run)


def main() -> None:
    app()


if __name__ == "__main__":
    main()
