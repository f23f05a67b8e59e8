"""The variants of a command's files, and which of them a run selects (``-k``,
``--variant``)."""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from gbtest.errors import GbtestError
from gbtest.run.dry import check_limit_signals
from gbtest.scenario.load import collect
from gbtest.scenario.model import Scenario
from gbtest.session.expression import Expression, parse
from gbtest.session.matrix import SweepInfo, Variant, load_variants


@dataclass
class Loaded:
    """Every variant of the files (sweeps expanded), in the files' order; the files that
    are bad, each with its error; the layout of each sweep by name."""

    variants: list[Variant] = field(default_factory=list)
    bad: list[tuple[Path, GbtestError]] = field(default_factory=list)
    sweeps: dict[str, SweepInfo] = field(default_factory=dict)

    def size(self, sweep: str | None) -> int:
        """How many variants the sweep has (0 for a plain scenario)."""
        return sum(1 for v in self.variants if sweep is not None and v.sweep == sweep)


@dataclass(frozen=True)
class Surveyed:
    """One file: its variants and its sweep's layout, or the error that makes it bad."""

    file: Path
    variants: list[Variant] = field(default_factory=list)
    sweep: SweepInfo | None = None  # None: a plain scenario (or a bad file)
    error: GbtestError | None = None


def scenario_files(paths: Sequence[str]) -> list[Path]:
    """The scenario files the paths name (files, folders, patterns). Nothing to do is an
    error (exit 2), not a pass: a CI job pointed at the wrong folder must not go green."""
    files = collect(list(paths))
    if not files:
        raise GbtestError(f"no scenario files in {' '.join(paths)}")
    return files


def survey(files: Sequence[Path], model: str | None = None) -> Iterator[Surveyed]:
    """Load each file in turn (``check`` and ``list`` show each as it loads); ``model``: the
    plant model a run will use instead of the files' (its trace's signals are checked)."""
    for f in files:
        try:
            found, info = load_variants(f)
            for v in found:
                check_limit_signals(v.scenario, model)
        except GbtestError as exc:
            yield Surveyed(f, error=exc)
            continue
        yield Surveyed(f, found, info)


def load_files(files: Sequence[Path], model: str | None = None) -> Loaded:
    """Load each file; a bad one is kept aside with its error, the others still load."""
    out = Loaded()
    for s in survey(files, model):
        if s.error is not None:
            out.bad.append((s.file, s.error))
            continue
        out.variants += s.variants
        if s.sweep is not None:
            out.sweeps[s.sweep.name] = s.sweep
    return out


@dataclass(frozen=True)
class Pick:
    """A selected variant and its run id."""

    variant: Variant
    run_id: str

    @property
    def scenario(self) -> Scenario:
        return self.variant.scenario


def matches(sc: Scenario, run_id: str, keyword: Expression | str | None) -> bool:
    """-k: each name of the expression matches text in the scenario's name or one of its
    tags, or the start of its id (a number inside an id would pick unrelated variants)."""
    if not keyword:
        return True
    expr = parse(keyword, "-k") if isinstance(keyword, str) else keyword
    return expr.matches(
        lambda w: w in sc.name or run_id.startswith(w) or any(w in t for t in sc.tags)
    )


def marked(sc: Scenario, marker: Expression | None) -> bool:
    """-m: each name of the expression is one of the scenario's tags, whole."""
    return marker is None or marker.matches(lambda w: w in sc.tags)


def select(
    variants: Sequence[Variant],
    ids: Sequence[str],
    keyword: str | None,
    wanted: Sequence[str],
    marker: str | None = None,
    names: set[str] | None = None,
) -> list[Pick]:
    """The variants -k and -m select, if any ids are wanted (--variant, lower case) whose id
    starts with one of them, and if ``names`` are given (--lf) one of those; in the files'
    order."""
    k = parse(keyword, "-k") if keyword else None
    m = parse(marker, "-m") if marker else None
    return [
        Pick(v, rid)
        for v, rid in zip(variants, ids, strict=True)
        if matches(v.scenario, rid, k) and marked(v.scenario, m)
        and (not wanted or any(map(rid.startswith, wanted)))
        and (names is None or v.scenario.name in names)
    ]  # fmt: skip
