"""Field schemas for the TOML data files (networks, circuits): one-line errors on bad input."""

from __future__ import annotations

import itertools
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from gbtest.errors import InputError
from gbtest.paths import shown
from gbtest.signals import parse_signal


@dataclass
class Field:
    kind: str  # name shaft shaft_or_housing str number positive nonneg signal table rows bool names
    required: bool = True
    default: Any = None
    doc: str = ""


def fail(file: str, where: str, reason: str) -> InputError:
    return InputError(file, where, reason)


def label_of(type_name: str, spec: Mapping[str, Any], i: int) -> str:
    name = spec.get("name")
    return f"{type_name} {name!r}" if isinstance(name, str) else f"{type_name}[{i}]"


def check_fields(
    file: str, label: str, spec: Mapping[str, Any], fields: dict[str, Field]
) -> dict[str, Any]:
    """Validate a table against its field schema; fill defaults; parse signals."""
    out: dict[str, Any] = {}
    for key in spec:
        if key not in fields:
            raise fail(file, f"{label}.{key}", f"unknown field; expected {', '.join(fields)}")
    for key, fd in fields.items():
        if key not in spec:
            if fd.required:
                raise fail(file, label, f"missing field {key!r} ({fd.doc or fd.kind})")
            out[key] = parse_signal(fd.default, file, key) if fd.kind == "signal" else fd.default
            continue
        val = spec[key]
        where = f"{label}.{key}"
        if fd.kind in ("name", "shaft", "shaft_or_housing", "str"):
            if not isinstance(val, str) or not val:
                raise fail(file, where, "expected a name (string)")
        elif fd.kind == "bool":
            if not isinstance(val, bool):
                raise fail(file, where, "expected true or false")
        elif fd.kind in ("number", "positive", "nonneg"):
            if isinstance(val, bool) or not isinstance(val, int | float):
                raise fail(file, where, f"expected a number ({fd.doc or 'SI units'})")
            val = float(val)
            if fd.kind == "positive" and not val > 0.0:
                raise fail(file, where, f"expected a value > 0, got {val:g}")
            if fd.kind == "nonneg" and val < 0.0:
                raise fail(file, where, f"expected a value >= 0, got {val:g}")
        elif fd.kind == "table":
            ok = (
                isinstance(val, list)
                and len(val) >= 1
                and all(
                    isinstance(p, list)
                    and len(p) == 2
                    and all(isinstance(x, int | float) and not isinstance(x, bool) for x in p)
                    for p in val
                )
            )
            if not ok:
                raise fail(file, where, "expected a table [[x, y], ...] of numbers")
            val = [[float(p[0]), float(p[1])] for p in val]
            xs = [p[0] for p in val]
            if any(b <= a for a, b in itertools.pairwise(xs)):
                raise fail(file, where, "the first column must increase")
        elif fd.kind == "rows":
            ok = (
                isinstance(val, list)
                and len(val) >= 1
                and all(
                    isinstance(p, list)
                    and all(isinstance(x, int | float) and not isinstance(x, bool) for x in p)
                    for p in val
                )
            )
            if not ok:
                raise fail(file, where, f"expected rows of numbers {fd.doc}")
            val = [[float(x) for x in p] for p in val]
        elif fd.kind == "names":
            if not isinstance(val, list) or not all(isinstance(x, str) for x in val):
                raise fail(file, where, "expected a list of names")
        elif fd.kind == "signal":
            val = parse_signal(val, file, where)
        out[key] = val
    return out


def read_toml(path: Path, origin: str | None) -> dict[str, Any]:
    if path.is_dir():
        raise fail(str(shown(path)), "", "is a folder, expected a data file")
    try:
        with path.open("rb") as f:
            return tomllib.load(f)
    except FileNotFoundError:
        where = "include" if origin else ""
        raise fail(origin or str(path), where, f"no such file {shown(path)}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise fail(str(shown(path)), "", f"not valid TOML (UTF-8): {exc}") from None
