"""Limits per shift type (``[shift_limits]`` of ``reference/scoring.toml``): each shift's
KPIs against the limits of its type, for a scenario with ``shift_limits = true``."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache

from gbtest.errors import InputError
from gbtest.paths import reference_file
from gbtest.scoring.expectations import JERK, settings
from gbtest.scoring.kpis import UNITS, ShiftKpis
from gbtest.scoring.results import CheckResult, failures_of

# the KPIs a limit may name: the numbers of a shift's KPIs
LIMITED = tuple(
    f.name
    for f in dataclasses.fields(ShiftKpis)
    if f.type in ("float", "float | None") and f.name not in ("t_command", "pedal")
)


@dataclass(frozen=True)
class Limit:
    kpi: str
    lo: float | None
    hi: float

    def check(self, value: float | None) -> str | None:
        """The failure of one value, or None."""
        if value is None:
            return None
        u = f" {UNITS[self.kpi]}" if self.kpi in UNITS else ""
        if value > self.hi:
            return f"{self.kpi} = {value:.3g}{u} exceeds {self.hi:g}{u}"
        if self.lo is not None and value < self.lo:
            return f"{self.kpi} = {value:.3g}{u} is below {self.lo:g}{u}"
        return None


@cache
def shift_limits() -> dict[str, tuple[Limit, ...]]:
    """The limits of each shift type, as the scoring file gives them (checked)."""
    return parse_limits(settings().get("shift_limits", {}), str(reference_file("scoring.toml")))


def parse_limits(raw: dict[str, dict[str, object]], file: str) -> dict[str, tuple[Limit, ...]]:
    """``[shift_limits]``: per type, KPI = most or [min, max]."""
    out: dict[str, tuple[Limit, ...]] = {}
    for kind, table in raw.items():
        limits = []
        for kpi, v in table.items():
            where = f"shift_limits.{kind}.{kpi}"
            if kpi not in LIMITED:
                raise InputError(
                    file, where, f"expected one of the shift KPIs {', '.join(LIMITED)}"
                )
            if isinstance(v, int | float) and not isinstance(v, bool):
                limits.append(Limit(kpi, None, float(v)))
            elif (
                isinstance(v, list)
                and len(v) == 2
                and all(isinstance(x, int | float) and not isinstance(x, bool) for x in v)
                and v[0] <= v[1]
            ):
                limits.append(Limit(kpi, float(v[0]), float(v[1])))
            else:
                raise InputError(file, where, "expected a number (the most) or [min, max]")
        out[kind] = tuple(limits)
    return out


def check_shift_limits(kpis: Sequence[ShiftKpis]) -> list[str]:
    """One failure per shift and KPI beyond its type's limit."""
    return failures_of(shift_limit_checks(kpis))


def shift_limit_checks(
    kpis: Sequence[ShiftKpis], requirement: str | None = None
) -> list[CheckResult]:
    """Each shift's KPIs against the limits of its type, passed or failed (a KPI the shift
    has none of, as the slip time of a shift without a ratio change, is left out)."""
    table = shift_limits()
    out = []
    for k in kpis:
        window = (k.t_command, k.t_command + k.shift_s)
        for lim in table.get(k.kind, ()):
            value = getattr(k, lim.kpi)
            if value is None:
                continue
            u = f" {UNITS[lim.kpi]}" if lim.kpi in UNITS else ""
            bad = lim.check(value)
            fails = [] if bad is None else [
                f"shift {k.frm}->{k.to} at {k.t_command:.2f} s ({k.kind}): {bad} "
                f"(shift_limits.{k.kind} of reference/scoring.toml)"
            ]  # fmt: skip
            expected = (f"at most {lim.hi:g}{u}" if lim.lo is None
                        else f"{lim.lo:g} to {lim.hi:g}{u}")  # fmt: skip
            check = CheckResult(
                f"shift {k.frm}->{k.to} at {k.t_command:.2f} s: {lim.kpi} ({k.kind})",
                expected, f"{value:.3g}{u}", fails, requirement, window=window,
                value=float(value), unit=UNITS.get(lim.kpi, ""),
            )  # fmt: skip
            if lim.kpi == "peak_jerk":  # the peak of the jerk trace, in the KPI's window
                check.signal, check.lo, check.hi = JERK, lim.lo, lim.hi
                check.window = (window[0], window[1] + settings()["kpi"]["window_after_s"])
            out.append(check)
    return out
