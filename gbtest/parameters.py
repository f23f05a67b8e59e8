"""Plant parameters set from a scenario or a sweep: any field of the network (with the files
it includes: gearbox and powertrain) or of the hydraulic circuit, named by its path.

    [parameters]
    "circuit.cylinder.E.stroke" = 2.4e-3     # [[cylinder]] named E, field stroke (m)
    "circuit.eds.EDS5.tau" = 0.012           # [[eds]] EDS5, its set-point lag (s)
    "circuit.oil.bulk_modulus" = 1.2e9       # a single table: [oil], field bulk_modulus
    "network.brake.E.fn_max" = 15000.0       # [[brake]] E of the gearbox the circuit drives
    "network.vehicle.*.mass" = 2300.0        # every [[vehicle]] (what [vehicle] sets)

A value is written in the unit of the file it replaces (SI) and is checked by the field's
own rule, so that a wrong one is refused as the file would refuse it, but named where the
scenario sets it. The loaders apply them to a file's tables before they check it
(``mechanics.loader``, ``hydraulics.circuit``); this module holds what they share: the
paths, and how a set of overrides meets a file's tables.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass

from gbtest.errors import InputError
from gbtest.schema import Errors, Field, did_you_mean

FILES = ("network", "circuit")
EVERY = "*"  # the name that stands for every element of a type
TABLE = "parameters"  # the scenario table that sets them


@dataclass(frozen=True)
class Override:
    """One field of one element (or of a single table: ``name`` None) replaced."""

    file: str  # "network" or "circuit"
    kind: str  # the element or component type ("brake", "cylinder"), or a table ("oil")
    name: str | None  # the element's name, EVERY for all of its type, None for a table
    field: str
    value: object
    source: str = ""  # the scenario file that set it (for messages)

    @property
    def path(self) -> str:
        parts = [self.file, self.kind, *([self.name] if self.name is not None else []), self.field]
        return ".".join(parts)

    @property
    def where(self) -> str:
        """The scenario field that set it, as an error names it."""
        return f'{TABLE}."{self.path}"'

    def fail(self, reason: str) -> InputError:
        return InputError(self.source, self.where, reason)


@dataclass(frozen=True)
class Parameters:
    """The overrides a run makes, in the order given (a later one wins on the same field)."""

    items: tuple[Override, ...] = ()

    def __bool__(self) -> bool:
        return bool(self.items)

    def of(self, file: str) -> tuple[Override, ...]:
        return tuple(o for o in self.items if o.file == file)

    def key(self, file: str) -> str:
        """What a loaded file depends on of them (a cache key): the paths and the values."""
        return json.dumps([[o.path, o.value] for o in self.of(file)], default=repr)

    def __add__(self, other: Parameters) -> Parameters:
        return Parameters(self.items + other.items)

    def as_dict(self) -> dict[str, object]:
        return {o.path: o.value for o in self.items}


def vehicle(fields: Mapping[str, float] | None, source: str = "") -> Parameters:
    """A scenario's [vehicle] table: the same fields of every vehicle of the network."""
    given = (fields or {}).items()
    return Parameters(tuple(Override("network", "vehicle", EVERY, k, v, source) for k, v in given))


def parse(table: object, source: str) -> Parameters:
    """A scenario's [parameters] table (dotted keys, quoted or as nested tables); the shape
    of each path is checked here, what it names when a loader meets the file."""
    if not isinstance(table, dict):
        raise InputError(source, TABLE, 'expected a table of "file.type.name.field" = value')
    errs = Errors(source)
    out: list[Override] = []
    for path, value in _flat(table):
        parts = path.split(".")
        with errs.section():
            if parts[0] not in FILES:
                raise InputError(
                    source,
                    f'{TABLE}."{path}"',
                    f"{did_you_mean(parts[0], FILES)}expected a path that starts with "
                    "network. or circuit.",
                )
            if len(parts) not in (3, 4) or not all(parts):
                raise InputError(
                    source,
                    f'{TABLE}."{path}"',
                    "expected file.type.name.field (circuit.cylinder.E.stroke) or "
                    "file.table.field (circuit.oil.bulk_modulus)",
                )
            name = parts[2] if len(parts) == 4 else None
            out.append(Override(parts[0], parts[1], name, parts[-1], value, source))
    errs.raise_any()
    return Parameters(tuple(out))


def _flat(table: Mapping[str, object], prefix: str = "") -> Iterable[tuple[str, object]]:
    for k, v in table.items():
        path = f"{prefix}{k}"
        if isinstance(v, dict):
            yield from _flat(v, f"{path}.")
        else:
            yield path, v


# -- where a loader meets them --------------------------------------------------------------
Item = tuple[str, str | None, dict[str, object]]  # (type, name or None for a table, fields)


def written(
    o: Override, items: Sequence[Item], fields_of: Callable[[str], Mapping[str, Field] | None]
) -> object:
    """The value a file gives the field an override names (its default where the file
    leaves it out): what the override replaces. The override must be valid for the file."""
    for kind, name, spec in items:
        if kind == o.kind and (o.name in (None, EVERY) or name == o.name):
            if o.field in spec:
                return spec[o.field]
            fields = fields_of(kind)
            known = fields.get(o.field) if fields is not None else None
            return known.default if known is not None else None
    return None


def apply(
    overrides: Iterable[Override],
    items: Sequence[Item],
    fields_of: Callable[[str], Mapping[str, Field] | None],
    what: str,
) -> list[Item]:
    """``items`` (each table of a file) with every override's field replaced; an override
    that names no type, element or field of them, or a value its field refuses, is an input
    error of the scenario that set it. ``fields_of``: a type's fields (None: no such type);
    ``what``: the file in words, for messages."""
    out = [(kind, name, dict(spec)) for kind, name, spec in items]
    for o in overrides:
        kinds = sorted({k for k, _, _ in out})
        fields = fields_of(o.kind) if o.kind in kinds else None
        if fields is None:
            raise o.fail(
                f"{what} has no {o.kind!r}; {did_you_mean(o.kind, kinds)}expected one of "
                f"{', '.join(kinds)}"
            )
        tables = [n for k, n, _ in out if k == o.kind]
        if o.name is None and tables != [None]:
            raise o.fail(f"a {o.kind} is named: expected {o.file}.{o.kind}.NAME.{o.field}")
        if o.name is not None and o.name != EVERY:
            if tables == [None]:
                raise o.fail(f"[{o.kind}] is one table: expected {o.file}.{o.kind}.{o.field}")
            if o.name not in tables:
                elsewhere = [k for k, n, _ in out if n == o.name]
                hint = (
                    f"did you mean {o.file}.{elsewhere[0]}.{o.name}.{o.field}? "
                    if elsewhere
                    else did_you_mean(o.name, [n for n in tables if n])
                )
                names = ", ".join(sorted(n for n in tables if n))
                raise o.fail(f"{what} has no {o.kind} {o.name!r}; {hint}expected one of {names}")
        if o.field not in fields or o.field == "name":
            settable = sorted(set(fields) - {"name"})
            raise o.fail(
                f"a {o.kind} has no field {o.field!r}; {did_you_mean(o.field, settable)}"
                f"expected one of {', '.join(settable)}"
            )
        errs = Errors(o.source)
        if fields[o.field].spec.read(o.value, o.where, errs) is None:
            raise errs.items[0]
        for kind, name, spec in out:
            if kind == o.kind and (o.name in (None, EVERY) or name == o.name):
                spec[o.field] = o.value
    return out
