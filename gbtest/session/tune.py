"""``gbtest tune``: EGS application parameters chosen against a shift-quality objective over
a set of conditions (the variants of a sweep, or one scenario).

A candidate is a value for each tuned field of the scenario documents (a path as a sweep
gives it: ``calibration.fill.E.fast_s``). It is judged by running every condition with it:
the objective is the worst (largest) value of a shift KPI over the judged shifts of all
conditions (``peak_jerk``: minimise the roughest shift), and every limit the scoring file
gives that shift's type (``[shift_limits]`` of reference/scoring.toml: the inertia phase's
range, flare, tie-up, the lock-up bump, the objective's own limit) is a constraint. A
candidate that breaks one, or that makes a condition miss its shift, is infeasible; the
search keeps the best feasible one and, where none is, the least infeasible.

The search: a scan of ``grid`` points per parameter between its bounds (the trade-off curve
is read from it: the objective and the inertia phase of every candidate), then a refinement
from the best scanned point (bounded scalar minimisation for one parameter, Powell for
more). The conditions of one candidate, and the scan's candidates, run side by side with
``jobs`` > 1 or on a Dask cluster (``gbtest.session.executors.Batches``).
"""

from __future__ import annotations

import copy
import itertools
import json
import math
import tomllib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import scipy

from gbtest.errors import GbtestError, InputError
from gbtest.paths import reference_file
from gbtest.run.runner import run_scenario
from gbtest.scenario.load import load_document
from gbtest.scenario.sweep import field_path, set_field
from gbtest.schema import Doc, Json
from gbtest.scoring.shift_limits import LIMITED, shift_limits
from gbtest.session.executors import Batches
from gbtest.session.matrix import Variant, load_variants

DEFAULT_OUT = Path("reports") / "tune"
SPAN = 4.0  # default bounds: start/SPAN .. start·SPAN [E]
PENALTY = 1e3  # per unit of relative violation: any feasible candidate beats any other


@dataclass(frozen=True)
class Judged:
    """One condition run with one candidate: the judged shifts' KPIs, what broke."""

    condition: str
    objective: float | None  # the worst judged shift's KPI (None: no such shift)
    slip_s: float | None
    violations: tuple[str, ...]
    excess: float  # Σ relative violations (0: within every limit)
    oncoming_peak_bar: float | None = None  # the on-coming elements' highest pressure


@dataclass
class Candidate:
    x: tuple[float, ...]
    judged: list[Judged]

    @property
    def feasible(self) -> bool:
        return all(j.objective is not None and j.excess == 0.0 for j in self.judged)

    @property
    def objective(self) -> float:
        values = [j.objective for j in self.judged if j.objective is not None]
        return max(values) if len(values) == len(self.judged) else math.inf

    @property
    def score(self) -> float:
        """What the search minimises: the objective, plus a penalty that puts every
        infeasible candidate behind every feasible one."""
        missing = sum(1 for j in self.judged if j.objective is None)
        excess = sum(j.excess for j in self.judged) + missing
        base = self.objective if math.isfinite(self.objective) else 1e6
        return base + (PENALTY * (1.0 + excess) if excess else 0.0)


@dataclass
class TuneRequest:
    target: Path  # a sweep file or a scenario
    params: list[str]
    objective: str = "peak_jerk"
    shift: str | None = None  # "1-2": the shifts judged (None: every shift between gears)
    bounds: dict[str, tuple[float, float]] = field(default_factory=dict)
    grid: int = 7
    jobs: int = 1
    out: Path | None = None
    cluster: str | None = None  # a Dask scheduler's tcp://HOST:PORT, or local
    workers: int = 2  # a local cluster's worker processes


@dataclass
class Tuned:
    params: list[str]
    start: Candidate
    best: Candidate
    scanned: list[Candidate]
    evaluations: int
    files: list[Path]
    out: Path


