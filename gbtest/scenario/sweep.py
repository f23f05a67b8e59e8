"""Sweeps: a scenario's ``[sweep]`` table gives field paths with a list of values or a range;
their cross product expands into variants, each a scenario of its own in the results.

    [sweep]
    "calibration.fill.E.fast_bar" = [4.0, 6.0, 8.0]
    "fault[0].factor" = { from = 0.2, to = 1.0, step = 0.4 }
"""

from __future__ import annotations

import copy
import itertools
import math
import re
from collections.abc import Iterator
from typing import Any

from gbtest.errors import InputError, InputErrors

MAX_VARIANTS = 10_000
_TOKEN = re.compile(r"([^.\[\]]+)|\[(\d+)\]")


def values_of(spec: Any, file: str, where: str) -> list[Any]:
    """The values of one axis: a list, or { from, to, step } (both ends included)."""
    if isinstance(spec, list):
        if not spec or not all(isinstance(v, int | float | str | bool) for v in spec):
            raise InputError(file, where, "expected a non-empty list of values")
        return list(spec)
    if isinstance(spec, dict):
        extra = set(spec) - {"from", "to", "step"}
        if extra or not all(k in spec for k in ("from", "to", "step")):
            raise InputError(file, where, "expected a list or { from = a, to = b, step = s }")
        lo, hi, step = spec["from"], spec["to"], spec["step"]
        if not all(
            isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
            for v in (lo, hi, step)
        ):
            raise InputError(file, where, "from, to and step must be finite numbers")
        if not step > 0 or hi < lo:
            raise InputError(file, where, "expected step > 0 and to >= from")
        n = math.floor((hi - lo) / step + 1e-9) + 1
        if n > MAX_VARIANTS:
            raise InputError(file, where, f"{n} values: at most {MAX_VARIANTS}")
        return [round(lo + k * step, 12) for k in range(n)]
    raise InputError(file, where, "expected a list of values or { from, to, step }")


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


def set_field(
    doc: dict[str, Any], tokens: list[str | int], value: Any, file: str, where: str
) -> None:
    """Set the field at ``tokens`` of a scenario document, making missing tables."""
    node: Any = doc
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


def expand(data: dict[str, Any], file: str) -> Iterator[tuple[dict[str, Any], dict[str, Any]]]:
    """(swept values, the scenario document of that variant) for every variant."""
    sweep = data.get("sweep")
    if not isinstance(sweep, dict) or not sweep:
        raise InputError(file, "sweep", "expected a table of field path = values")
    errors: list[InputError] = []
    axes: list[tuple[str, list[str | int], list[Any]]] = []
    for path, spec in sweep.items():
        where = f"sweep.{path}"
        try:
            if path.startswith("sweep") or path == "scenario.name":
                raise InputError(file, where, "cannot sweep this field")
            axes.append((path, field_path(path, file, where), values_of(spec, file, where)))
        except InputError as exc:
            errors.append(exc)
    if errors:
        raise InputErrors(errors)
    total = math.prod(len(v) for _, _, v in axes)
    if total > MAX_VARIANTS:
        raise InputError(file, "sweep", f"{total} variants: at most {MAX_VARIANTS}")
    base = {k: v for k, v in data.items() if k != "sweep"}
    for combo in itertools.product(*(v for _, _, v in axes)):
        doc = copy.deepcopy(base)
        values: dict[str, Any] = {}
        for (path, tokens, _), value in zip(axes, combo, strict=True):
            set_field(doc, tokens, value, file, f"sweep.{path}")
            values[path] = value
        yield values, doc


def variant_label(values: dict[str, Any]) -> str:
    """What a variant's name carries in brackets: the last part of each swept path."""
    return ",".join(f"{k.split('.')[-1]}={v}" for k, v in values.items())
