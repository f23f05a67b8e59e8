"""Field schemas for the TOML data files: what a table holds, said once as data.

A schema is built from a few specs: ``Text``, ``Flag``, ``Number`` (units, ranges, finite),
``Integer``, ``Choice`` (an enumeration, with "did you mean"), ``ListOf`` (item type, lengths),
``Pairs`` (an x-y table), ``SignalSpec`` and ``Table`` (named ``Field``s, nested tables,
unknown keys with "did you mean", cross-field checks). ``spec.read(value, where, errors)``
checks a value and records what is wrong in an ``Errors`` of the file, so that every error of
a file is reported together, one line each: the file, the field path, what was expected.

The network and circuit files name their fields by kind (``Field("positive")``); the scenario,
sweep, calibration and fault-catalogue files use the specs directly. ``check_fields`` is the
network loaders' entry: the first error of a table, as they report it.
"""

from __future__ import annotations

import difflib
import itertools
import math
import tomllib
from collections.abc import Callable, Collection, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from functools import cache
from pathlib import Path
from typing import Any, Generic, TypeVar

from gbtest.errors import InputError, InputErrors
from gbtest.paths import is_dir, shown
from gbtest.signals import Signal, parse_signal

T = TypeVar("T")

# A TOML document or table as read, before its schema has checked it.
Doc = dict[str, object]
# A table its schema has read: each value is what its field's spec made of it (a float, a
# str, a Signal, a list, a nested table, ...), which a type checker cannot follow by key.
Checked = dict[str, Any]
# A JSON object as gbtest writes it: a result, a provenance, a sweep's layout, figures
Json = dict[str, object]
# One that gbtest writes and reads back field by field (a summary entry, a shift's KPIs): read
# from summary.json or the journal by json.loads, checked by nothing, each reader takes a
# field as the type it was written with, so its values stay Any
Entry = dict[str, Any]


class Errors:
    """The errors found in one file, reported together (``unique``: each line once, as when
    many variants of a sweep share one mistake)."""

    def __init__(self, file: str, unique: bool = False) -> None:
        self.file = file
        self.unique = unique
        self.items: list[InputError] = []
        self.count = 0  # every error recorded, a repeated one too: what a check compares
        self._lines: set[str] = set()

    def add(self, where: str, reason: str) -> None:
        self.extend(InputError(self.file, where, reason))

    def extend(self, exc: InputError) -> None:
        for e in exc.errors if isinstance(exc, InputErrors) else [exc]:
            self.count += 1
            if not (self.unique and str(e) in self._lines):
                self.items.append(e)
                self._lines.add(str(e))

    @contextmanager
    def section(self) -> Iterator[None]:
        """Code that raises InputError: its errors join the others, and checking goes on."""
        try:
            yield
        except InputError as exc:
            self.extend(exc)

    def __len__(self) -> int:
        return len(self.items)

    def raise_any(self) -> None:
        if len(self.items) == 1:
            raise self.items[0]
        if self.items:
            raise InputErrors(list(self.items))


