"""Sweeps: axes of values crossed into variants, each a scenario document of its own.

One engine (``cross``) for both kinds of sweep: a scenario's own ``[sweep]`` table, whose axes
are field paths with a list of values or a range,

    [sweep]
    "calibration.fill.E.fast_bar" = [4.0, 6.0, 8.0]
    "fault[0].factor" = { from = 0.2, to = 1.0, step = 0.4 }
    "initial.oil_temp_c" = { from = -20.0, to = 115.0, count = 10 }

and a sweep file's ``[matrix]`` (``session/matrix.py``), whose axes are faults, field paths
and seeds. An axis says how each of its values goes into a variant's document.
"""

from __future__ import annotations

import copy
import itertools
import math
import re
from collections.abc import Callable, Iterator
from dataclasses import dataclass

from gbtest.errors import InputError
from gbtest.schema import Doc, Errors, Number

MAX_VARIANTS = 10_000
_TOKEN = re.compile(r"([^.\[\]]+)|\[(\d+)\]")
_FINITE = Number()

# puts the axis's k-th value into a document; returns the fields of the document it set, each
# with the field of the sweep that set it (for messages), and raises InputError where it cannot
Apply = Callable[[Doc, int], dict[str, str]]
# a swept value as a sweep gives it (a TOML scalar), a fault's label or a seed
Swept = int | float | str | bool


@dataclass(frozen=True)
class Axis:
    """One axis of a sweep: its name in a variant's values, the values a variant records
    (a fault's label, a seed), and how the k-th goes into a document."""

    name: str
    values: list[Swept]
    apply: Apply


@dataclass
class Draft:
    """A variant's document before it is parsed: the swept values, the fields the sweep set
    in it (document field -> sweep field), or the error that kept it from being made."""

    values: dict[str, Swept]
    doc: Doc
    touched: dict[str, str]
    error: InputError | None = None


def cross(doc: Doc, axes: list[Axis]) -> Iterator[Draft]:
    """Every combination of the axes' values (the last axis varying fastest), applied to a
    copy of ``doc``."""
    for combo in itertools.product(*(range(len(a.values)) for a in axes)):
        draft = Draft({}, copy.deepcopy(doc), {})
        for axis, k in zip(axes, combo, strict=True):
            try:
                draft.touched |= axis.apply(draft.doc, k)
            except InputError as exc:
                draft.error = exc
                break
            draft.values[axis.name] = axis.values[k]
        yield draft


def field_axis(path: str, spec: object, file: str, where: str) -> Axis:
    """An axis that sets the field at ``path`` (``fault[0].factor``) of a scenario document
    to each of the values ``spec`` gives (``values_of``); ``where``: the sweep's field, where
    its errors are reported."""
    tokens = field_path(path, file, where)
    values = values_of(spec, file, where)

    def apply(doc: Doc, k: int) -> dict[str, str]:
        set_field(doc, tokens, values[k], file, where)
        return {path: where}

    return Axis(path, values, apply)


def values_of(spec: object, file: str, where: str) -> list[Swept]:
    """The values of one axis: a list, { from, to, step } (both ends included), or
    { from, to, count } (count values evenly spaced, both ends included: a grid's axis
    without the rounding of a step that does not divide the span)."""
    if isinstance(spec, list):
        if not spec or not all(isinstance(v, int | float | str | bool) for v in spec):
            raise InputError(file, where, "expected a non-empty list of values")
        return list(spec)
    if isinstance(spec, dict):
        by = "count" if "count" in spec else "step"
        extra = set(spec) - {"from", "to", by}
        if extra or not all(k in spec for k in ("from", "to", by)):
            raise InputError(file, where, "expected a list, { from = a, to = b, step = s } or "
                             "{ from = a, to = b, count = n }")  # fmt: skip
        lo, hi, size = spec["from"], spec["to"], spec[by]  # ints stay ints (seeds)
        bounds = Errors(file)
        if any(_FINITE.read(v, where, bounds) is None for v in (lo, hi, size)):
            raise InputError(file, where, f"from, to and {by} must be finite numbers")
        if by == "count":
            return _spaced(lo, hi, size, file, where)
        if not size > 0 or hi < lo:
            raise InputError(file, where, "expected step > 0 and to >= from")
        n = math.floor((hi - lo) / size + 1e-9) + 1
        if n > MAX_VARIANTS:
            raise InputError(file, where, f"{n} values: at most {MAX_VARIANTS}")
        return [round(lo + k * size, 12) for k in range(n)]
    raise InputError(file, where, "expected a list of values, { from, to, step } or "
                     "{ from, to, count }")  # fmt: skip


