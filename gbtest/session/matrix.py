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
import itertools
import math
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from gbtest.errors import InputError, InputErrors
from gbtest.scenario.load import _only, _parse, _read, collect
from gbtest.scenario.model import Scenario
from gbtest.scenario.sweep import MAX_VARIANTS, expand, field_path, values_of, variant_label

MATRIX_KEYS = {"name", "description", "scenarios", "seeds", "parameters", "fault", "heatmap"}
SCALARS = ("verdict", "emergency", "wall_s")  # heat-map values every entry has
PER_ELEMENT = ("oncoming_peak_bar", "slip_energy_j", "peak_slip_power_w")
_KPI = re.compile(r"([RN1-5])-([RN1-5])\.([a-z_]+)(?:\.([A-Za-z0-9_]+))?")
# fields a parameter may not set: the matrix has its own axes for them
_RESERVED = ("sweep", "fault", "scenario.name", "scenario.seed")


@dataclass
class Variant:
    """One run of a sweep: its validated scenario, the document it was parsed from (all a
    worker needs) and the sweep it belongs to (None: a plain scenario)."""

    scenario: Scenario
    doc: dict[str, Any]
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
    axes: dict[str, list[Any]]
    heatmaps: list[Heatmap] = field(default_factory=list)
    matrix: bool = False  # a sweep file, not a scenario's own [sweep]

    def as_dict(self) -> dict[str, Any]:
        return {
            "file": self.file,
            "description": self.description,
            "axes": self.axes,
            "heatmaps": [{"value": h.value, "rows": h.rows} for h in self.heatmaps],
        }


@dataclass
class _Fault:
    label: str
    table: dict[str, Any] | None  # the [[fault]] entry (None: no fault)
    expect: dict[str, Any] | None  # replaces the manoeuvre's [expect]


class _Collected:
    """Errors of one sweep file, each line once (200 variants can share one mistake)."""

    def __init__(self) -> None:
        self.items: dict[str, InputError] = {}

    def add(self, exc: InputError) -> None:
        for e in exc.errors if isinstance(exc, InputErrors) else [exc]:
            self.items.setdefault(str(e), e)

    def raise_any(self) -> None:
        errors = list(self.items.values())
        if len(errors) == 1:
            raise errors[0]
        if errors:
            raise InputErrors(errors)


def load_variants(path: str | Path) -> tuple[list[Variant], SweepInfo | None]:
    """The variants of a scenario file (one, or one per [sweep] combination) or of a sweep
    file, and the sweep's layout (None for a plain scenario)."""
    file, data = _read(Path(path))
    if "matrix" in data:
        return _matrix(data, file, Path(path))
    if "sweep" not in data:
        return [Variant(_parse(data, file), data)], None
    errs = _Collected()
    out: list[Variant] = []
    axes: dict[str, list[Any]] = {}
    for values, doc in expand(data, file):
        try:
            sc = _parse(doc, file)
        except InputError as exc:
            errs.add(exc)
            continue
        base = sc.name
        sc.name, sc.variant = f"{base}[{variant_label(values)}]", values
        out.append(Variant(sc, doc, base))
        _extend_axes(axes, values)
    errs.raise_any()
    first = out[0]
    heatmaps = [Heatmap("verdict", next(iter(axes)))]
    return out, SweepInfo(first.sweep or "", file, first.scenario.description, axes, heatmaps)


def _extend_axes(axes: dict[str, list[Any]], values: dict[str, Any]) -> None:
    for k, v in values.items():
        seen = axes.setdefault(k, [])
        if v not in seen:
            seen.append(v)


