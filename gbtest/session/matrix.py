"""Sweep files: scenarios x faults x parameters x seeds, crossed into variants.

A sweep file holds one ``[matrix]`` table instead of a scenario::

    [matrix]
    name = "failure_matrix"
    description = "every fault class on four manoeuvres at two oil temperatures"
    scenarios = ["manoeuvres/"]          # files, folders or globs, relative to this file
    seeds = [0, 1]                       # optional: the variants' [scenario] seed

    [matrix.parameters]                  # field paths, as in a scenario's [sweep]
    "initial.oil_temp_c" = [20.0, 80.0]

    [[matrix.fault]]                     # one value of the fault axis each, as a [[fault]]
    label = "EDS5 open"                  # optional (default "open_circuit:EDS5")
    fault = "electrical.open_circuit"    # or "none": the manoeuvre without a fault
    target = "EDS5"
    start = 1.0
    expect = { emergency = { after = 1.0, within = 0.3, fault_code = 6 } }  # replaces [expect]

    [[matrix.heatmap]]                   # in report.html (default: verdict, rows by fault)
    value = "1-2.oncoming_peak_bar.E"    # verdict | emergency | wall_s | FROM-TO.kpi[.element]
    rows = "fault"                       # an axis: scenario, fault, a parameter path or seed

Every variant is a scenario document of its own (the manoeuvre's, with the fault appended,
the parameters set and the seed), validated like a scenario file; its id follows from that
document (``Scenario.run_id``). A scenario's own ``[sweep]`` expands here too, so plain
scenario files and sweep files give the same ``Variant`` objects.
"""

from __future__ import annotations

import copy
import math
import re
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import cast

from gbtest.errors import InputError, InputErrors
from gbtest.scenario.load import collect, load_document, read_scenario_file, scenarios_of
from gbtest.scenario.model import Scenario
from gbtest.scenario.sweep import (
    MAX_VARIANTS,
    Axis,
    Draft,
    Swept,
    cross,
    expand,
    field_axis,
    values_of,
    variant_label,
)
from gbtest.schema import (
    Checked,
    Choice,
    Doc,
    Errors,
    Field,
    Invalid,
    Json,
    ListOf,
    Spec,
    Table,
    Text,
    check_keys,
    optional,
)
from gbtest.scoring.kpis import DEFINITIONS

MATRIX_KEYS = ("name", "description", "scenarios", "seeds", "parameters", "fault", "heatmap")
SCALARS = ("verdict", "emergency", "wall_s")  # heat-map values every entry has
PER_ELEMENT = ("oncoming_peak_bar", "slip_energy_j", "peak_slip_power_w")
_KPI = re.compile(r"([RN1-5])-([RN1-5])\.([a-z_]+)(?:\.([A-Za-z0-9_]+))?")
# fields a parameter may not set: the matrix has its own axes for them
_RESERVED = ("sweep", "fault", "scenario.name", "scenario.seed")
NAME = Text("the sweep's name (a string)", empty=False)
DESCRIPTION = Text()
SCENARIOS = ListOf(Text(), "a list of scenario files", min_len=1)


@dataclass
class Variant:
    """One run of a sweep: its validated scenario, the document it was parsed from (all a
    worker needs) and the sweep it belongs to (None: a plain scenario)."""

    scenario: Scenario
    doc: Doc
    sweep: str | None = None


@dataclass(frozen=True)
class Heatmap:
    value: str  # verdict | emergency | wall_s | FROM-TO.kpi[.element]
    rows: str  # the axis along the rows; the other axes make the columns


@dataclass
class SweepInfo:
    """What the report needs to lay a sweep out: its axes and their values, in order."""

    name: str
    file: str
    description: str
    axes: dict[str, list[Swept]]
    heatmaps: list[Heatmap] = field(default_factory=list)
    matrix: bool = False  # a sweep file, not a scenario's own [sweep]

    def as_dict(self) -> Json:
        return {
            "file": self.file,
            "description": self.description,
            "axes": self.axes,
            "heatmaps": [{"value": h.value, "rows": h.rows} for h in self.heatmaps],
        }