def _spaced(lo: float, hi: float, count: object, file: str, where: str) -> list[Swept]:
    """``count`` values from ``lo`` to ``hi``, evenly spaced; integers where both ends are
    integers and the spacing is whole (seeds), else floats rounded as a step's are."""
    if not isinstance(count, int) or isinstance(count, bool) or count < 2:
        raise InputError(file, where, f"expected count = an integer >= 2, got {count!r}")
    if count > MAX_VARIANTS:
        raise InputError(file, where, f"{count} values: at most {MAX_VARIANTS}")
    if hi <= lo:
        raise InputError(file, where, "expected to > from")
    values = [round(lo + (hi - lo) * k / (count - 1), 12) for k in range(count)]
    if all(isinstance(v, int) for v in (lo, hi)) and all(v == int(v) for v in values):
        return [int(v) for v in values]
    return [float(v) for v in values]


def field_path(path: str, file: str, where: str) -> list[str | int]:
    """``fault[0].factor`` -> ["fault", 0, "factor"]."""
    out: list[str | int] = []
    pos = 0
    for m in _TOKEN.finditer(path):
        if m.start() != pos and path[pos : m.start()] != ".":
            raise InputError(file, where, "expected a field path like fault[0].factor")
        out.append(m.group(1) if m.group(1) is not None else int(m.group(2)))
        pos = m.end()
    if pos != len(path) or not out or not isinstance(out[0], str):
        raise InputError(file, where, "expected a field path like fault[0].factor")
    return out


def set_field(doc: Doc, tokens: list[str | int], value: object, file: str, where: str) -> None:
    """Set the field at ``tokens`` of a scenario document, making missing tables."""
    node: object = doc
    for i, tok in enumerate(tokens[:-1]):
        nxt = tokens[i + 1]
        if isinstance(tok, int):
            if not isinstance(node, list) or tok >= len(node):
                raise InputError(file, where, f"no entry [{tok}] in the scenario")
            node = node[tok]
        else:
            if not isinstance(node, dict):
                raise InputError(file, where, f"{tok!r} is not inside a table")
            if tok not in node:
                if isinstance(nxt, int):
                    raise InputError(file, where, f"no list {tok!r} in the scenario")
                node[tok] = {}
            node = node[tok]
    last = tokens[-1]
    if isinstance(last, int):
        if not isinstance(node, list) or last >= len(node):
            raise InputError(file, where, f"no entry [{last}] in the scenario")
        node[last] = value
    elif isinstance(node, dict):
        node[last] = value
    else:
        raise InputError(file, where, f"{last!r} is not inside a table")


def sweep_axes(data: Doc, file: str) -> list[Axis]:
    """The axes of a scenario's own [sweep], all of its errors together."""
    sweep = data.get("sweep")
    if not isinstance(sweep, dict) or not sweep:
        raise InputError(file, "sweep", "expected a table of field path = values")
    errs = Errors(file)
    axes: list[Axis] = []
    for path, spec in sweep.items():
        where = f"sweep.{path}"
        with errs.section():
            if path.startswith("sweep") or path == "scenario.name":
                raise InputError(file, where, "cannot sweep this field")
            axes.append(field_axis(path, spec, file, where))
    errs.raise_any()
    total = math.prod(len(a.values) for a in axes)
    if total > MAX_VARIANTS:
        raise InputError(file, "sweep", f"{total} variants: at most {MAX_VARIANTS}")
    return axes


def expand(data: Doc, file: str) -> Iterator[tuple[dict[str, Swept], Doc]]:
    """(swept values, the scenario document of that variant) for every variant of a
    scenario's own [sweep]. Its errors name the variant's fields, as the scenario gives them."""
    axes = sweep_axes(data, file)
    base = {k: v for k, v in data.items() if k != "sweep"}
    for draft in cross(base, axes):
        if draft.error is not None:
            raise draft.error
        yield draft.values, draft.doc


def variant_label(values: dict[str, Swept]) -> str:
    """What a variant's name carries in brackets: the last part of each swept path."""
    return ",".join(f"{k.split('.')[-1]}={v}" for k, v in values.items())