class Invalid(Exception):
    """A leaf spec's verdict on a value: the reason; the caller knows the file and field."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


def did_you_mean(word: object, options: Collection[str]) -> str:
    """``"did you mean X? "`` for a near miss of one of ``options``, else ``""``."""
    if not isinstance(word, str):
        return ""
    folded = [o for o in options if o.lower() == word.lower()]
    close = folded or difflib.get_close_matches(word, sorted(options), n=1)
    return f"did you mean {close[0]}? " if close else ""


def unknown_key(key: str, allowed: Collection[str], what: str = "unknown field") -> str:
    """The reason for a key a table does not have: the nearest one and all of them."""
    return f"{what}; {did_you_mean(key, allowed)}expected {', '.join(sorted(allowed))}"


def check_keys(
    table: Mapping[str, object],
    allowed: Collection[str],
    where: str,
    errs: Errors,
    what: str = "unknown field",
) -> list[str]:
    """Record every key of ``table`` not in ``allowed``; return them."""
    bad = [k for k in table if k not in allowed]
    for key in bad:
        errs.add(f"{where}.{key}" if where else key, unknown_key(key, allowed, what))
    return bad


class Spec(Generic[T]):
    """What a value must be. A leaf overrides ``parse``; a container overrides ``read``."""

    what: str  # the noun phrase after "expected": "a time in s"

    def parse(self, value: object) -> T:
        raise NotImplementedError

    def read(self, value: object, where: str, errs: Errors) -> T | None:
        """The checked value, or None with the reason recorded in ``errs``."""
        try:
            return self.parse(value)
        except Invalid as exc:
            errs.add(where, exc.reason)
            return None

    def fill(self, default: object, file: str, where: str) -> object:
        """The value of an absent optional field."""
        return default


def _number(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _finite(value: object) -> bool:
    return _number(value) and math.isfinite(value)  # type: ignore[arg-type]  # a number


@dataclass(frozen=True)
class Text(Spec[str]):
    what: str = "a string"
    empty: bool = True  # "" is a value

    def parse(self, value: object) -> str:
        if not isinstance(value, str) or not (self.empty or value):
            raise Invalid(f"expected {self.what}")
        return value


@dataclass(frozen=True)
class Flag(Spec[bool]):
    what: str = "true or false"

    def parse(self, value: object) -> bool:
        if not isinstance(value, bool):
            raise Invalid(f"expected {self.what}")
        return value


@dataclass(frozen=True)
class Number(Spec[float]):
    """A number (an integer is taken as a float), its unit and its range. A wrong type says
    ``expected {what}`` (default: the noun in the unit, "a time in s"); a value out of range
    says the range and the value, "expected -40 to 150 °C, got 353"."""

    noun: str = "a number"
    unit: str = ""
    min: float | None = None  # at least
    max: float | None = None  # at most
    above: float | None = None  # more than
    below: float | None = None  # less than
    finite: bool = True
    interval: bool = False  # two bounds as "in [lo, hi]" rather than "lo to hi"
    what: str = ""

    def __post_init__(self) -> None:
        if not self.what:
            in_unit = f" in {self.unit}" if self.unit else ""
            object.__setattr__(self, "what", f"{self.noun}{in_unit}")

    def span(self) -> str:
        """The range in words: ``-40 to 150 °C``, ``a duration > 0 s``, ``a time in [0, 14) s``."""
        unit = f" {self.unit}" if self.unit else ""
        lo = self.min if self.min is not None else self.above
        hi = self.max if self.max is not None else self.below
        if lo is not None and hi is not None:
            if self.interval or self.above is not None or self.below is not None:
                left = "[" if self.min is not None else "("
                right = "]" if self.max is not None else ")"
                return f"{self.noun} in {left}{lo:g}, {hi:g}{right}{unit}"
            return f"{lo:g} to {hi:g}{unit}"
        if lo is not None:
            return f"{self.noun} {'>=' if self.min is not None else '>'} {lo:g}{unit}"
        if hi is not None:
            return f"{self.noun} {'<=' if self.max is not None else '<'} {hi:g}{unit}"
        return f"a finite {self.noun.split(' ', 1)[-1]}{unit}"

    def within(self, v: float) -> bool:
        return (
            (self.min is None or v >= self.min)
            and (self.max is None or v <= self.max)
            and (self.above is None or v > self.above)
            and (self.below is None or v < self.below)
            and not math.isnan(v)
            and (math.isfinite(v) or not self.finite)
        )

    def parse(self, value: object) -> float:
        if not _number(value):
            raise Invalid(f"expected {self.what}")
        v = float(value)  # type: ignore[arg-type]  # _number: an int or a float
        if not self.within(v):
            raise Invalid(f"expected {self.span()}, got {v:g}")
        return v


@dataclass(frozen=True)
class Integer(Spec[int]):
    noun: str = "an integer"
    min: int | None = None
    what: str = ""

    def __post_init__(self) -> None:
        if not self.what:
            object.__setattr__(self, "what", self.noun)

    def parse(self, value: object) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise Invalid(f"expected {self.what}")
        if self.min is not None and value < self.min:
            raise Invalid(f"expected {self.noun} >= {self.min}, got {value}")
        return value


@dataclass(frozen=True)
class Choice(Spec[str]):
    """One of ``values``: "expected one of a, b" (or "expected a gear: R, N, 1" with a
    noun), and the nearest value where the given one is a near miss."""

    values: tuple[str, ...]
    noun: str = ""
    what: str = ""

    def __post_init__(self) -> None:
        if not self.what:
            listed = ", ".join(self.values)
            object.__setattr__(self, "what", f"{self.noun}: {listed}" if self.noun else
                               f"one of {listed}")  # fmt: skip

    def parse(self, value: object) -> str:
        if isinstance(value, str) and value in self.values:
            return value
        hint = did_you_mean(value, self.values)
        raise Invalid(f"expected {self.what}" + (f"; {hint.rstrip()}" if hint else ""))


@dataclass(frozen=True)
class ListOf(Spec[list[T]]):
    """A list of ``item``s, ``min_len`` to ``max_len`` long. A bad item of a list of scalars
    makes the whole list wrong (``expected {what}`` on the list); with ``each`` (lists of
    tables) a bad item is reported at ``where[i]`` and left out."""

    item: Spec[T]
    what: str = "a list"
    min_len: int = 0
    max_len: int | None = None
    each: bool = False

    def read(self, value: object, where: str, errs: Errors) -> list[T] | None:
        n = len(value) if isinstance(value, list) else -1
        if n < self.min_len or (self.max_len is not None and n > self.max_len):
            errs.add(where, f"expected {self.what}")
            return None
        assert isinstance(value, list)
        if self.each:
            out = [self.item.read(v, f"{where}[{i}]", errs) for i, v in enumerate(value)]
            return [v for v in out if v is not None]
        items = Errors(errs.file)
        checked = [self.item.read(v, f"{where}[{i}]", items) for i, v in enumerate(value)]
        if items:
            errs.add(where, f"expected {self.what}")
            return None
        return [v for v in checked if v is not None]


@dataclass(frozen=True)
class Pairs(Spec[list[list[float]]]):
    """A table ``[[x, y], ...]`` of numbers, x increasing (a characteristic curve)."""

    what: str = "a table [[x, y], ...] of finite numbers"

    def parse(self, value: object) -> list[list[float]]:
        ok = (
            isinstance(value, list)
            and len(value) >= 1
            and all(isinstance(p, list) and len(p) == 2 and all(map(_finite, p)) for p in value)
        )
        if not ok:
            raise Invalid(f"expected {self.what}")
        assert isinstance(value, list)
        pairs = [[float(p[0]), float(p[1])] for p in value]
        if any(b[0] <= a[0] for a, b in itertools.pairwise(pairs)):
            raise Invalid("the first column must increase")
        return pairs


@dataclass(frozen=True)
class SignalSpec(Spec[Signal]):
    """A time signal (a number, a signal table or a sum of them); ``signals.py`` checks it."""

    what: str = "a number or a signal table"

    def read(self, value: object, where: str, errs: Errors) -> Signal | None:
        try:
            return parse_signal(value, errs.file, where)
        except InputError as exc:
            errs.extend(exc)
            return None

    def fill(self, default: object, file: str, where: str) -> Signal:
        return parse_signal(default, file, where)


@dataclass(frozen=True)
class Field:
    """One field of a table: its spec (or, in network and circuit files, its kind: name
    shaft shaft_or_housing str number positive nonneg fraction signal table rows bool
    names), whether it must be given, its default, and what it is (``doc``: for messages)."""

    kind: str | Spec[Any]  # a spec of whatever value type
    required: bool = True
    default: object = None
    doc: str = ""
    missing: str = ""  # the reason when absent, on the table (default: the spec's, on the field)

    @property
    def spec(self) -> Spec[Any]:
        return self.kind if isinstance(self.kind, Spec) else _kind_spec(self.kind, self.doc)


def optional(spec: Spec[Any], default: object = None, doc: str = "") -> Field:
    return Field(spec, False, default, doc)


# A table's check across its fields, once each field is right: (table, where, errors).
CrossCheck = Callable[[Checked, str, Errors], None]


@dataclass(frozen=True)
class Table(Spec[Checked]):
    """A table of named fields; ``rest``: the spec of keys it does not name (a table of
    free keys, like ``[shares]``), else such keys are unknown. ``check`` runs once every
    field is right. The table read is None if anything in it is wrong, or with ``partial``
    the fields that are right (a file's top-level tables: the rest goes on being checked)."""

    fields: Mapping[str, Field] = field(default_factory=dict)
    what: str = "a table"
    rest: Spec[Any] | None = None
    unknown: str = "unknown field"  # what a key it does not know is called
    check: CrossCheck | None = None
    partial: bool = False

    def read(self, value: object, where: str, errs: Errors) -> Checked | None:
        if not isinstance(value, dict):
            errs.add(where, f"expected {self.what}")
            return None
        mark = errs.count
        path = f"{where}." if where else ""
        out: Checked = {}
        unknown = [] if self.rest is not None else check_keys(value, self.fields, where, errs,
                                                              self.unknown)  # fmt: skip
        for key, fd in self.fields.items():
            if key in value:
                got = fd.spec.read(value[key], path + key, errs)
                if got is not None:
                    out[key] = got
            elif fd.required:
                if any(did_you_mean(u, [key]) for u in unknown):
                    continue  # reported once, as the unknown key it is a misspelling of
                if fd.missing:
                    errs.add(where, fd.missing)
                else:  # absent reads as None: each spec says what it expected
                    fd.spec.read(None, path + key, errs)
            else:
                out[key] = fd.spec.fill(fd.default, errs.file, path + key)
        if self.rest is not None:
            for key in value:
                if key not in self.fields:
                    got = self.rest.read(value[key], path + key, errs)
                    if got is not None:
                        out[key] = got
        if errs.count == mark and self.check is not None:
            self.check(out, where, errs)
        return out if errs.count == mark or self.partial else None


@cache
def _kind_spec(kind: str, doc: str) -> Spec[Any]:
    """The spec of a field kind of the network and circuit files."""
    numbers = f"a number ({doc or 'SI units'})"
    kinds: dict[str, Spec[Any]] = {
        "name": Text("a name (string)", empty=False),
        "bool": Flag(),
        # finite: an infinite inertia, stiffness or ratio is no part a gearbox has
        "number": Number(what=numbers),
        "positive": Number("a value", above=0.0, what=numbers),
        "nonneg": Number("a value", min=0.0, what=numbers),
        "fraction": Number("a fraction", min=0.0, max=1.0),
        "table": Pairs(),
        "rows": ListOf(ListOf(Number()), f"rows of numbers {doc}", min_len=1),
        "names": ListOf(Text(), "a list of names"),
        "signal": SignalSpec(),
    }
    for alias in ("shaft", "shaft_or_housing", "str"):
        kinds[alias] = kinds["name"]
    return kinds[kind]


def fail(file: str, where: str, reason: str) -> InputError:
    return InputError(file, where, reason)


def label_of(type_name: str, spec: Mapping[str, object], i: int) -> str:
    name = spec.get("name")
    return f"{type_name} {name!r}" if isinstance(name, str) else f"{type_name}[{i}]"


def check_fields(
    file: str, label: str, spec: Mapping[str, object], fields: dict[str, Field]
) -> Checked:
    """A table of a network or circuit file against its fields, defaults filled, signals
    parsed; its first error raised (a missing field named on the table)."""
    errs = Errors(file)
    named = {
        key: fd if fd.missing else replace(fd, missing=f"missing field {key!r} ({_doc(fd)})")
        for key, fd in fields.items()
    }
    out = Table(named).read(dict(spec), label, errs)
    if out is None:
        raise errs.items[0]
    return out


def _doc(fd: Field) -> str:
    return fd.doc or (fd.kind if isinstance(fd.kind, str) else fd.spec.what)


def read_toml(path: Path, origin: str | None) -> Doc:
    if is_dir(path):
        raise fail(str(shown(path)), "", "is a folder, expected a data file")
    try:
        with path.open("rb") as f:
            return tomllib.load(f)
    except FileNotFoundError:
        where = "include" if origin else ""
        raise fail(origin or str(path), where, f"no such file {shown(path)}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise fail(str(shown(path)), "", f"not valid TOML (UTF-8): {exc}") from None
