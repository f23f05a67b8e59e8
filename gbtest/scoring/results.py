"""The result of each check of a run: what was expected and what was measured, passed or
failed, with what report.html needs to draw it (the signal, the limit, the window, the instant
of the worst value) and the requirement the scenario file ties it to. One list per run, in
its summary entry (``checks``); the failures of a run are its failed checks' sentences."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import asdict, dataclass, field
from typing import Any

from gbtest.schema import Entry


@dataclass
class CheckResult:
    """One check. Values (``lo``, ``hi``, ``value``) are SI; ``unit`` and ``scale`` (SI per
    unit) are those of the texts, as the scenario wrote its bounds."""

    name: str  # "limit p/E", "max_jerk", "shift 1->2", "event A -> stuck", ...
    expected: str  # "at most 3 bar in [3.1, 3.2] s"
    measured: str  # "9.391 bar at 3.119 s"
    failures: list[str] = field(default_factory=list)  # its sentences; none: it passed
    requirement: str | None = None  # the scenario's ``id = "REQ-..."``
    signal: str | None = None  # the trace signal checked (or a derived one, "|jerk|")
    lo: float | None = None
    hi: float | None = None
    window: tuple[float, float] | None = None  # s: where it applies (a shift: its window)
    t: float | None = None  # s: the worst value's instant (the violation's, if it failed)
    value: float | None = None  # the worst value
    unit: str = ""
    scale: float = 1.0

    @property
    def passed(self) -> bool:
        return not self.failures

    def to_json(self) -> Entry:
        out = asdict(self)
        out["passed"] = self.passed
        out["window"] = list(self.window) if self.window is not None else None
        return out

    @classmethod
    def from_json(cls, d: Mapping[str, Any]) -> CheckResult:
        keys = cls.__dataclass_fields__
        kw = {k: v for k, v in d.items() if k in keys}
        if kw.get("window") is not None:
            kw["window"] = (float(kw["window"][0]), float(kw["window"][1]))
        return cls(**kw)


def failures_of(checks: Iterable[CheckResult]) -> list[str]:
    """The sentences of the failed checks, in order: a run's failures."""
    return [f for c in checks for f in c.failures]


def requirement_verdicts(checks: Iterable[Mapping[str, Any]]) -> dict[str, bool]:
    """{requirement id: all its checks passed}, from summary entries' ``checks``."""
    out: dict[str, bool] = {}
    for c in checks:
        req = c.get("requirement")
        if req:
            out[req] = out.get(req, True) and bool(c.get("passed"))
    return out
