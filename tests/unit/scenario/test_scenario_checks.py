"""Parsing does no physics; the drivetrain checks are a pass of their own that every loading
entry point runs (check and run alike), their errors named like a parse's; one sweep engine."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from support import ROOT

import gbtest.mechanics.initial
import gbtest.scenario.checks
from gbtest.errors import InputError
from gbtest.scenario.checks import check_scenario
from gbtest.scenario.load import (
    load_document,
    load_scenario,
    load_scenarios,
    parse_scenario,
    read_scenario_file,
)
from gbtest.scenario.sweep import Axis, cross, field_axis
from gbtest.session.matrix import load_variants

ROLLING = ROOT / "scenarios" / "rolling_cruise_kickdown.toml"
OVER_REVS = "150 km/h in gear 1 turns the engine at"


def _over_revving(tmp_path: Path) -> Path:
    text = ROLLING.read_text().replace("speed_kmh = 100.0", "speed_kmh = 150.0")
    path = tmp_path / "over.toml"
    path.write_text(text.replace('gear = "5"', 'gear = "1"'))
    return path


def test_parsing_solves_nothing(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def solve(*args: Any, **kwargs: Any) -> Any:
        raise AssertionError("a rolling start solved while parsing")

    file, doc = read_scenario_file(_over_revving(tmp_path))
    monkeypatch.setattr(gbtest.mechanics.initial, "rolling_start", solve)
    monkeypatch.setattr(gbtest.scenario.checks, "rolling_start", solve)
    sc = parse_scenario(doc, file)  # the fields are right: it parses
    assert sc.initial is not None and sc.initial.gear == "1"
    with pytest.raises(AssertionError, match="solved while parsing"):
        check_scenario(sc)  # the check pass is where the drivetrain is solved


def test_every_entry_point_runs_the_checks(tmp_path: Path) -> None:
    path = _over_revving(tmp_path)
    file, doc = read_scenario_file(path)
    sc = parse_scenario(doc, file)
    for load in (
        lambda: check_scenario(sc),
        lambda: load_document(doc, file),
        lambda: load_scenario(path),
        lambda: load_scenarios(path),
        lambda: load_variants(path),
    ):
        with pytest.raises(InputError, match=f"over.toml: initial.speed_kmh: {OVER_REVS}"):
            load()


def test_a_feasible_rolling_start_passes_the_checks() -> None:
    sc = load_scenario(ROLLING)
    assert sc.initial is not None and sc.initial.speed_mps == pytest.approx(100 / 3.6)
    check_scenario(sc)  # again: the pass has no side effects on the scenario
    assert sc == load_scenario(ROLLING)


def test_a_sweep_files_check_errors_are_blamed_on_its_field(tmp_path: Path) -> None:
    """A check error that a matrix parameter causes names the sweep file's field, as a
    parse error does."""
    (tmp_path / "fourth.toml").write_text(ROLLING.read_text().replace('gear = "5"', 'gear = "4"'))
    path = tmp_path / "m.toml"
    path.write_text("""
[matrix]
name = "fast"
scenarios = ["fourth.toml"]

[matrix.parameters]
"initial.speed_kmh" = [100.0, 300.0]
""")
    with pytest.raises(InputError) as info:
        load_variants(path)
    lines = str(info.value).splitlines()
    assert len(lines) == 1
    assert 'm.toml: matrix.parameters."initial.speed_kmh": 300 km/h in gear 4 turns' in lines[0]
    path.write_text(path.read_text().replace("300.0", "120.0"))
    assert len(load_variants(path)[0]) == 2


def test_one_engine_crosses_axes_last_fastest_and_stops_a_variant_at_its_error() -> None:
    doc = {"scenario": {"name": "s"}, "fault": [{"start": 1.0}]}
    axes = [
        field_axis("fault[0].start", [1.0, 2.0], "f.toml", "sweep.fault[0].start"),
        Axis("seed", [0, 1], lambda d, k: d["scenario"].update(seed=k) or {}),
    ]
    drafts = list(cross(doc, axes))
    assert [d.values for d in drafts] == [
        {"fault[0].start": 1.0, "seed": 0},
        {"fault[0].start": 1.0, "seed": 1},
        {"fault[0].start": 2.0, "seed": 0},
        {"fault[0].start": 2.0, "seed": 1},
    ]
    assert [(d.doc["fault"][0]["start"], d.doc["scenario"]["seed"]) for d in drafts] == [
        (1.0, 0), (1.0, 1), (2.0, 0), (2.0, 1)]  # fmt: skip
    assert drafts[0].touched == {"fault[0].start": "sweep.fault[0].start"}
    assert doc == {"scenario": {"name": "s"}, "fault": [{"start": 1.0}]}  # copies only
    bad = list(cross(doc, [field_axis("fault[3].start", [1.0], "f.toml", "sweep.x")]))
    assert bad[0].error is not None and str(bad[0].error) == (
        "f.toml: sweep.x: no entry [3] in the scenario"
    )