def _matrix(data: dict[str, Any], file: str, path: Path) -> tuple[list[Variant], SweepInfo]:
    errs = _Collected()
    try:
        _only(data, {"matrix"}, file, "")
    except InputError as exc:
        errs.add(exc)
    m = data["matrix"]
    if not isinstance(m, dict):
        raise InputError(file, "matrix", "expected a table: name, scenarios, fault, parameters")
    try:
        _only(m, MATRIX_KEYS, file, "matrix.")
    except InputError as exc:
        errs.add(exc)
    name = m.get("name")
    if not isinstance(name, str) or not name:
        errs.add(InputError(file, "matrix.name", "expected the sweep's name (a string)"))
    description = m.get("description", "")
    if not isinstance(description, str):
        errs.add(InputError(file, "matrix.description", "expected a string"))
    files = _scenario_files(m.get("scenarios"), file, path.parent, errs)
    seeds = _seeds(m, file, errs)
    params = _parameters(m.get("parameters", {}), file, errs)
    faults = _faults(m.get("fault"), file, errs)
    errs.raise_any()
    axes: dict[str, list[Any]] = {"scenario": []}
    if faults:
        axes["fault"] = [f.label for f in faults]
    own: dict[str, list[Any]] = {}  # the scenarios' own [sweep] axes
    axes |= {p: list(v) for p, _, v in params}
    if seeds is not None:
        axes["seed"] = list(seeds)
    n = math.prod(len(v) for k, v in axes.items() if k != "scenario") * len(files)
    if n > MAX_VARIANTS:
        raise InputError(file, "matrix", f"{n} variants or more: at most {MAX_VARIANTS}")
    out: list[Variant] = []
    for scen in files:
        sfile, sdata = _read(scen)
        if "matrix" in sdata:
            errs.add(InputError(file, "matrix.scenarios", f"{sfile} is a sweep file itself"))
            continue
        bases = list(expand(sdata, sfile)) if "sweep" in sdata else [({}, sdata)]
        for values, _ in bases:
            _extend_axes(own, values)
        for own_values, sdoc in bases:
            clash = [p for p, _, _ in params if p in own_values]
            for p in clash:
                where = f'matrix.parameters."{p}"'
                errs.add(InputError(file, where, f"{sfile} sweeps this field itself"))
            if clash:
                continue
            for j, fault in enumerate(faults or [None]):
                for combo in itertools.product(*(v for _, _, v in params)):
                    for seed in seeds if seeds is not None else [None]:
                        v = _variant(sdoc, sfile, file, (j, fault), params, combo, seed, errs)
                        if v is not None:
                            _name(v, own_values, axes["scenario"])
                            out.append(v)
    names = [v.scenario.name for v in out]
    for dup in sorted({n for n in names if names.count(n) > 1}):
        errs.add(InputError(file, "matrix.scenarios", f"two variants named {dup}: give the "
                            "scenarios different names"))  # fmt: skip
    heatmaps: list[Heatmap] = []
    try:  # reported with the variants' errors: check names every error of a file
        heatmaps = _heatmaps(m.get("heatmap"), file, {**own, **axes}, bool(faults))
    except InputError as exc:
        errs.add(exc)
    errs.raise_any()
    for v in out:
        v.sweep = str(name)
    layout = {"scenario": axes.pop("scenario"), **own, **axes}
    return out, SweepInfo(str(name), file, str(description), layout, heatmaps, matrix=True)


def _name(v: Variant, own: dict[str, Any], scenarios: list[Any]) -> None:
    """Name the variant ``scenario[fault=..,oil_temp_c=..,seed=..]``; note its scenario."""
    sc = v.scenario
    values = {**own, **sc.variant}
    label = variant_label(values)  # empty for a matrix of scenarios alone
    base, sc.name = sc.name, f"{sc.name}[{label}]" if label else sc.name
    sc.variant = {"scenario": base, **values}
    if base not in scenarios:
        scenarios.append(base)


