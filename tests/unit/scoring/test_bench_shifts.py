"""`gbtest bench shifts`: each shift of a scenario becomes a row with its kind (by the least
pedal from the command to synchronisation), and each kind's summary is the range of its
rows."""

from __future__ import annotations

import numpy as np

from gbtest.bench.shifts import ShiftRow, launch_rows, shift_table, summarise
from gbtest.hydraulics.actuation import SELECTOR_CODE
from gbtest.scoring.kpis import shift_kind


def test_the_kind_of_a_shift_follows_its_gears_and_the_pedal() -> None:
    assert shift_kind("1", "2", 0.3) == "up_part"
    assert shift_kind("2", "3", 0.9) == "up_full"
    assert shift_kind("4", "5", 0.0) == "up_off"  # a lift-off upshift
    assert shift_kind("4", "3", 1.0) == "down"
    assert shift_kind("N", "1", 0.0) == "garage"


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


def test_the_table_of_a_scenario_has_its_launch_and_one_row_per_shift() -> None:
    rows = shift_table(("part_load_upshifts",))
    assert [r.shift for r in rows] == ["launch", "1-2", "2-3", "3-4", "4-5"]
    assert rows[0].kind == "launch" and rows[0].peak_jerk is not None
    shifts = rows[1:]
    assert all(r.kind == "up_part" and abs(r.pedal - 0.3) < 1e-9 for r in shifts)
    assert all(r.inertia_s is not None and r.peak_jerk is not None for r in shifts)


def _drive(pedal_at: float, v0: float, lever: str) -> dict[str, np.ndarray]:
    """1 kHz, 3 s: the pedal goes down at pedal_at; the acceleration a ramp of 2 m/s² per s
    from then on (jerk 2 m/s³); the car at v0 before."""
    t = np.arange(0.0, 3.0, 0.001)
    on = t >= pedal_at
    a = np.where(on, 2.0 * (t - pedal_at), 0.0)
    return {"t": t, "in/pedal": np.where(on, 0.5, 0.0), "a/vehicle": a,
            "v/vehicle": v0 + np.cumsum(a) * 0.001,
            "in/selector": np.full(len(t), float(SELECTOR_CODE[lever]))}  # fmt: skip


def test_a_launch_is_the_pedal_going_down_while_the_car_stands_in_gear() -> None:
    (row,) = launch_rows("x", _drive(1.0, 0.0, "D"), [2.0])
    assert row.kind == "launch" and abs(row.pedal - 0.5) < 1e-9
    assert row.peak_jerk is not None and 1.0 < row.peak_jerk < 3.0  # the ramp's 2 m/s³
    assert launch_rows("x", _drive(1.0, 20.0, "D"), []) == []  # rolling: a tip-in
    assert launch_rows("x", _drive(1.0, 0.0, "N"), []) == []  # a blip in neutral
