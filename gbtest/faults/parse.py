"""A scenario's ``[[fault]]`` entries: a catalogue fault, its target, its parameters and its
activation window, validated against the catalogue and the plant's components."""

from __future__ import annotations

import math
from functools import cache
from pathlib import Path
from typing import Any

from gbtest.errors import InputError
from gbtest.faults.catalogue import FaultInstance, FaultSpec, catalogue
from gbtest.faults.effects import PLANT_EFFECTS

SENSORS = ("TurbineSpeed", "OutputSpeed", "OilTemperature")  # signals of GBX_SENSORS
FRAMES = ("ENG_1", "CHASSIS_1", "GBX_SENSORS", "GBX_DIAG", "HEALTH_ECM", "HEALTH_DSC")


def targets(kind: str, circuit: Any) -> list[str]:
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


def _freewheels(circuit: Any) -> list[str]:
    return list(_freewheels_of(str(circuit.mechanics)))


@cache
def _freewheels_of(mechanics: str) -> tuple[str, ...]:
    """Once per network file and process: a sweep validates hundreds of faults against it,
    and loading the network is most of a scenario's validation time."""
    from gbtest.mechanics.loader import load_network

    net = load_network(Path(mechanics))
    return tuple(e.freewheel for e in net.friction if e.one_way and e.freewheel)


def parse_faults(
    entries: Any, file: str, duration: float, circuit: Any | None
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


def _one(
    i: int, entry: Any, file: str, duration: float, circuit: Any, cat: dict[str, FaultSpec]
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
    allowed = {"fault", "target", "start", "end", *spec.params}
    for key in entry:
        if key not in allowed:
            expected = ", ".join(sorted(allowed))
            raise InputError(
                file, f"{where}.{key}", f"unknown field for {name}; expected {expected}"
            )
    if circuit is None:
        raise InputError(file, where, "faults need a plant model (causal or acausal)")
    target = entry.get("target")
    valid = targets(spec.targets, circuit)
    if not isinstance(target, str) or target not in valid:
        raise InputError(
            file, f"{where}.target", f"{name} acts on a {spec.targets}: one of {', '.join(valid)}"
        )
    start = entry.get("start", 0.0)
    end = entry.get("end", math.inf)
    for key, v in (("start", start), ("end", end)):
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise InputError(file, f"{where}.{key}", "expected a time in s")
    if not 0.0 <= start < duration:
        raise InputError(file, f"{where}.start", f"expected a time in [0, {duration:g}) s")
    if not end > start:
        raise InputError(file, f"{where}.end", f"expected a time after start ({start:g} s)")
    params: dict[str, float] = {}
    for pname, p in spec.params.items():
        v = entry.get(pname, p.default)
        if v is None:
            raise InputError(file, where, f"{name} needs {pname} ({p.unit}: {p.doc})")
        if isinstance(v, bool) or not isinstance(v, int | float) or not p.min <= v <= p.max:
            raise InputError(
                file, f"{where}.{pname}", f"expected {p.unit} in [{p.min:g}, {p.max:g}]"
            )
        params[pname] = float(v)
    return FaultInstance(spec, target, params, float(start), float(end), i)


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
