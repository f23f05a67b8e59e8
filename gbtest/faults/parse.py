"""A scenario's ``[[fault]]`` entries: a catalogue fault, its target, its parameters and its
activation window, validated against the catalogue and the plant's components."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache
from pathlib import Path

from gbtest.errors import InputError
from gbtest.faults.catalogue import FaultInstance, FaultSpec, catalogue
from gbtest.faults.effects import PLANT_EFFECTS, has_effect
from gbtest.hydraulics.circuit import Circuit
from gbtest.mechanics.loader import load_network
from gbtest.schema import (
    Checked,
    Errors,
    Field,
    Invalid,
    Number,
    Spec,
    Table,
    Text,
    did_you_mean,
    optional,
)

SENSORS = ("TurbineSpeed", "OutputSpeed", "OilTemperature")  # signals of GBX_SENSORS
FRAMES = ("ENG_1", "CHASSIS_1", "GBX_SENSORS", "GBX_DIAG", "HEALTH_ECM", "HEALTH_DSC")


def targets(kind: str, circuit: Circuit) -> list[str]:
    """The names a fault of this target kind can act on, in this plant."""
    eds = [e.name for e in circuit.eds]
    mvs = list(circuit.routing.mvs)
    by_kind: dict[str, list[str]] = {
        "actuator": eds + mvs,
        "eds": eds,
        "mv": mvs,
        "cylinder": [c.name for c in circuit.cylinders],
        "pump": [p.name for p in circuit.pumps],
        "element": [c.element for c in circuit.cylinders],
        "freewheel": _freewheels(circuit),
        "sensor": list(SENSORS),
        "frame": list(FRAMES),
    }
    return by_kind[kind]


def _freewheels(circuit: Circuit) -> list[str]:
    return list(_freewheels_of(str(circuit.mechanics)))


@cache
def _freewheels_of(mechanics: str) -> tuple[str, ...]:
    """Once per network file and process: a sweep validates hundreds of faults against it,
    and loading the network is most of a scenario's validation time."""
    net = load_network(Path(mechanics))
    return tuple(e.freewheel for e in net.friction if e.one_way and e.freewheel)


def parse_faults(
    entries: object, file: str, duration: float, circuit: Circuit | None
) -> tuple[list[FaultInstance], list[InputError]]:
    """The faults of a scenario and the errors found in them (all of them, not just the first)."""
    if entries is None:
        return [], []
    if not isinstance(entries, list):
        return [], [InputError(file, "fault", "expected [[fault]] entries")]
    cat = catalogue()
    out: list[FaultInstance] = []
    errors: list[InputError] = []
    for i, entry in enumerate(entries):
        try:
            out.append(_one(i, entry, file, duration, circuit, cat))
        except InputError as exc:
            errors.append(exc)

    def acts_as(f: FaultInstance) -> str:
        # two catalogue faults may act through one plant fault (pump wear, low oil level)
        return PLANT_EFFECTS[f.spec.key][0] if f.spec.key in PLANT_EFFECTS else f.spec.key

    for a in out:
        for b in out:
            same = (acts_as(a), a.target) == (acts_as(b), b.target)
            if a.index < b.index and same and a.start < b.end and b.start < a.end:
                reason = f"overlaps fault[{a.index}] ({a.label}); give them disjoint windows"
                errors.append(InputError(file, f"fault[{b.index}]", reason))
    return out, errors


@dataclass(frozen=True)
class _Target(Spec[str]):
    """One of the names a fault can act on in this plant."""

    valid: tuple[str, ...]
    what: str  # "can.timeout acts on a frame: one of ENG_1, ..."

    def parse(self, value: object) -> str:
        if isinstance(value, str) and value in self.valid:
            return value
        hint = did_you_mean(value, self.valid)
        raise Invalid(self.what + (f"; {hint.rstrip()}" if hint else ""))


def _end_after_start(f: Checked, where: str, errs: Errors) -> None:
    if not f["end"] > f["start"]:
        errs.add(f"{where}.end", f"expected a time after start ({f['start']:g} s)")


def _fields(spec: FaultSpec, duration: float, circuit: Circuit) -> Table:
    """The fields of a [[fault]] entry of this catalogue fault, in a run of ``duration`` s."""
    valid = tuple(targets(spec.targets, circuit))
    what = f"{spec.key} acts on a {spec.targets}: one of {', '.join(valid)}"
    params = {
        name: Field(
            Number(p.unit, min=p.min, max=p.max, interval=True, what=f"{p.unit} in "
                   f"[{p.min:g}, {p.max:g}]"),
            required=p.default is None,
            default=p.default,
            missing=f"{spec.key} needs {name} ({p.unit}: {p.doc})",
        )
        for name, p in spec.params.items()
    }  # fmt: skip
    return Table(
        {
            "fault": Field(Text()),
            "target": Field(_Target(valid, what)),
            "start": optional(Number("a time", "s", min=0.0, below=duration), 0.0),
            "end": optional(Number("a time", "s", finite=False), math.inf),
            **params,
        },
        unknown=f"unknown field for {spec.key}",
        check=_end_after_start,
    )


def _one(
    i: int,
    entry: object,
    file: str,
    duration: float,
    circuit: Circuit | None,
    cat: dict[str, FaultSpec],
) -> FaultInstance:
    where = f"fault[{i}]"
    if not isinstance(entry, dict):
        raise InputError(file, where, "expected a table with fault, target, start")
    name = entry.get("fault")
    if not isinstance(name, str):
        raise InputError(file, f"{where}.fault", "expected a catalogue fault, e.g. 'can.timeout'")
    spec = cat.get(name)
    if spec is None:
        close = [k for k in cat if name.split(".")[-1] in k]
        hint = f" (did you mean {', '.join(close)}?)" if close else ""
        raise InputError(
            file, f"{where}.fault", f"unknown fault {name!r}{hint}; `gbtest list` shows them"
        )
    if not has_effect(spec):
        raise InputError(file, f"{where}.fault", f"{name} is in the catalogue ({spec.file}) "
                         "but gbtest has no effect for it (gbtest/faults/effects.py)")  # fmt: skip
    if circuit is None:
        raise InputError(file, where, "faults need a plant model (causal or acausal)")
    errs = Errors(file)
    f = _fields(spec, duration, circuit).read(entry, where, errs)
    errs.raise_any()
    assert f is not None
    params = {k: f[k] for k in spec.params}
    return FaultInstance(spec, f["target"], params, f["start"], f["end"], i)


def make_fault(
    key: str, target: str, start: float = 0.0, end: float = math.inf, index: int = 0,
    **params: float,
) -> FaultInstance:  # fmt: skip
    """A fault from the catalogue, as code builds one (parameters default as catalogued)."""
    spec = catalogue()[key]
    values = {name: params.get(name, p.default) for name, p in spec.params.items()}
    missing = [name for name, v in values.items() if v is None]
    if missing or set(params) - set(spec.params):
        raise ValueError(f"{key}: parameters {sorted(spec.params)} (missing {missing})")
    return FaultInstance(spec, target, {k: float(v) for k, v in values.items() if v is not None},
                         start, end, index)  # fmt: skip