def _judge(doc: Doc, file: str, name: str, objective: str, shift: str | None) -> Judged:
    """Run one condition's document; its judged shifts against their types' limits."""
    try:
        sc = load_document(doc, file)
        r = run_scenario(sc)
    except GbtestError as exc:
        return Judged(name, None, None, (str(exc),), 1.0)
    shifts = [
        s for s in r.shifts if shift is None or f"{s['frm']}-{s['to']}" == shift
    ]  # fmt: skip
    if not shifts:
        return Judged(name, None, None, (f"no {shift or ''} shift in the run",), 1.0)
    # the condition's own expectations (a pressure limit in the window E fills, say) bind
    # it as the scoring file's limits do
    broke: list[str] = list(r.failures) if r.verdict == "fail" else []
    excess = float(len(broke))
    for s in shifts:
        for lim in shift_limits().get(str(s["kind"]), ()):
            v = s.get(lim.kpi)
            if not isinstance(v, int | float):
                continue
            why = lim.check(float(v))
            if why is not None:
                broke.append(f"{s['frm']}->{s['to']} ({s['kind']}): {why}")
                bound = lim.hi if v > lim.hi else (lim.lo or lim.hi)
                excess += abs(float(v) - bound) / max(abs(bound), 1e-9)
    values = [float(s[objective]) for s in shifts if isinstance(s.get(objective), int | float)]
    slips = [float(s["slip_s"]) for s in shifts if isinstance(s.get("slip_s"), int | float)]
    peaks = [float(p) for s in shifts for p in dict(s.get("oncoming_peak_bar") or {}).values()]
    return Judged(name, max(values) if values else None, max(slips) if slips else None,
                  tuple(broke), excess, max(peaks) if peaks else None)  # fmt: skip


def _with(v: Variant, params: Sequence[str], x: Sequence[float]) -> Doc:
    doc = copy.deepcopy(v.doc)
    for p, value in zip(params, x, strict=True):
        set_field(doc, field_path(p, "--param", p), float(value), "--param", p)
    return doc


def _job(_: object, args: tuple[Doc, str, str, str, str | None]) -> Judged:
    return _judge(*args)


class Runner:
    """Candidates judged over the conditions, here, in worker processes or on a cluster."""

    def __init__(self, req: TuneRequest, conditions: list[Variant]) -> None:
        self.req, self.conditions = req, conditions
        self.batch = Batches(None, req.jobs, req.cluster, req.workers)
        self.count = 0
        self.seen: dict[tuple[float, ...], Candidate] = {}

    def many(self, xs: list[tuple[float, ...]]) -> list[Candidate]:
        todo = [x for x in dict.fromkeys(xs) if x not in self.seen]
        jobs = [
            (_with(v, self.req.params, x), v.scenario.file, v.scenario.name, self.req.objective,
             self.req.shift)
            for x in todo for v in self.conditions
        ]  # fmt: skip
        self.count += len(jobs)
        done = self.batch.map(_job, jobs)
        n = len(self.conditions)
        for i, x in enumerate(todo):
            self.seen[x] = Candidate(x, done[i * n : (i + 1) * n])
        return [self.seen[x] for x in xs]

    def close(self) -> None:
        self.batch.close()


def start_values(conditions: list[Variant], params: Sequence[str]) -> tuple[float, ...]:
    """Each tuned field's value as the first condition runs it: its document's, else the
    calibration file's."""
    with reference_file("egs", "calibration.toml").open("rb") as f:
        calibration = tomllib.load(f)
    out = []
    for p in params:
        tokens = field_path(p, "--param", p)
        node: object = conditions[0].doc
        for tok in tokens:
            node = node.get(tok) if isinstance(node, dict) and isinstance(tok, str) else None
        if node is None and tokens[0] == "calibration":
            node = calibration
            for tok in tokens[1:]:
                node = node.get(tok) if isinstance(node, dict) and isinstance(tok, str) else None
        if not isinstance(node, int | float) or isinstance(node, bool):
            raise InputError("--param", p, "expected a numeric field the scenario or the "
                             "calibration file gives a value")  # fmt: skip
        out.append(float(node))
    return tuple(out)


def tune(req: TuneRequest, progress: Callable[[str], None] | None = None) -> Tuned:
    if not req.params:
        raise InputError("", "--param", "expected one or more field paths, comma-separated")
    if req.objective not in LIMITED:
        raise InputError("", "--objective", f"expected a shift KPI: {', '.join(LIMITED)}")
    if req.shift is not None and not (len(req.shift) == 3 and req.shift[1] == "-"):
        raise InputError("", "--shift", f"expected FROM-TO such as 1-2, got {req.shift!r}")
    conditions, _ = load_variants(req.target)
    x0 = start_values(conditions, req.params)
    lo = np.array(
        [req.bounds.get(p, (v / SPAN, v * SPAN))[0] for p, v in zip(req.params, x0, strict=True)]
    )
    hi = np.array(
        [req.bounds.get(p, (v / SPAN, v * SPAN))[1] for p, v in zip(req.params, x0, strict=True)]
    )
    if np.any(lo >= hi):
        raise InputError("", "--bounds", "expected LO < HI for every parameter")
    run = Runner(req, conditions)
    say = progress or (lambda _line: None)
    try:
        start = run.many([x0])[0]
        say(f"start {_fmt(x0)}: {_verdict(start)}")
        axes = [np.linspace(a, b, req.grid) for a, b in zip(lo, hi, strict=True)]
        grid = [tuple(float(v) for v in p) for p in itertools.product(*axes)]
        scanned = run.many(grid)
        say(f"scanned {len(grid)} candidates")
        best = min([start, *scanned], key=lambda c: c.score)
        best = _refine(run, best, lo, hi, say)
        evaluations = run.count
    finally:
        run.close()
    out = req.out or DEFAULT_OUT / req.target.stem
    files = _write(out, req, start, best, scanned, evaluations)
    return Tuned(
        req.params, start, best, sorted(scanned, key=lambda c: c.x), evaluations, files, out
    )