def _variant(
    sdoc: dict[str, Any],
    sfile: str,
    file: str,
    fault: tuple[int, _Fault | None],
    params: list[tuple[str, list[str | int], list[Any]]],
    combo: tuple[Any, ...],
    seed: int | None,
    errs: _Collected,
) -> Variant | None:
    """One variant's document, validated; its errors, where the matrix caused them, blamed
    on the sweep file's field."""
    from gbtest.scenario.sweep import set_field

    doc = copy.deepcopy(sdoc)
    touched: dict[str, str] = {}  # field of the variant document -> field of the sweep file
    values: dict[str, Any] = {}
    j, f = fault
    if f is not None:
        values["fault"] = f.label
        if f.table is not None:
            faults = doc.setdefault("fault", [])
            if isinstance(faults, list):
                touched[f"fault[{len(faults)}]"] = f"matrix.fault[{j}]"
                faults.append(copy.deepcopy(f.table))
        if f.expect is not None:
            doc["expect"] = copy.deepcopy(f.expect)
            touched["expect"] = f"matrix.fault[{j}].expect"
    try:
        for (p, tokens, _), value in zip(params, combo, strict=True):
            touched[p] = f'matrix.parameters."{p}"'
            set_field(doc, tokens, value, file, touched[p])
            values[p] = value
    except InputError as exc:
        errs.add(exc)
        return None
    if seed is not None and isinstance(doc.get("scenario"), dict):
        doc["scenario"]["seed"] = seed
        touched["scenario.seed"] = "matrix.seeds"
        values["seed"] = seed
    try:
        sc = _parse(doc, sfile)
    except InputError as exc:
        for e in exc.errors if isinstance(exc, InputErrors) else [exc]:
            errs.add(_blame(e, touched, file, {p for p, _, _ in params}))
        return None
    sc.variant = values
    return Variant(sc, doc)


def _blame(e: InputError, touched: dict[str, str], file: str, params: set[str]) -> InputError:
    """An error of a variant document, on the sweep file's field where the matrix set it."""
    for prefix, where in touched.items():
        if e.field == prefix or e.field.startswith((prefix + ".", prefix + "[")):
            return InputError(file, where + e.field[len(prefix) :], e.reason)
    for p in params:  # an error of a table the parameter lies in
        if e.field and p.startswith(e.field + "."):
            return InputError(file, touched[p], e.reason)
    return e


def _scenario_files(spec: Any, file: str, folder: Path, errs: _Collected) -> list[Path]:
    if not isinstance(spec, list) or not spec or not all(isinstance(s, str) for s in spec):
        errs.add(InputError(file, "matrix.scenarios", "expected a list of scenario files"))
        return []
    out: list[Path] = []
    for i, s in enumerate(spec):
        try:
            found = collect([str(folder / s)])
        except InputError:
            errs.add(InputError(file, f"matrix.scenarios[{i}]", f"no scenario file {s!r} "
                                "(paths are relative to the sweep file)"))  # fmt: skip
            continue
        out += [f for f in found if f not in out]
    return out


def _seeds(m: dict[str, Any], file: str, errs: _Collected) -> list[int] | None:
    if "seeds" not in m:
        return None
    try:
        seeds = values_of(m["seeds"], file, "matrix.seeds")
    except InputError as exc:
        errs.add(exc)
        return None
    if not all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in seeds):
        errs.add(InputError(file, "matrix.seeds", "expected integers >= 0"))
        return None
    return [int(s) for s in seeds]


def _parameters(
    spec: Any, file: str, errs: _Collected
) -> list[tuple[str, list[str | int], list[Any]]]:
    if not isinstance(spec, dict):
        errs.add(InputError(file, "matrix.parameters", "expected a table of field path = values"))
        return []
    out = []
    for p, values in spec.items():
        where = f'matrix.parameters."{p}"'
        try:
            if p.startswith(_RESERVED):
                raise InputError(file, where, "the matrix has its own axes for this field: "
                                 "scenarios, fault, seeds")  # fmt: skip
            out.append((p, field_path(p, file, where), values_of(values, file, where)))
        except InputError as exc:
            errs.add(exc)
    return out


