"""Resume planning: which selected variants run again, which earlier results stand, and the
explicit position of every summary entry."""

from __future__ import annotations

from typing import Any

import pytest
from support import ROOT

from gbtest.session.resume import Kept, Slot, plan
from gbtest.session.selection import Pick, load_files

NAMES = ("stall_test", "launch_1_2_by_hand", "paper_n12")


@pytest.fixture(scope="module")
def picks() -> list[Pick]:
    loaded = load_files([ROOT / "scenarios" / f"{n}.toml" for n in NAMES])
    return [Pick(v, f"id-{v.scenario.name}") for v in loaded.variants]


def _entry(name: str, verdict: str, rid: str | None = None) -> dict[str, Any]:
    return {"id": rid or f"id-{name}", "name": name, "verdict": verdict}


def test_without_earlier_results_everything_runs_in_the_files_order(picks: list[Pick]) -> None:
    p = plan(picks, [], first=2)  # two files that did not load come first
    assert p.todo == [Slot(2, picks[0]), Slot(3, picks[1]), Slot(4, picks[2])]
    assert p.kept == [] and p.left == [] and p.entries() == []


def test_final_verdicts_stand_and_errors_run_again(picks: list[Pick]) -> None:
    earlier = [_entry("stall_test", "fail"), _entry("launch_1_2_by_hand", "error"),
               _entry("paper_n12", "xfail")]  # fmt: skip
    p = plan(picks, earlier)
    assert p.todo == [Slot(1, picks[1])]
    assert p.kept == [Kept(0, picks[0], earlier[0]), Kept(2, picks[2], earlier[2])]
    assert p.entries() == [(0, earlier[0]), (2, earlier[2])]


def test_what_the_run_does_not_select_stays_after_its_own_entries(picks: list[Pick]) -> None:
    other = _entry("not_in_this_run", "pass")
    replaced = _entry("paper_n12", "pass", rid="id-paper_n12-acausal")  # another model
    earlier = [other, _entry("stall_test", "pass"), replaced]
    p = plan(picks, earlier, first=1)
    assert [s.position for s in p.todo] == [2, 3]
    assert p.kept == [Kept(1, picks[0], earlier[1])]
    # paper_n12 runs again under this run's settings: its entry of other settings goes
    assert p.left == [(4, other)]
    assert p.entries() == [(1, earlier[1]), (4, other)]


def test_positions_order_the_summary_whatever_the_resumed_entries(picks: list[Pick]) -> None:
    earlier = [_entry(f"old_{k}", "pass") for k in range(3)] + [_entry("paper_n12", "pass")]
    p = plan(picks, earlier, first=3)
    positions = [s.position for s in p.todo] + [k.position for k in p.kept]
    positions += [pos for pos, _ in p.left]
    assert sorted(positions) == list(range(3, 3 + len(picks) + 3))  # one each, no gaps
    assert [pos for pos, _ in p.left] == [6, 7, 8]  # in their earlier order
