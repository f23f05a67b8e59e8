"""The virtual EGS's fill adaptation, run after run as on a car's successive shifts: an
element started 30 % under-filled reaches its nominal flare, an over-filled one is shortened,
and the learned values carry over through the calibration (docs/hydraulics.md §2.5)."""

from __future__ import annotations

import pytest
from support import REFERENCE

from gbtest.egs.calibration import load_calibration
from gbtest.hydraulics.actuation import SELECTOR_CODE
from gbtest.mechanics.initial import InitialState
from gbtest.run.closed_loop import ClosedLoop, LoopOptions
from gbtest.scoring.kpis import ShiftKpis, shift_kpis
from gbtest.signals import Constant

CIRCUIT = REFERENCE / "hydraulics" / "zf5hp24.toml"
CAL = load_calibration(REFERENCE / "egs" / "calibration.toml")
RADIUS, AXLE = 0.315, CAL.watchdog["axle_ratio"]  # m; final drive


Changes = list[dict[str, object]]


def _shift(
    frm: str, element: str, fast_s: float, learned: dict[str, float] | None = None, learn: int = 1
) -> tuple[ShiftKpis, dict[str, float], Changes]:
    """One power-on upshift out of ``frm`` at 30 % pedal from a rolling start just below its
    line: its KPIs, the element's learned offsets after it, and the changes made."""
    to = str(int(frm) + 1)
    v = 0.95 * CAL.up[f"{frm}-{to}"](0.3) / AXLE * RADIUS
    band = dict.fromkeys(CAL.adaptation.bands, 0.0) if CAL.adaptation else {}
    over = {"fill": {element: {"fast_s": fast_s}},
            "adaptation": {"learn": learn, "fast_fill_s": {element: learned or band}}}  # fmt: skip
    inputs = {"selector": Constant(SELECTOR_CODE["D"]), "pedal": Constant(0.3)}
    loop = ClosedLoop(CIRCUIT, inputs, LoopOptions(calibration=over, initial=InitialState(v, frm)))
    tr = loop.run(3.0)
    (k,) = [s for s in shift_kpis(tr, loop.plant.net) if s.frm == frm and s.to == to]
    got = loop.adaptation()
    assert got is not None
    return k, dict(got["fast_fill_s"][element]), list(got["changes"])  # type: ignore[index, call-overload]


def test_an_element_started_30_percent_under_filled_reaches_its_nominal_flare() -> None:
    nominal = CAL.fill["B"].fast_s
    k0, learned, changes = _shift("3", "B", nominal)
    assert changes == []  # the calibration's own fill: nothing to learn
    flares = []
    learned = None
    for _ in range(10):
        k, learned, _ = _shift("3", "B", 0.7 * nominal, learned)
        flares.append(k.flare_rpm)
    assert flares[0] > 2.0 * k0.flare_rpm  # under-filled: the turbine flares
    # within 10 shifts (3 here) at the nominal flare, and then it stays
    settled = next(i for i, f in enumerate(flares) if f <= k0.flare_rpm + 5.0)
    assert settled <= 9 and all(f <= k0.flare_rpm + 5.0 for f in flares[settled:])
    band = CAL.adaptation.band(80.0) if CAL.adaptation else ""
    assert learned[band] == pytest.approx(0.3 * nominal, abs=CAL.adaptation.step_s)  # type: ignore[union-attr]


def test_an_over_filled_element_is_shortened_and_its_jerk_falls() -> None:
    nominal = CAL.fill["E"].fast_s
    k_nom, _, _ = _shift("1", "E", nominal)
    k0, learned, changes = _shift("1", "E", 2.0 * nominal)
    assert k0.peak_jerk > 3.0 * k_nom.peak_jerk  # the paper's Fig. 15 in closed loop
    assert [c["why"] for c in changes] == ["early"] and min(learned.values()) < 0.0
    k1, _, _ = _shift("1", "E", 2.0 * nominal, learned)
    assert k1.peak_jerk < 0.5 * k0.peak_jerk


def test_a_run_may_keep_what_it_has_learned() -> None:
    """learn = 0: the values given are used and kept (a bench run against a fixed state)."""
    nominal = CAL.fill["B"].fast_s
    start = dict.fromkeys(CAL.adaptation.bands, 0.03) if CAL.adaptation else {}
    k, learned, changes = _shift("3", "B", 0.7 * nominal, start, learn=0)
    assert changes == [] and learned == start
    k_nom, _, _ = _shift("3", "B", nominal)
    assert k.flare_rpm == pytest.approx(k_nom.flare_rpm, abs=5.0)  # 0.07 + 0.03 s: nominal
