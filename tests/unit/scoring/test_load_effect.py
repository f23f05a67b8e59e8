"""The load effect found in a trace: fills located from the pistons' travel, set points from
the pilots' pressures, sags measured against them and labelled with the filling element."""

from __future__ import annotations

import numpy as np
import pytest
from support import REFERENCE

from gbtest.hydraulics.actuation import SELECTOR_CODE
from gbtest.hydraulics.circuit import load_circuit
from gbtest.scenario.model import LoadEffectExpectation
from gbtest.scoring.load_effect import (
    check_load_effects,
    feeds,
    fill_windows,
    load_effect,
    set_points,
)

BAR = 1e5
CIRCUIT = load_circuit(REFERENCE / "hydraulics" / "zf5hp24.toml")
STROKE = CIRCUIT.cylinder("E").stroke


def _trace(line_drop_bar: float, raise_set_bar: float = 0.0) -> dict[str, np.ndarray]:
    """2nd gear being engaged in D: A applied on ch1, E strokes from 1.0 to 1.2 s on ch3 (MV1
    on). The line sits 0.2 bar under its set point (the regulator's droop) and falls
    ``line_drop_bar`` further, along a half sine, while E strokes; at 1.0 s the EGS raises
    the set point by ``raise_set_bar`` and the line follows it at once."""
    t = np.arange(0.0, 2.0, 1e-3)
    n = len(t)
    tr: dict[str, np.ndarray] = {"t": t, "in/selector": np.full(n, SELECTOR_CODE["D"])}
    for mv, on in zip(CIRCUIT.routing.mvs, (1.0, 0.0, 0.0), strict=True):
        tr[f"pos/{mv}"] = np.full(n, on)
    for c in CIRCUIT.cylinders:
        tr[f"x/{c.name}"] = np.full(n, -0.01 * c.stroke)  # on its back stop
    tr["x/A"] = np.full(n, 1.01 * CIRCUIT.cylinder("A").stroke)  # applied
    stroking = (t >= 1.0) & (t <= 1.2)
    tr["x/E"] = np.where(t < 1.0, -0.01 * STROKE, np.minimum((t - 1.0) / 0.2, 1.01) * STROKE)
    for eds in ("eds1", "eds2", "eds3", "eds4", "eds5"):
        tr[f"p/{eds}"] = np.full(n, 5.0 * BAR)
    tr["p/eds1"] = np.where(t < 1.0, 1.0, 1.0 + raise_set_bar / 3.0) * BAR  # line gain 3
    line_set = 4.0 * BAR + 3.0 * tr["p/eds1"]
    dip = np.where(stroking, np.sin(np.pi * (t - 1.0) / 0.2), 0.0) * line_drop_bar * BAR
    tr["p/line"] = line_set - 0.2 * BAR - dip
    tr["p/pilot"] = np.minimum(tr["p/line"], 6.0 * BAR)
    for ch in ("ch1", "ch2", "ch3", "ch4"):
        tr[f"p/{ch}"] = tr["p/line"].copy()
    tr["p/ch3"] = np.where(stroking, 2.0 * BAR, tr["p/line"])  # E's own feed: its fill's flow
    for c in CIRCUIT.cylinders:
        tr[f"p/{c.name}"] = np.zeros(n)
    tr["p/A"] = tr["p/line"].copy()
    return tr


def test_the_line_and_the_applied_cylinder_sag_by_what_the_fill_took() -> None:
    sags = {s.signal: s for s in load_effect(CIRCUIT, _trace(1.0), min_depth=0.1 * BAR)}
    assert {"p/line", "p/A", "p/ch1"} <= set(sags)
    assert "p/ch3" not in sags  # E's own feed drops by its flow: not a load on another
    for name in ("p/line", "p/A"):
        s = sags[name]
        assert s.filling == "E" and (s.t_start, s.t_end) == pytest.approx((1.0, 1.2), abs=2e-3)
        assert s.depth == pytest.approx(1.0 * BAR, rel=1e-3)  # the droop before is not counted
        assert s.shortfall == pytest.approx(1.2 * BAR, rel=1e-3)
        assert s.t_min == pytest.approx(1.1, abs=2e-3)
    assert load_effect(CIRCUIT, _trace(0.0), min_depth=0.1 * BAR) == []  # no sag, none found


def test_a_set_point_raised_as_the_fill_begins_does_not_hide_the_sag() -> None:
    # the pressure before the fill is 1 bar below the pressure during it, but its shortfall
    # below the set point still grows by the fill's 0.5 bar
    sags = {s.signal: s for s in load_effect(CIRCUIT, _trace(0.5, 1.5), min_depth=0.1 * BAR)}
    assert sags["p/A"].depth == pytest.approx(0.5 * BAR, rel=1e-3)


def test_set_points_follow_the_regulators_and_stay_below_their_supply() -> None:
    tr = _trace(0.0)
    sets = set_points(CIRCUIT, tr)
    assert sets["line"][0] == pytest.approx(7.0 * BAR)  # p0 4 bar + 3 x 1 bar
    assert sets["pilot"][0] == pytest.approx(6.0 * BAR)  # the pilot supply's fixed 6 bar
    assert sets["ch1"][0] == pytest.approx(7.0 * BAR)  # 4 x 5 - 0.5 = 19.5 bar, the line's 7
    tr["p/eds2"][:] = 1.0 * BAR
    assert set_points(CIRCUIT, tr)["ch1"][0] == pytest.approx(3.5 * BAR)
    assert feeds(CIRCUIT, tr)["E"][0] == "ch3" and feeds(CIRCUIT, tr)["F"][0] == ""


def test_a_fill_starts_where_the_rise_begins_and_a_short_stroke_is_none() -> None:
    t = np.arange(0.0, 1.0, 1e-3)
    x = np.where(t < 0.3, -0.01, np.minimum((t - 0.3) / 0.1, 1.05)) * STROKE
    tr = {"t": t, "x/E": x}
    ((t0, t1),) = fill_windows(tr, CIRCUIT.cylinder("E"))
    assert t0 == pytest.approx(0.3, abs=1.5e-3) and t1 == pytest.approx(0.4, abs=1.5e-3)
    # up to 0.3 of the stroke and back: a twitch of the piston, not a fill
    tr["x/E"] = np.where((t > 0.3) & (t < 0.5), 0.3 * np.sin(np.pi * (t - 0.3) / 0.2), -0.01)
    tr["x/E"] = tr["x/E"] * STROKE
    assert fill_windows(tr, CIRCUIT.cylinder("E")) == []


def test_an_expected_sag_that_is_missing_or_shallow_fails_in_one_sentence() -> None:
    sags = load_effect(CIRCUIT, _trace(0.3), min_depth=0.0)
    want = LoadEffectExpectation("E", "p/A", 0.5 * BAR, 0.9, 1.1)
    (msg,) = check_load_effects([want], sags)
    assert msg == (
        "load effect: p/A expected to sag at least 0.50 bar while E fills in [0.9, 1.1] s, "
        "seen at most 0.30 bar at 1.100 s"
    )
    assert check_load_effects([LoadEffectExpectation("E", "p/A", 0.2 * BAR, 0.9, 1.1)], sags) == []
    (late,) = check_load_effects([LoadEffectExpectation("E", "p/A", 0.2 * BAR, 1.5, 2.0)], sags)
    assert late.endswith("seen no fill of it")
