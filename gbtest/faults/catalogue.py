"""The fault catalogue (``faults/*.toml``): one file per fault class, each fault with its
description, what it targets, its parameters (unit, range, default) and the controller
reaction it should provoke. The catalogue is data; ``effects.py`` says how each fault acts.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any

from gbtest.errors import InputError
from gbtest.paths import _PACKAGE_ROOT, shown
from gbtest.schema import read_toml

ACTS = ("io", "plant", "sensor", "bus")  # where a class of faults acts
TARGET_KINDS = ("actuator", "eds", "mv", "cylinder", "pump", "element", "freewheel", "sensor",
                "frame")  # fmt: skip


@dataclass(frozen=True)
class FaultParam:
    name: str
    unit: str
    min: float
    max: float
    default: float | None  # None: the scenario must give it
    doc: str


@dataclass(frozen=True)
class FaultSpec:
    cls: str  # the class (file) it belongs to
    name: str
    description: str
    targets: str  # one of TARGET_KINDS
    acts: str  # one of ACTS
    reaction: str
    params: dict[str, FaultParam] = field(default_factory=dict)

    @property
    def key(self) -> str:
        return f"{self.cls}.{self.name}"


def faults_dir() -> Path:
    """``$GBTEST_FAULTS``, ``./faults`` in a checkout, or the one beside the package."""
    env = os.environ.get("GBTEST_FAULTS")
    for c in [Path(env)] if env else [Path.cwd() / "faults", _PACKAGE_ROOT / "faults"]:
        if c.is_dir():
            return c
    raise InputError("faults/", "", "fault catalogue not found; run from the gbtest checkout")


def _number(v: Any, file: str, where: str) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise InputError(file, where, "expected a finite number")
    return float(v)


def _param(name: str, spec: Any, file: str, where: str) -> FaultParam:
    if not isinstance(spec, dict):
        raise InputError(file, where, "expected a table with unit, min, max, doc")
    extra = set(spec) - {"unit", "min", "max", "default", "doc"}
    if extra:
        raise InputError(file, f"{where}.{sorted(extra)[0]}", "unknown field")
    unit, doc = spec.get("unit"), spec.get("doc", "")
    if not isinstance(unit, str) or not isinstance(doc, str):
        raise InputError(file, f"{where}.unit", "expected the unit (a string)")
    lo, hi = (
        _number(spec.get("min"), file, f"{where}.min"),
        _number(spec.get("max"), file, f"{where}.max"),
    )
    if not lo <= hi:
        raise InputError(file, where, "min must not exceed max")
    default = spec.get("default")
    if default is not None:
        default = _number(default, file, f"{where}.default")
        if not lo <= default <= hi:
            raise InputError(file, f"{where}.default", f"expected a value in [{lo:g}, {hi:g}]")
    return FaultParam(name, unit, lo, hi, default, doc)


def load_class(path: Path) -> list[FaultSpec]:
    """The faults of one catalogue file."""
    file = str(shown(path))
    data = read_toml(path, None)
    extra = set(data) - {"class", "fault"}
    if extra:
        raise InputError(file, sorted(extra)[0], "unknown table; expected [class] and [[fault]]")
    cls = data.get("class")
    if not isinstance(cls, dict) or not isinstance(cls.get("name"), str):
        raise InputError(file, "class", "missing the [class] table with its name")
    acts = cls.get("acts")
    if acts not in ACTS:
        raise InputError(file, "class.acts", f"expected one of {', '.join(ACTS)}")
    out: list[FaultSpec] = []
    entries = data.get("fault", [])
    if not isinstance(entries, list) or not entries:
        raise InputError(file, "fault", "expected [[fault]] entries")
    for i, f in enumerate(entries):
        where = f"fault[{i}]"
        if not isinstance(f, dict):
            raise InputError(file, where, "expected a table")
        extra = set(f) - {"name", "description", "targets", "reaction", "params"}
        if extra:
            raise InputError(file, f"{where}.{sorted(extra)[0]}", "unknown field")
        for key in ("name", "description", "reaction"):
            if not isinstance(f.get(key), str) or not f[key]:
                raise InputError(file, f"{where}.{key}", "expected a string")
        if f.get("targets") not in TARGET_KINDS:
            raise InputError(file, f"{where}.targets", f"expected one of {', '.join(TARGET_KINDS)}")
        params_raw = f.get("params", {})
        if not isinstance(params_raw, dict):
            raise InputError(file, f"{where}.params", "expected a table of parameters")
        params = {k: _param(k, v, file, f"{where}.params.{k}") for k, v in params_raw.items()}
        out.append(
            FaultSpec(cls["name"], f["name"], f["description"], f["targets"], acts,
                      f["reaction"], params)
        )  # fmt: skip
    return out


@cache
def _catalogue_at(folder: str) -> dict[str, FaultSpec]:
    specs: dict[str, FaultSpec] = {}
    for path in sorted(Path(folder).glob("*.toml")):
        for spec in load_class(path):
            specs[spec.key] = spec
    return specs


def catalogue() -> dict[str, FaultSpec]:
    """Every fault of the catalogue by ``class.name`` (e.g. ``electrical.open_circuit``)."""
    return _catalogue_at(str(faults_dir()))


@dataclass(frozen=True)
class FaultInstance:
    spec: FaultSpec
    target: str
    params: dict[str, float]
    start: float  # s
    end: float  # s (math.inf: to the end of the run)
    index: int  # position in the scenario: names the fault in messages and seeds its noise

    def active(self, t: float) -> bool:
        return self.start <= t < self.end

    def as_dict(self) -> dict[str, Any]:
        """For reports: the fault, its target, its window (end None: to the end), parameters."""
        end = self.end if math.isfinite(self.end) else None
        return {"fault": self.spec.key, "target": self.target, "start": self.start, "end": end,
                **self.params}  # fmt: skip

    @property
    def label(self) -> str:
        return f"{self.spec.key} on {self.target}"