@dataclass
class _Fault:
    label: str
    table: Doc | None  # the [[fault]] entry (None: no fault)
    expect: Doc | None  # replaces the manoeuvre's [expect]


def load_variants(path: str | Path) -> tuple[list[Variant], SweepInfo | None]:
    """The variants of a scenario file (one, or one per [sweep] combination) or of a sweep
    file, parsed and checked against the drivetrain, and the sweep's layout (None for a plain
    scenario)."""
    file, data = read_scenario_file(Path(path))
    if "matrix" in data:
        return _matrix(data, file, Path(path))
    found = scenarios_of(data, file)
    if "sweep" not in data:
        return [Variant(sc, doc) for sc, doc in found], None
    # each document parsed: its [scenario] table has a name
    out = [Variant(sc, doc, cast(Checked, doc["scenario"])["name"]) for sc, doc in found]
    axes: dict[str, list[Swept]] = {}
    for v in out:
        _extend_axes(axes, v.scenario.variant)
    first = out[0]
    heatmaps = [Heatmap("verdict", next(iter(axes)))]
    return out, SweepInfo(first.sweep or "", file, first.scenario.description, axes, heatmaps)


def _extend_axes(axes: dict[str, list[Swept]], values: dict[str, Swept]) -> None:
    for k, v in values.items():
        seen = axes.setdefault(k, [])
        if v not in seen:
            seen.append(v)


def _matrix(data: Doc, file: str, path: Path) -> tuple[list[Variant], SweepInfo]:
    errs = Errors(file, unique=True)  # 200 variants can share one mistake: each line once
    check_keys(data, ("matrix",), "", errs)
    m = data["matrix"]
    if not isinstance(m, dict):
        raise InputError(file, "matrix", "expected a table: name, scenarios, fault, parameters")
    check_keys(m, MATRIX_KEYS, "matrix", errs)
    name = NAME.read(m.get("name"), "matrix.name", errs)
    description = DESCRIPTION.read(m.get("description", ""), "matrix.description", errs)
    files = _scenario_files(m.get("scenarios"), path.parent, errs)
    seeds = _seeds(m, file, errs)
    params = _parameters(m.get("parameters", {}), file, errs)
    faults = _faults(m.get("fault"), errs)
    errs.raise_any()
    axes: dict[str, list[Swept]] = {"scenario": []}
    crossed: list[Axis] = []  # the matrix's axes, crossed with each scenario (or variant)
    if faults:
        crossed.append(_fault_axis(faults))
    crossed += params
    if seeds is not None:
        crossed.append(_seed_axis(seeds))
    axes |= {a.name: list(a.values) for a in crossed}
    own: dict[str, list[Swept]] = {}  # the scenarios' own [sweep] axes
    n = math.prod(len(a.values) for a in crossed) * len(files)
    if n > MAX_VARIANTS:
        raise InputError(file, "matrix", f"{n} variants or more: at most {MAX_VARIANTS}")
    out: list[Variant] = []
    for scen in files:
        sfile, sdata = read_scenario_file(scen)
        if "matrix" in sdata:
            errs.add("matrix.scenarios", f"{sfile} is a sweep file itself")
            continue
        bases = list(expand(sdata, sfile)) if "sweep" in sdata else [({}, sdata)]
        for values, _ in bases:
            _extend_axes(own, values)
        for own_values, sdoc in bases:
            clash = [a.name for a in params if a.name in own_values]
            for p in clash:
                errs.add(f'matrix.parameters."{p}"', f"{sfile} sweeps this field itself")
            if clash:
                continue
            for draft in cross(sdoc, crossed):
                v = _variant(draft, sfile, {a.name for a in params}, errs)
                if v is not None:
                    _name(v, own_values, axes["scenario"])
                    out.append(v)
    names = Counter(v.scenario.name for v in out)  # names.count per name: 10,000² steps
    for dup in sorted(n for n, k in names.items() if k > 1):
        errs.add("matrix.scenarios", f"two variants named {dup}: give the scenarios different "
                 "names")  # fmt: skip
    # reported with the variants' errors: check names every error of a file
    heatmaps = _heatmaps(m.get("heatmap"), {**own, **axes}, bool(faults), errs)
    errs.raise_any()
    for v in out:
        v.sweep = str(name)
    layout = {"scenario": axes.pop("scenario"), **own, **axes}
    return out, SweepInfo(str(name), file, str(description), layout, heatmaps, matrix=True)


