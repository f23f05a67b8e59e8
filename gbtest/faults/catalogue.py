"""The fault catalogue (``faults/*.toml``): one file per fault class, each fault with its
description, what it targets, its parameters (unit, range, default) and the controller
reaction it should provoke. The catalogue is data; ``effects.py`` says how each fault acts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path

from gbtest.errors import InputError
from gbtest.paths import faults_dir, shown
from gbtest.schema import (
    Checked,
    Choice,
    Errors,
    Field,
    Json,
    ListOf,
    Number,
    Table,
    Text,
    optional,
    read_toml,
)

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
    file: str = ""  # the catalogue file it is in, for messages

    @property
    def key(self) -> str:
        return f"{self.cls}.{self.name}"


FINITE = Number(what="a finite number")


def _param_range(p: Checked, where: str, errs: Errors) -> None:
    lo, hi, default = p["min"], p["max"], p["default"]
    if not lo <= hi:
        errs.add(where, "min must not exceed max")
    elif default is not None and not lo <= default <= hi:
        errs.add(f"{where}.default", f"expected a value in [{lo:g}, {hi:g}], got {default:g}")


PARAM = Table(
    {
        "unit": Field(Text("the unit (a string)")),
        "min": Field(FINITE),
        "max": Field(FINITE),
        "default": optional(FINITE),  # None: the scenario must give it
        "doc": optional(Text(), ""),
    },
    what="a table with unit, min, max, doc",
    check=_param_range,
)
FAULT = Table(
    {
        "name": Field(Text(empty=False)),
        "description": Field(Text(empty=False)),
        "targets": Field(Choice(TARGET_KINDS)),
        "reaction": Field(Text(empty=False)),
        "params": optional(Table(rest=PARAM, what="a table of parameters"), {}),
    }
)
CLASS_FILE = Table(
    {
        "class": Field(
            Table(
                {
                    "name": Field(Text(empty=False)),
                    "description": optional(Text(), ""),
                    "acts": Field(Choice(ACTS)),
                },
                what="the [class] table with its name",
            )
        ),
        "fault": Field(ListOf(FAULT, "[[fault]] entries", min_len=1, each=True)),
    },
    unknown="unknown table",
)


def load_class(path: Path) -> list[FaultSpec]:
    """The faults of one catalogue file (all of its errors together)."""
    file = str(shown(path))
    errs = Errors(file)
    data = CLASS_FILE.read(read_toml(path, None), "", errs)
    errs.raise_any()
    assert data is not None
    cls = data["class"]
    return [
        FaultSpec(cls["name"], f["name"], f["description"], f["targets"], cls["acts"],
                  f["reaction"], {k: FaultParam(k, **v) for k, v in f["params"].items()}, file)
        for f in data["fault"]
    ]  # fmt: skip


@cache
def _catalogue_at(folder: str) -> dict[str, FaultSpec]:
    """Every fault of the folder's files; one named twice (in one file or in two whose
    classes share a name) is an error, not the later one winning."""
    specs: dict[str, FaultSpec] = {}
    errs = Errors(folder)
    for path in sorted(Path(folder).glob("*.toml")):
        for spec in load_class(path):
            first = specs.get(spec.key)
            if first is not None:
                errs.extend(InputError(spec.file, f"fault {spec.name!r}", f"{spec.key} is "
                                       f"catalogued twice (first in {first.file})"))  # fmt: skip
                continue
            specs[spec.key] = spec
    errs.raise_any()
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

    def as_dict(self) -> Json:
        """For reports: the fault, its target, its window (end None: to the end), parameters."""
        end = self.end if math.isfinite(self.end) else None
        return {"fault": self.spec.key, "target": self.target, "start": self.start, "end": end,
                **self.params}  # fmt: skip

    @property
    def label(self) -> str:
        return f"{self.spec.key} on {self.target}"