def _refine(
    run: Runner, best: Candidate, lo: np.ndarray, hi: np.ndarray, say: Callable[[str], None]
) -> Candidate:
    """From the best scanned candidate, a local search within the bounds."""
    step = (hi - lo) / max(run.req.grid - 1, 1)
    a = np.maximum(lo, np.array(best.x) - step)
    b = np.minimum(hi, np.array(best.x) + step)

    def score(x: np.ndarray) -> float:
        return run.many([tuple(float(v) for v in np.atleast_1d(x))])[0].score

    if len(best.x) == 1:
        opts = {"xatol": 1e-3 * (b[0] - a[0]), "maxiter": 12}
        scipy.optimize.minimize_scalar(score, bounds=(a[0], b[0]), method="bounded", options=opts)
    else:
        box = list(zip(a, b, strict=True))
        opts = {"maxfev": 30, "xtol": 1e-3}
        scipy.optimize.minimize(score, np.array(best.x), method="Powell", bounds=box, options=opts)
    found = min(run.seen.values(), key=lambda c: c.score)
    say(f"refined to {_fmt(found.x)}: {_verdict(found)}")
    return found


def _fmt(x: Sequence[float]) -> str:
    return ", ".join(f"{v:.4g}" for v in x)


def _verdict(c: Candidate) -> str:
    what = "feasible" if c.feasible else "infeasible"
    return f"{what}, objective {c.objective:.4g}"


def as_json(req: TuneRequest, start: Candidate, best: Candidate, scanned: list[Candidate],
            evaluations: int) -> Json:  # fmt: skip
    def cand(c: Candidate) -> Json:
        return {
            "x": dict(zip(req.params, c.x, strict=True)),
            "feasible": c.feasible,
            "objective": c.objective if math.isfinite(c.objective) else None,
            "conditions": [
                {"condition": j.condition, "objective": j.objective, "slip_s": j.slip_s,
                 "oncoming_peak_bar": j.oncoming_peak_bar, "violations": list(j.violations)}
                for j in c.judged
            ],
        }  # fmt: skip

    return {
        "target": str(req.target),
        "objective": req.objective,
        "shift": req.shift,
        "start": cand(start),
        "best": cand(best),
        "trade_off": [cand(c) for c in sorted(scanned, key=lambda c: c.x)],
        "evaluations": evaluations,
    }


def calibration_overrides(params: Sequence[str], x: Sequence[float]) -> str:
    """The optimum as the scenario fields it sets (a scenario's tables take it as it is)."""
    doc: Doc = {}
    for p, v in zip(params, x, strict=True):
        set_field(doc, field_path(p, "--param", p), float(v), "--param", p)
    lines = ["# the optimum of gbtest tune: the fields it set, as a scenario writes them"]
    for head, table in doc.items():
        lines += _toml(head, table)
    return "\n".join(lines) + "\n"


def _toml(head: str, table: object) -> list[str]:
    if not isinstance(table, dict):
        return [f"{head} = {json.dumps(table)}"]
    plain = {k: v for k, v in table.items() if not isinstance(v, dict)}
    out = [f"[{head}]", *(f"{k} = {json.dumps(v)}" for k, v in plain.items())] if plain else []
    for k, v in table.items():
        if isinstance(v, dict):
            out += _toml(f"{head}.{k}", v)
    return out


def _write(out: Path, req: TuneRequest, start: Candidate, best: Candidate,
           scanned: list[Candidate], evaluations: int) -> list[Path]:  # fmt: skip
    out.mkdir(parents=True, exist_ok=True)
    files = [out / "tune.json", out / "optimum.toml"]
    files[0].write_text(json.dumps(as_json(req, start, best, scanned, evaluations), indent=2))
    files[1].write_text(calibration_overrides(req.params, best.x))
    return files