def _name(v: Variant, own: dict[str, Swept], scenarios: list[Swept]) -> None:
    """Name the variant ``scenario[fault=..,oil_temp_c=..,seed=..]``; note its scenario."""
    sc = v.scenario
    values = {**own, **sc.variant}
    label = variant_label(values)  # empty for a matrix of scenarios alone
    base, sc.name = sc.name, f"{sc.name}[{label}]" if label else sc.name
    sc.variant = {"scenario": base, **values}
    if base not in scenarios:
        scenarios.append(base)


def _fault_axis(faults: list[_Fault]) -> Axis:
    """The fault axis: the j-th value appends its [[fault]] entry to the manoeuvre's and
    replaces its [expect] where it gives one."""

    def apply(doc: Doc, j: int) -> dict[str, str]:
        f, touched = faults[j], {}
        if f.table is not None:
            entries = doc.setdefault("fault", [])
            if isinstance(entries, list):
                touched[f"fault[{len(entries)}]"] = f"matrix.fault[{j}]"
                entries.append(copy.deepcopy(f.table))
        if f.expect is not None:
            doc["expect"] = copy.deepcopy(f.expect)
            touched["expect"] = f"matrix.fault[{j}].expect"
        return touched

    return Axis("fault", [f.label for f in faults], apply)


def _seed_axis(seeds: list[int]) -> Axis:
    def apply(doc: Doc, k: int) -> dict[str, str]:
        head = doc.get("scenario")
        if not isinstance(head, dict):
            return {}  # its parse says what is wrong
        head["seed"] = seeds[k]
        return {"scenario.seed": "matrix.seeds"}

    return Axis("seed", list(seeds), apply)


def _variant(draft: Draft, sfile: str, params: set[str], errs: Errors) -> Variant | None:
    """One variant's document, parsed and checked; its errors, where the matrix caused them,
    blamed on the sweep file's field."""
    if draft.error is not None:
        errs.extend(draft.error)
        return None
    try:
        sc = load_document(draft.doc, sfile)
    except InputError as exc:
        for e in exc.errors if isinstance(exc, InputErrors) else [exc]:
            errs.extend(_blame(e, draft.touched, errs.file, params))
        return None
    sc.variant = draft.values
    return Variant(sc, draft.doc)


def _blame(e: InputError, touched: dict[str, str], file: str, params: set[str]) -> InputError:
    """An error of a variant document, on the sweep file's field where the matrix set it."""
    for prefix, where in touched.items():
        if e.field == prefix or e.field.startswith((prefix + ".", prefix + "[")):
            return InputError(file, where + e.field[len(prefix) :], e.reason)
    for p in params:  # an error of a table the parameter lies in
        if e.field and p.startswith(e.field + "."):
            return InputError(file, touched[p], e.reason)
    return e


def _scenario_files(spec: object, folder: Path, errs: Errors) -> list[Path]:
    listed = SCENARIOS.read(spec, "matrix.scenarios", errs)
    out: list[Path] = []
    for i, s in enumerate(listed or []):
        try:
            found = collect([str(folder / s)])
        except InputError:
            errs.add(f"matrix.scenarios[{i}]", f"no scenario file {s!r} (paths are relative "
                     "to the sweep file)")  # fmt: skip
            continue
        out += [f for f in found if f not in out]
    return out


def _seeds(m: Doc, file: str, errs: Errors) -> list[int] | None:
    if "seeds" not in m:
        return None
    try:
        seeds = values_of(m["seeds"], file, "matrix.seeds")
    except InputError as exc:
        errs.extend(exc)
        return None
    if not all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in seeds):
        errs.add("matrix.seeds", "expected integers >= 0")
        return None
    return [int(s) for s in seeds]