def _faults(spec: Any, file: str, errs: _Collected) -> list[_Fault]:
    if spec is None:
        return []
    if not isinstance(spec, list) or not spec:
        errs.add(InputError(file, "matrix.fault", "expected [[matrix.fault]] entries"))
        return []
    out: list[_Fault] = []
    for j, entry in enumerate(spec):
        where = f"matrix.fault[{j}]"
        if not isinstance(entry, dict):
            errs.add(InputError(file, where, "expected a table like a scenario's [[fault]]"))
            continue
        table = {k: v for k, v in entry.items() if k not in ("label", "expect")}
        kind = table.get("fault")
        if not isinstance(kind, str):
            errs.add(InputError(file, f"{where}.fault", 'expected a catalogue fault or "none"'))
            continue
        default = "none" if kind == "none" else f"{kind.split('.')[-1]}:{table.get('target')}"
        label = entry.get("label", default)
        expect = entry.get("expect")
        if not isinstance(label, str) or not label or any(c in label for c in ",[]="):
            errs.add(InputError(file, f"{where}.label", "expected a name without , [ ] ="))
        elif any(f.label == label for f in out):
            errs.add(InputError(file, f"{where}.label", f"{label!r} twice: give each a label"))
        elif any(f.table == (None if kind == "none" else table) and f.expect == expect
                 for f in out):  # fmt: skip
            # the same variants twice, with one id each: --resume could not tell them apart
            errs.add(InputError(file, where, "the same fault and expectations as an earlier entry"))
        elif expect is not None and not isinstance(expect, dict):
            errs.add(InputError(file, f"{where}.expect", "expected a table like [expect]"))
        elif kind == "none" and len(table) > 1:
            errs.add(InputError(file, where, 'fault = "none" takes only label and expect'))
        else:
            out.append(_Fault(label, None if kind == "none" else table, expect))
    return out


def _heatmaps(spec: Any, file: str, axes: dict[str, list[Any]], faults: bool) -> list[Heatmap]:
    if spec is None:
        rows = "fault" if faults else next((a for a in axes if a != "scenario"), "scenario")
        return [Heatmap("verdict", rows)]
    if not isinstance(spec, list):
        raise InputError(file, "matrix.heatmap", "expected [[matrix.heatmap]] entries")
    errs = _Collected()
    out = []
    for i, h in enumerate(spec):
        where = f"matrix.heatmap[{i}]"
        if not isinstance(h, dict):
            errs.add(InputError(file, where, "expected a table: value, rows"))
            continue
        value, along = h.get("value", "verdict"), h.get("rows")
        ok = True
        checks: list[tuple[Callable[..., None], tuple[Any, ...]]] = [
            (_only, (h, {"value", "rows"}, file, f"{where}.")),
            (check_value, (value, file, f"{where}.value")),
            (_axis, (along, axes, file, f"{where}.rows")),
        ]
        for check, args in checks:
            try:
                check(*args)
            except InputError as exc:
                errs.add(exc)
                ok = False
        if ok:
            out.append(Heatmap(str(value), str(along)))
    errs.raise_any()
    return out


def _axis(along: Any, axes: dict[str, list[Any]], file: str, where: str) -> None:
    if along not in axes:
        raise InputError(file, where, f"expected an axis: {', '.join(axes)}")


def check_value(value: Any, file: str, where: str) -> None:
    """A heat map's value: verdict, emergency, wall_s, or a shift KPI FROM-TO.kpi[.element]."""
    from gbtest.scoring.kpis import DEFINITIONS

    expected = "verdict, emergency, wall_s or a shift KPI like 1-2.oncoming_peak_bar.E"
    if not isinstance(value, str):
        raise InputError(file, where, f"expected {expected}")
    if value in SCALARS:
        return
    m = _KPI.fullmatch(value)
    if m is None or m.group(3) not in DEFINITIONS:
        raise InputError(file, where, f"expected {expected}")
    kpi, element = m.group(3), m.group(4)
    if kpi in PER_ELEMENT and element is None:
        raise InputError(file, where, f"{kpi} is per element: name one, e.g. {value}.E")
    if kpi not in PER_ELEMENT and element is not None:
        raise InputError(file, where, f"{kpi} is one number per shift: no .{element}")
