"""Limits per shift type: each shift's KPIs against its type's limits in the scoring file,
one failure per KPI beyond them; the file's limits are checked as it is read."""

from __future__ import annotations

import dataclasses

import pytest

from gbtest.errors import InputError
from gbtest.scoring.kpis import ShiftKpis
from gbtest.scoring.shift_limits import LIMITED, check_shift_limits, parse_limits, shift_limits


def _kpis(kind: str, **values: float | None) -> ShiftKpis:
    base = ShiftKpis("1", "2", 4.2, 0.7, 0.2, 0.3, 6.0, 1.0, 0.5, 0.2, 0.0, 0.1, 0.1, 0.0, 2.0,
                     kind=kind)  # fmt: skip
    return dataclasses.replace(base, **values)


def test_the_reference_limits_hold_a_comfortable_shift_and_fail_a_harsh_one() -> None:
    limits = shift_limits()
    assert {"up_part", "up_full", "up_off", "down"} <= limits.keys()
    assert check_shift_limits([_kpis("up_part")]) == []
    harsh = _kpis("up_part", peak_jerk=39.7, slip_s=0.005)
    got = check_shift_limits([harsh])
    assert got == [
        "shift 1->2 at 4.20 s (up_part): peak_jerk = 39.7 m/s³ exceeds 10 m/s³ "
        "(shift_limits.up_part of reference/scoring.toml)",
        "shift 1->2 at 4.20 s (up_part): slip_s = 0.005 s is below 0.2 s "
        "(shift_limits.up_part of reference/scoring.toml)",
    ]
    # the same jerk passes a full-load shift's limit, and a KPI not measured is not judged
    assert check_shift_limits([_kpis("up_full", peak_jerk=14.0, slip_s=None)]) == []
    assert check_shift_limits([_kpis("garage", peak_jerk=99.0)]) == []  # no limits


def test_a_limit_names_a_kpi_and_a_number_or_a_range() -> None:
    got = parse_limits({"up": {"peak_jerk": 10, "slip_s": [0.2, 0.5]}}, "s.toml")
    assert [(x.kpi, x.lo, x.hi) for x in got["up"]] == [("peak_jerk", None, 10.0),
                                                       ("slip_s", 0.2, 0.5)]  # fmt: skip
    assert "peak_jerk" in LIMITED and "t_command" not in LIMITED and "kind" not in LIMITED
    with pytest.raises(InputError, match=r"s\.toml.*shift_limits\.up\.jerk.*expected one of"):
        parse_limits({"up": {"jerk": 10}}, "s.toml")
    for bad in ("high", [0.5, 0.2], [1, 2, 3], True):
        with pytest.raises(InputError, match=r"shift_limits\.up\.slip_s.*\[min, max\]"):
            parse_limits({"up": {"slip_s": bad}}, "s.toml")