def _parameters(spec: object, file: str, errs: Errors) -> list[Axis]:
    if not isinstance(spec, dict):
        errs.add("matrix.parameters", "expected a table of field path = values")
        return []
    out = []
    for p, values in spec.items():
        where = f'matrix.parameters."{p}"'
        with errs.section():
            if p.startswith(_RESERVED):
                raise InputError(file, where, "the matrix has its own axes for this field: "
                                 "scenarios, fault, seeds")  # fmt: skip
            out.append(field_axis(p, values, file, where))
    return out


def _faults(spec: object, errs: Errors) -> list[_Fault]:
    if spec is None:
        return []
    if not isinstance(spec, list) or not spec:
        errs.add("matrix.fault", "expected [[matrix.fault]] entries")
        return []
    out: list[_Fault] = []
    for j, entry in enumerate(spec):
        where = f"matrix.fault[{j}]"
        if not isinstance(entry, dict):
            errs.add(where, "expected a table like a scenario's [[fault]]")
            continue
        table = {k: v for k, v in entry.items() if k not in ("label", "expect")}
        kind = table.get("fault")
        if not isinstance(kind, str):
            errs.add(f"{where}.fault", 'expected a catalogue fault or "none"')
            continue
        default = "none" if kind == "none" else f"{kind.split('.')[-1]}:{table.get('target')}"
        label = entry.get("label", default)
        expect = entry.get("expect")
        if not isinstance(label, str) or not label or any(c in label for c in ",[]="):
            errs.add(f"{where}.label", "expected a name without , [ ] =")
        elif any(f.label == label for f in out):
            errs.add(f"{where}.label", f"{label!r} twice: give each a label")
        elif any(f.table == (None if kind == "none" else table) and f.expect == expect
                 for f in out):  # fmt: skip
            # the same variants twice, with one id each: --resume could not tell them apart
            errs.add(where, "the same fault and expectations as an earlier entry")
        elif expect is not None and not isinstance(expect, dict):
            errs.add(f"{where}.expect", "expected a table like [expect]")
        elif kind == "none" and len(table) > 1:
            errs.add(where, 'fault = "none" takes only label and expect')
        else:
            out.append(_Fault(label, None if kind == "none" else table, expect))
    return out


@dataclass(frozen=True)
class HeatmapValue(Spec[str]):
    """A heat map's value: verdict, emergency, wall_s, or a shift KPI FROM-TO.kpi[.element]."""

    what: str = "verdict, emergency, wall_s or a shift KPI like 1-2.oncoming_peak_bar.E"

    def parse(self, value: object) -> str:
        if not isinstance(value, str):
            raise Invalid(f"expected {self.what}")
        if value in SCALARS:
            return value
        m = _KPI.fullmatch(value)
        if m is None or m.group(3) not in DEFINITIONS:
            raise Invalid(f"expected {self.what}")
        kpi, element = m.group(3), m.group(4)
        if kpi in PER_ELEMENT and element is None:
            raise Invalid(f"{kpi} is per element: name one, e.g. {value}.E")
        if kpi not in PER_ELEMENT and element is not None:
            raise Invalid(f"{kpi} is one number per shift: no .{element}")
        return value


def _heatmaps(
    spec: object, axes: dict[str, list[Swept]], faults: bool, errs: Errors
) -> list[Heatmap]:
    if spec is None:
        rows = "fault" if faults else next((a for a in axes if a != "scenario"), "scenario")
        return [Heatmap("verdict", rows)]
    entry = Table(
        {
            "value": optional(HeatmapValue(), "verdict"),
            "rows": Field(Choice(tuple(axes), "an axis")),
        },
        what="a table: value, rows",
    )
    found = ListOf(entry, "[[matrix.heatmap]] entries", each=True).read(
        spec, "matrix.heatmap", errs
    )
    return [Heatmap(h["value"], h["rows"]) for h in found or []]
