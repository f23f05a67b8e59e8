"""Structured check results: each expectation checked gives what was expected and measured,
passed ones too, with the signal, limit, window and instant report.html draws, and the
requirement id; a run's failures are its failed checks' sentences, as before."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from support import ROOT

from gbtest.mechanics.loader import load_network
from gbtest.scenario.load import load_scenario
from gbtest.scenario.model import LimitExpectation, WindowMax
from gbtest.scoring.expectations import (
    JERK,
    check_expectations,
    expectation_checks,
    jerk,
    signal_values,
)
from gbtest.scoring.kpis import ShiftKpis
from gbtest.scoring.results import CheckResult, failures_of, requirement_verdicts
from gbtest.scoring.shift_limits import check_shift_limits, shift_limit_checks


def _stall(tmp_path: object = None):  # type: ignore[no-untyped-def]
    sc = load_scenario(ROOT / "scenarios" / "stall_test.toml")
    t = np.linspace(0.0, 3.0, 3001)
    trace = {"t": t, "w/engine": np.full_like(t, 230.0), "v/vehicle": np.zeros_like(t),
             "a/vehicle": np.where(t > 1.5, 1.0, 0.0)}  # fmt: skip
    return sc, load_network(sc.network), trace


def test_a_limit_gives_a_check_with_its_worst_value_passed_or_failed() -> None:
    sc, net, trace = _stall()
    sc.expect.limits = [LimitExpectation("p/E", None, 8e5, 1.0, 2.0, "bar", 1e5, "REQ-P-1")]
    t = trace["t"]
    trace["p/E"] = np.where((t > 1.40) & (t < 1.45), 9.4e5, 5e5)
    (check,) = [c for c in expectation_checks(sc, trace, ["1"], [], net) if c.signal == "p/E"]
    assert not check.passed and check.requirement == "REQ-P-1"
    assert check.name == "limit p/E" and check.expected == "max 8 bar in [1, 2] s"
    assert (check.lo, check.hi, check.window) == (None, 8e5, (1.0, 2.0))
    assert check.value == pytest.approx(9.4e5) and 1.40 < (check.t or 0.0) < 1.45
    assert check.failures == [f"p/E = 9.4 bar at {check.t:.3f} s exceeds max 8 bar"]
    assert check.measured == f"max 9.4 bar at {check.t:.3f} s"
    trace["p/E"] = np.full_like(t, 5e5)
    (ok,) = [c for c in expectation_checks(sc, trace, ["1"], [], net) if c.signal == "p/E"]
    assert ok.passed and ok.failures == [] and ok.measured.startswith("max 5 bar at ")
    # the sentences of the failures are the run's failures, as the list of strings was
    assert check_expectations(sc, trace, ["1"], [], net) == failures_of(
        expectation_checks(sc, trace, ["1"], [], net)
    )


def test_a_jerk_check_names_the_derived_signal_the_report_plots() -> None:
    sc, net, trace = _stall()
    sc.expect.max_jerk = WindowMax(0.5, 1.0, 2.0)
    sc.expect.ids = {"max_jerk": "REQ-J"}
    (check,) = [c for c in expectation_checks(sc, trace, ["1"], [], net) if c.name == "max_jerk"]
    assert check.signal == JERK and check.hi == 0.5 and check.requirement == "REQ-J"
    assert not check.passed and check.unit == "m/s³"
    derived = signal_values(trace, JERK)
    assert derived is not None
    np.testing.assert_array_equal(derived, np.abs(jerk(trace["t"], trace["a/vehicle"])))
    assert check.value == pytest.approx(float(derived[(trace["t"] >= 1) & (trace["t"] <= 2)].max()))
    assert signal_values({"t": trace["t"]}, JERK) is None


def test_every_check_is_listed_passed_ones_too() -> None:
    sc, net, trace = _stall()
    checks = expectation_checks(sc, trace, ["1"], [], net)
    assert checks and all(c.passed for c in checks)
    assert {c.name for c in checks} >= {"limit w/engine"}


def test_shift_limit_checks_list_each_kpi_and_draw_the_jerk_limit() -> None:
    base = ShiftKpis("1", "2", 4.2, 0.7, 0.2, 0.3, 6.0, 1.0, 0.5, 0.2, 0.0, 0.1, 0.1, 0.0, 2.0,
                     kind="up_part")  # fmt: skip
    harsh = dataclasses.replace(base, peak_jerk=39.7)
    checks = shift_limit_checks([base, harsh], "REQ-SHIFT")
    assert len(checks) > 2 and all(c.requirement == "REQ-SHIFT" for c in checks)
    assert failures_of(checks) == check_shift_limits([base, harsh])
    jerks = [c for c in checks if "peak_jerk" in c.name]
    assert [c.passed for c in jerks] == [True, False] and all(c.signal == JERK for c in jerks)
    assert jerks[1].window is not None and jerks[1].window[0] == 4.2


def test_check_results_round_trip_through_json_and_give_requirement_verdicts() -> None:
    a = CheckResult("limit p/E", "max 8 bar", "9 bar", ["p/E too high"], "REQ-1", "p/E",
                    None, 8e5, (1.0, 2.0), 1.5, 9e5, "bar", 1e5)  # fmt: skip
    b = CheckResult("gear_sequence", "N 1", "N 1", [], "REQ-1")
    c = CheckResult("event", "in [0, 1] s", "0.5 s", [], "REQ-2")
    entries = [json.loads(json.dumps(x.to_json())) for x in (a, b, c)]
    assert entries[0]["passed"] is False and entries[0]["window"] == [1.0, 2.0]
    assert CheckResult.from_json(entries[0]) == a
    assert requirement_verdicts(entries) == {"REQ-1": False, "REQ-2": True}
