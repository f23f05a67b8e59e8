"""`gbtest bench shifts`: each shift of a scenario becomes a row with its kind (by the pedal
at the command), and each kind's summary is the range of its rows."""

from __future__ import annotations

from gbtest.bench.shifts import ShiftRow, _kind, shift_table, summarise


def test_the_kind_of_a_shift_follows_its_gears_and_the_pedal() -> None:
    assert _kind("1", "2", 0.3) == "up_part"
    assert _kind("2", "3", 0.9) == "up_full"
    assert _kind("4", "3", 1.0) == "down"
    assert _kind("N", "1", 0.0) == "garage"


def test_a_kinds_summary_is_the_range_of_its_rows() -> None:
    rows = [
        ShiftRow("a", "1-2", "up_part", 0.3, 0.25, 8.0, 0.6),
        ShiftRow("a", "2-3", "up_part", 0.3, 0.31, 12.0, 0.6),
        ShiftRow("b", "3-2", "down", 0.0, None, None, 0.4),
    ]
    got = summarise(rows)
    assert got["up_part"].count == 2 and got["up_part"].inertia_s == (0.25, 0.31)
    assert got["up_part"].peak_jerk_max == 12.0 and got["up_part"].target_peak_jerk == 10.0
    assert got["down"].inertia_s is None and "up_full" not in got


def test_the_table_of_a_scenario_has_one_row_per_shift() -> None:
    rows = shift_table(("part_load_upshifts",))
    assert [r.shift for r in rows] == ["1-2", "2-3", "3-4", "4-5"]
    assert all(r.kind == "up_part" and abs(r.pedal - 0.3) < 1e-9 for r in rows)
    assert all(r.inertia_s is not None and r.peak_jerk is not None for r in rows)
