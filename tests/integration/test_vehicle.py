"""The car at the road, closed loop and in both formulations: wheel spin on a wet road held
by traction control, the top speed at the limiter, and the causal line pressure on the
acausal one where the line is steady (issue 14's figures, as `gbtest bench vehicle` prints
them)."""

from __future__ import annotations

import numpy as np
import pytest
from support import ROOT

from gbtest.bench.vehicle import line_offset, top_speed
from gbtest.run.runner import run_scenario
from gbtest.scenario.load import load_scenario
from gbtest.schema import read_toml

VEH = read_toml(ROOT / "reference" / "powertrain" / "e39_540i.toml", None)["vehicle"][0]
G = 9.80665


@pytest.fixture(scope="module")
def wet() -> dict[str, dict[str, np.ndarray]]:
    sc = load_scenario(ROOT / "scenarios" / "wet_launch.toml")
    return {m: run_scenario(sc, model=m).trace for m in ("causal", "acausal")}


def test_the_wheels_spin_on_a_wet_road_and_traction_control_holds_them(wet) -> None:  # type: ignore[no-untyped-def]
    for model, tr in wet.items():
        t, slip, a = tr["t"], tr["v/wheel_slip"], tr["a/vehicle"]
        pulling = (t > 2.7) & (t < 5.5)  # from 0.7 s after the pedal: the drive-away ramp
        held = VEH["traction_slip_mps"]
        assert np.min(slip[pulling]) > 0.5, model  # m/s: the wheels spin all the way
        assert np.median(slip[pulling]) < held, model  # ... held below the control's limit
        # what half of dry asphalt's grip gives a rear-driven car: about a quarter of g
        assert 0.2 < float(np.median(a[pulling])) / G < 0.3, model


def test_both_formulations_spin_the_wheels_alike(wet) -> None:  # type: ignore[no-untyped-def]
    c, r = wet["causal"], wet["acausal"]
    t = r["t"]
    pulling = (t > 2.5) & (t < 5.5)
    slip_c = np.interp(t, c["t"], c["v/wheel_slip"])
    v_c = np.interp(t, c["t"], c["v/vehicle"])
    assert np.max(np.abs(slip_c - r["v/wheel_slip"])[pulling]) < 0.2  # m/s
    assert np.max(np.abs(v_c - r["v/vehicle"])[pulling]) < 0.1  # m/s


def test_the_speed_limiter_holds_250_kmh() -> None:
    limit = VEH["speed_limit_kmh"]
    assert limit - 2.0 <= top_speed() <= limit


def test_causal_and_acausal_line_pressures_agree_where_the_line_is_steady() -> None:
    """paper_n12 open loop: the causal regulator's droop puts its line on the reference's."""
    res = line_offset(ROOT / "scenarios" / "paper_n12.toml")
    assert abs(res["line_offset_bar"]) < 0.05
    assert res["line_offset_p95_bar"] < 0.05
    assert res["steady_share"] > 0.5
