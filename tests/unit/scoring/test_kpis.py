"""Shift-quality KPIs: checked on signals with known answers, then on the paper's Fig. 15
case against its nominal run."""

from __future__ import annotations

import numpy as np
import pytest
from support import ROOT

from gbtest.run.runner import run_scenario
from gbtest.scenario.load import load_scenario
from gbtest.scoring.expectations import jerk
from gbtest.scoring.kpis import slip_energy


def test_slip_energy_of_a_linear_slip_under_constant_torque() -> None:
    t = np.linspace(0.0, 0.4, 401)
    w_rel = 50.0 * (1.0 - t / 0.4)  # rad/s, to zero in 0.4 s
    tau = np.full_like(t, -100.0)  # N·m (the sign does not matter)
    energy, peak = slip_energy(t, tau, w_rel)
    assert energy == pytest.approx(100.0 * 50.0 * 0.4 / 2.0, rel=1e-6)  # 1000 J
    assert peak == pytest.approx(5000.0)


def test_jerk_of_a_known_acceleration_ramp() -> None:
    t = np.arange(0.0, 3.0, 1e-3)
    a = np.clip((t - 1.0) * 4.0, 0.0, 2.0)  # 4 m/s³ for 0.5 s
    j = jerk(t, a)
    # the zero-phase 2nd-order low pass overshoots a step by a few per cent
    assert np.max(np.abs(j)) == pytest.approx(4.0, rel=0.05)
    assert abs(j[np.searchsorted(t, 0.5)]) < 1e-3 and abs(j[np.searchsorted(t, 2.5)]) < 1e-3
    assert np.trapezoid(j, t) == pytest.approx(2.0, rel=1e-3)  # it integrates to the step


def test_fig15_raises_the_pressure_and_jerk_kpis_over_the_nominal_shift() -> None:
    def first_12(name: str) -> dict:  # type: ignore[type-arg]
        res = run_scenario(load_scenario(ROOT / "scenarios" / f"{name}.toml"))
        return next(s for s in res.shifts if (s["frm"], s["to"]) == ("1", "2"))

    nominal, fig15 = first_12("paper_n12"), first_12("paper_fig15_e_overfill")
    assert fig15["oncoming_peak_bar"]["E"] > nominal["oncoming_peak_bar"]["E"] + 2.0
    assert fig15["peak_jerk"] > 1.5 * nominal["peak_jerk"]
    assert fig15["accel_p2p"] > nominal["accel_p2p"]
    assert fig15["lockin_jerk"] > nominal["lockin_jerk"]  # E slams in as it syncs
    # energy balance at a known scale: the 1->2 inertia phase dissipates in E, J
    assert 100.0 < nominal["slip_energy_j"]["E"] < 20_000.0


def test_part_load_kpis_are_consistent_with_the_shift_times() -> None:
    from gbtest.hydraulics.circuit import load_circuit

    res = run_scenario(load_scenario(ROOT / "scenarios" / "part_load_upshifts.toml"))
    circuit = load_circuit(res.scenario.network)
    assert [(s["frm"], s["to"]) for s in res.shifts] == [("1", "2"), ("2", "3"), ("3", "4"),
                                                         ("4", "5")]  # fmt: skip
    for s in res.shifts:
        assert 0.0 <= s["reaction_s"] < s["shift_s"] < 1.0
        assert s["slip_s"] < s["shift_s"]
        for element, p_bar in s["oncoming_peak_bar"].items():
            cyl = next(c for c in circuit.cylinders if c.element == element)
            full_stroke_bar = (cyl.spring_preload + cyl.spring_rate * cyl.stroke) / cyl.area / 1e5
            assert p_bar > full_stroke_bar  # it had to carry torque: above its return spring
        assert s["slip_energy_j"]  # some element slipped and dissipated energy
        # a hand-over's overlap is no tie-up: the two parts add up, and nominal has no excess
        assert s["overlap_s"] + s["excess_tie_up_s"] == pytest.approx(s["tie_up_s"])
        assert s["excess_tie_up_s"] == 0.0 and 0.0 < s["lockin_jerk"] <= s["peak_jerk"]


def test_an_upshift_the_driver_lifts_off_through_is_judged_a_power_off_one() -> None:
    res = run_scenario(load_scenario(ROOT / "scenarios" / "tip_out.toml"))
    by = {(s["frm"], s["to"]): s for s in res.shifts}
    tip = by[("3", "4")]  # commanded as the pedal falls from 0.6 to 0.05 over 0.2 s
    assert 0.05 < tip["pedal"] < 0.6 and tip["kind"] == "up_off"
    assert by[("2", "3")]["kind"] == "up_full"  # the pedal held at 0.6 throughout
