"""Plant faults (gbtest.plant.faults.PLANT_FAULTS) on both plant models.

For every kind: (a) its neutral value reproduces the nominal run, (b) the fault changes the
run the way the physics says, checked against an expectation computed here from the circuit
and network parameters, (c) the causal and the acausal model agree on the direction.

The runs are short open-loop variants of the paper experiment (N until 1 s, A fills from
1 s, pedal 0.3 from 1.5 s, 1->2 at 3 s); each is run once per module and shared.
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np
import pytest
from scipy.optimize import brentq
from support import ROOT

from gbtest.hydraulics.circuit import load_circuit
from gbtest.mechanics.friction import FREE, STUCK
from gbtest.mechanics.loader import load_network
from gbtest.plant.acausal import AcausalPlant
from gbtest.plant.base import Plant
from gbtest.plant.causal import CausalPlant
from gbtest.plant.causal_pack import pack
from gbtest.plant.faults import (
    PLANT_FAULTS,
    components,
    is_neutral,
    plant_fault_targets,
    target_names,
)
from gbtest.plant.models import make_plant
from gbtest.scenario.load import load_scenario
from gbtest.signals import Constant, Signal, Table
from gbtest.trace import Trace

BAR = 1e5
MODELS = ("causal", "acausal")
PAPER = load_scenario(ROOT / "scenarios" / "paper_n12.toml")
CIRCUIT = load_circuit(PAPER.network)
NET = load_network(CIRCUIT.mechanics)

INPUTS: dict[str, dict[str, Signal]] = {
    "paper": dict(PAPER.inputs),
    # full pedal from 1.5 s: A carries several hundred N·m in 1st
    "load": {**PAPER.inputs, "pedal": Table([0.0, 1.5, 1.5], [0.0, 0.0, 1.0])},
    # EDS5 at 0.9 A from 1 s: channel 3 off, brake F released, 1st drives through FF alone
    "first": {**PAPER.inputs, "i/EDS5": Table([0.0, 1.0, 1.0], [0.0, 0.0, 0.9])},
    # neutral at idle with the paper's line-pressure current
    "idle": {**PAPER.inputs, "selector": Constant(2.0), "pedal": Constant(0.0),
             "i/EDS1": Constant(0.85)},
}  # fmt: skip


def plant(model: str, inputs: str) -> Plant:
    return make_plant(model, PAPER.network, INPUTS[inputs])


@cache
def nominal(model: str, inputs: str, t_end: float) -> Trace:
    return plant(model, inputs).run(t_end)


@cache
def faulted(model: str, inputs: str, t_end: float, schedule: tuple[tuple, ...]) -> Trace:  # type: ignore[type-arg]
    return plant(model, inputs).run_faulted(t_end, list(schedule))


def at(tr: Trace, key: str, t: float) -> float:
    """The sample at t (s), on the 1 ms output grid."""
    i = int(np.searchsorted(tr["t"], t - 1e-9))
    return float(tr[key][i])


def window(tr: Trace, key: str, t0: float, t1: float) -> np.ndarray:
    sel = (tr["t"] >= t0 - 1e-9) & (tr["t"] <= t1 + 1e-9)
    return np.asarray(tr[key][sel])


def same_direction(effect: dict[str, float]) -> None:
    """(c): the fault moves the signal the same way on both models."""
    signs = {m: np.sign(v) for m, v in effect.items()}
    assert len(set(signs.values())) == 1 and 0.0 not in signs.values(), effect


# -- the contract ---------------------------------------------------------------------------
def test_the_fault_kinds_and_their_targets_come_from_the_circuit_and_network() -> None:
    assert set(PLANT_FAULTS) == {"eds_lag", "eds_stuck", "eds_offset", "mv_stuck", "leak",
                                 "pump_delivery", "mu_factor", "freewheel_failed"}  # fmt: skip
    expected = {
        "eds": [e.name for e in CIRCUIT.eds],
        "mv": list(CIRCUIT.routing.mvs),
        "cylinder": [c.name for c in CIRCUIT.cylinders],
        "pump": [p.name for p in CIRCUIT.pumps],
        "element": [c.element for c in CIRCUIT.cylinders],
        "freewheel": [e.freewheel for e in NET.friction if e.freewheel],
    }
    assert expected["freewheel"] == ["FF"] and "TCC" in expected["cylinder"]
    for kind, spec in PLANT_FAULTS.items():
        assert plant_fault_targets(CIRCUIT, kind) == expected[spec.target], kind
        assert is_neutral(kind, spec.neutral)


@pytest.mark.parametrize("model", MODELS)
def test_an_unknown_kind_target_or_value_is_refused_in_one_sentence(model: str) -> None:
    p = plant(model, "paper")
    cases = [
        (("eds_slow", "EDS1", 2.0), ", ".join(PLANT_FAULTS)),
        (("eds_lag", "EDS9", 2.0), ", ".join(e.name for e in CIRCUIT.eds)),
        (("leak", "G", 1e-10), ", ".join(c.name for c in CIRCUIT.cylinders)),
        (("freewheel_failed", "F", 1.0), "expected one of FF"),  # F is the brake's name
        (("mv_stuck", "MV1", 2.0), "[0, 1]"),
        (("eds_lag", "EDS1", 0.0), "> 0"),
    ]
    for args, listed in cases:
        with pytest.raises(ValueError) as err:
            p.set_fault(*args)
        msg = str(err.value)
        assert listed in msg and "\n" not in msg, msg
    with pytest.raises(ValueError, match="sorted by time"):
        p.run_faulted(1.0, [(0.5, "leak", "A", 1e-10), (0.2, "leak", "A", 0.0)])
    assert p.faults == {}


@pytest.mark.parametrize("model", MODELS)
def test_run_faulted_with_an_empty_schedule_equals_run(model: str) -> None:
    a = nominal(model, "paper", 1.5)
    b = plant(model, "paper").run_faulted(1.5, [])
    assert set(a) == set(b)
    for k in a:
        assert np.array_equal(a[k], b[k], equal_nan=True), k


# -- (a) neutral values ---------------------------------------------------------------------
def _all_targets(kind: str, t: float) -> list[tuple[float, str, str, float]]:
    return [(t, kind, target, PLANT_FAULTS[kind].neutral)
            for target in plant_fault_targets(CIRCUIT, kind)]  # fmt: skip


@pytest.mark.parametrize("kind", list(PLANT_FAULTS))
def test_causal_neutral_values_reproduce_the_nominal_run_bit_for_bit(kind: str) -> None:
    ref = nominal("causal", "paper", 3.6)
    p = plant("causal", "paper")
    for _, k, target, value in _all_targets(kind, 0.0):
        p.set_fault(k, target, value)
    # and once more in the middle of the garage shift, off the output grid of a 10 ms run
    tr = p.run_faulted(3.6, _all_targets(kind, 1.234))
    assert p.faults == {}
    for key in ref:
        assert np.array_equal(ref[key], tr[key], equal_nan=True), key


def test_acausal_neutral_values_reproduce_the_nominal_run_bit_for_bit() -> None:
    ref = nominal("acausal", "paper", 1.5)
    p = plant("acausal", "paper")
    for kind in PLANT_FAULTS:
        for _, k, target, value in _all_targets(kind, 0.0):
            p.set_fault(k, target, value)
    tr = p.run(1.5)
    for key in ref:
        assert np.array_equal(ref[key], tr[key], equal_nan=True), key


def test_causal_fault_runs_are_bit_identical_on_rerun_and_in_chunks() -> None:
    schedule = [(2.5, "mv_stuck", "MV1", 0.0), (3.5, "mv_stuck", "MV1", math.nan)]
    a = plant("causal", "paper").run_faulted(3.6, schedule)
    b = plant("causal", "paper").run_faulted(3.6, schedule)
    p = plant("causal", "paper")
    parts = [p.run(2.5)]
    p.set_fault("mv_stuck", "MV1", 0.0)
    parts.append(p.run(3.5))
    p.set_fault("mv_stuck", "MV1", math.nan)
    parts.append(p.run(3.6))
    c = {k: np.concatenate([part[k] for part in parts]) for k in a}
    for k in a:
        assert np.array_equal(a[k], b[k], equal_nan=True), k
        assert np.array_equal(a[k], c[k], equal_nan=True), k


# -- (b), (c) each kind -----------------------------------------------------------------------
def test_eds_lag_5_makes_the_63_percent_rise_five_times_tau() -> None:
    eds = CIRCUIT.eds[1]  # EDS2, channel 1 (A): its current steps at 1.0 s
    assert eds.name == "EDS2"
    target = eds.setpoint(INPUTS["paper"]["i/EDS2"].value(1.0))
    assert target > 0.5 * BAR

    def rise(tr: Trace) -> float:
        p, t = window(tr, "p/eds2", 1.0, 1.15), window(tr, "t", 1.0, 1.15)
        return float(t[np.argmax(p >= (1.0 - math.exp(-1.0)) * target)] - 1.0)

    effect = {}
    for model in MODELS:
        nom = rise(nominal(model, "paper", 1.5))
        slow = rise(faulted(model, "paper", 1.3, ((0.5, "eds_lag", "EDS2", 5.0),)))
        assert nom == pytest.approx(eds.tau, abs=1.5e-3), model
        assert slow == pytest.approx(5.0 * eds.tau, abs=2e-3), model
        effect[model] = slow - nom
    same_direction(effect)


def test_eds_offset_moves_the_line_by_the_offset_times_the_regulators_gain() -> None:
    """EDS1 (falling) pilots the main regulator; +50 mA on its characteristic raises its
    output by p_max·0.05/(i_high − i_low) and the line by the regulator's gain times that.
    (The acausal spool valves hold their set points within a small part of their band.)"""
    eds = CIRCUIT.eds[0]
    reg = next(r for r in CIRCUIT.regulators if r.pilot == eds.out)
    assert eds.name == "EDS1" and not eds.rising
    i = INPUTS["idle"]["i/EDS1"].value(0.0)
    d_pilot = eds.p_max * 0.05 / (eds.i_high - eds.i_low)
    effect = {}
    for model in MODELS:
        nom = nominal(model, "idle", 1.0)
        tr = faulted(model, "idle", 1.0, ((0.5, "eds_offset", "EDS1", 0.05),))
        before = at(tr, "p/eds1", 0.49)
        assert before == pytest.approx(eds.setpoint(i), abs=0.05 * eds.band), model
        assert at(tr, "p/eds1", 0.95) - before == pytest.approx(d_pilot, rel=1e-2), model
        effect[model] = at(tr, "p/line", 0.95) - at(nom, "p/line", 0.95)
        assert effect[model] == pytest.approx(reg.gain * d_pilot, rel=0.02), model
    same_direction(effect)


def test_eds_stuck_holds_its_output_at_the_stuck_pressure_bounded_by_its_supply() -> None:
    rv3 = next(v for v in CIRCUIT.valves if v.pilot == "eds5")  # channel 3 on EDS5
    # both before A fills at 1 s (its fill draws the line and with it the pilot supply down)
    schedule = ((0.4, "eds_stuck", "EDS5", 1.0 * BAR), (0.7, "eds_stuck", "EDS5", 30 * BAR))
    effect = {}
    for model in MODELS:
        nom, tr = nominal(model, "paper", 1.5), faulted(model, "paper", 1.0, schedule)
        # stuck at 1 bar (after the lag): the EDS output and its channel follow it
        p_eds = window(tr, "p/eds5", 0.45, 0.7)
        assert np.allclose(p_eds, 1.0 * BAR, rtol=0.01), model
        assert np.allclose(window(tr, "p/ch3", 0.5, 0.7), rv3.setpoint(1.0 * BAR), rtol=0.02)
        assert at(nom, "p/eds5", 0.6) > 4.0 * BAR  # nominal: 0 A on a falling EDS, full
        # stuck at 30 bar: no more than its supply, the pilot pressure
        p_hi, p_pilot = window(tr, "p/eds5", 0.75, 1.0), window(tr, "p/pilot", 0.75, 1.0)
        assert np.all(p_hi <= p_pilot * (1 + 1e-6)), model
        assert np.allclose(p_hi, p_pilot, rtol=0.01), model
        effect[model] = at(tr, "p/ch3", 0.6) - at(nom, "p/ch3", 0.6)
    same_direction(effect)


def _on_channel(bits: tuple[int, ...], channel: str) -> set[str]:
    return {c for c, ch in CIRCUIT.routing.by_mvs[bits].items() if ch == channel}


def test_mv_stuck_routes_by_the_stuck_spool_not_the_command_and_travels_on_when_freed() -> None:
    schedule = ((2.5, "mv_stuck", "MV1", 0.0), (3.5, "mv_stuck", "MV1", math.nan))
    commanded = (1, 0, 0)  # from 3 s: MV1 on, MV2 off (2nd gear)
    cmd = [INPUTS["paper"].get(f"mv/{m}", Constant(0.0)) for m in CIRCUIT.routing.mvs]
    assert tuple(round(sig.value(3.4)) for sig in cmd) == commanded
    stuck = (0, *commanded[1:])
    (fed_cmd,) = _on_channel(commanded, "ch3") - _on_channel(stuck, "ch3")  # E
    (fed_stuck,) = _on_channel(stuck, "ch3") - _on_channel(commanded, "ch3")  # B
    travel = next(m.travel for m in CIRCUIT.mvs if m.name == "MV1")
    effect = {}
    for model in MODELS:
        nom, tr = nominal(model, "paper", 3.6), faulted(model, "paper", 3.6, schedule)
        for t_, cyl, filled in ((nom, fed_cmd, True), (nom, fed_stuck, False),
                                (tr, fed_cmd, False), (tr, fed_stuck, True)):  # fmt: skip
            x = at(t_, f"x/{cyl}", 3.45)
            stroke = CIRCUIT.cylinder(cyl).stroke
            assert (x > stroke) if filled else (x < 0.1 * stroke), (model, cyl, x)
        assert np.all(window(tr, "pos/MV1", 2.5, 3.5) == 0.0)
        # freed at 3.5 s, the spool travels from where it stuck (its dead time is long over)
        assert at(tr, "pos/MV1", 3.5 + travel / 2) == pytest.approx(0.5, abs=0.26), model
        assert at(tr, "pos/MV1", 3.5 + 2 * travel) == 1.0
        effect[model] = at(tr, f"x/{fed_stuck}", 3.45) - at(nom, f"x/{fed_stuck}", 3.45)
    same_direction(effect)


def _leak_balance(p_feed: float, cyl: str, extra: float) -> float:
    """Chamber pressure (Pa) of an engaged cylinder whose feed orifice passes what its seals
    leak: q_orifice(p_feed - p) = (L + extra)·p."""
    c = CIRCUIT.cylinder(cyl)
    area = math.pi * c.feed_diameter**2 / 4.0

    def residual(p: float) -> float:
        return CIRCUIT.oil.orifice(area, p_feed - p)[0] - (c.leakage + extra) * p

    return float(brentq(residual, 0.0, p_feed))


def test_leak_lowers_the_engaged_cylinder_pressure_and_slows_its_fill() -> None:
    schedule = ((0.0, "leak", "A", 1e-10), (2.0, "leak", "A", 5e-10))
    stroke = CIRCUIT.cylinder("A").stroke

    def fill_time(tr: Trace) -> float:
        t, x = tr["t"], tr["x/A"]
        return float(t[np.argmax((t > 1.0) & (x > stroke))])

    effect = {}
    for model in MODELS:
        nom, tr = nominal(model, "paper", 3.6), faulted(model, "paper", 2.9, schedule)
        assert fill_time(tr) > fill_time(nom) + 0.005, model
        expected = _leak_balance(at(tr, "p/ch1", 2.9), "A", 5e-10)
        assert at(tr, "p/A", 2.9) == pytest.approx(expected, rel=0.05), model
        assert at(tr, "p/A", 2.9) < 0.6 * at(nom, "p/A", 2.9)
        effect[model] = at(tr, "p/A", 2.9) - at(nom, "p/A", 2.9)
    same_direction(effect)


def _line_sustained(tr: Trace, t: float, share: float) -> float:
    """Line pressure (Pa) that a pump delivering `share` of its flow sustains through the
    lube orifice and the seals: share·(D/2π·w − L·p) = q_lube(p) + Σ L_c·p_c."""
    (pump,) = CIRCUIT.pumps
    (lube,) = [o for o in CIRCUIT.orifices if {o.a, o.b} == {pump.out, "tank"}]
    area = math.pi * lube.diameter**2 / 4.0
    w = at(tr, f"w/{pump.shaft}", t)
    seals = sum(c.leakage * max(at(tr, f"p/{c.name}", t), 0.0) for c in CIRCUIT.cylinders)

    def residual(p: float) -> float:
        q = share * (pump.displacement / (2 * math.pi) * w - pump.leakage * p)
        return q - CIRCUIT.oil.orifice(area, p)[0] - seals

    return float(brentq(residual, 0.0, 50 * BAR))


def test_pump_delivery_0_3_at_idle_sustains_a_line_pressure_well_below_nominal() -> None:
    reg = CIRCUIT.regulators[0]
    p_set = reg.setpoint(CIRCUIT.eds[0].setpoint(0.85))  # what EDS1 at 0.85 A asks for
    effect = {}
    for model in MODELS:
        nom = nominal(model, "idle", 3.0)
        tr = faulted(model, "idle", 3.0, ((0.0, "pump_delivery", "pump", 0.3),))
        assert at(nom, "p/line", 2.9) == pytest.approx(p_set, rel=0.1), model
        # once F has filled (slowly, in the acausal model): the quasi-static balance
        line = window(tr, "p/line", 2.7, 3.0)
        assert np.allclose(line, _line_sustained(tr, 2.9, 0.3), rtol=0.06), model
        assert line.max() < 0.5 * p_set
        effect[model] = at(tr, "p/line", 2.9) - at(nom, "p/line", 2.9)
    same_direction(effect)


def _capacity(model: str, inputs: str, t: float) -> tuple[float, float]:
    """|torque| and static capacity (N·m) of A in the nominal run: peak·mu(0)·cgeo·F_pack."""
    tr = nominal(model, inputs, 2.5)
    e, c = NET.element("A"), CIRCUIT.cylinder("A")
    fn = c.pack_stiffness * max(at(tr, "x/A", t) - c.stroke, 0.0)
    return abs(at(tr, "tau/A", t)), e.peak * e.mu_pos(0.0) * e.cgeo * fn


@pytest.mark.parametrize("model", MODELS)
def test_mu_factor_lets_a_loaded_element_slip_only_below_its_torque(model: str) -> None:
    for inputs, factor, slips in (("load", 0.3, True), ("paper", 0.5, False)):
        tau, cap = _capacity(model, inputs, 2.2)
        assert at(nominal(model, inputs, 2.5), "mode/A", 2.2) == STUCK
        # the expectation: it slips if its torque exceeds the reduced capacity (with margin)
        assert (tau > 1.2 * factor * cap) if slips else (tau < 0.8 * factor * cap), (tau, cap)
        tr = faulted(model, inputs, 2.5, ((2.2, "mu_factor", "A", factor),))
        modes = window(tr, "mode/A", 2.21, 2.3)
        slip = np.abs(window(tr, "w/IN", 2.21, 2.3) - window(tr, "w/s", 2.21, 2.3))
        if slips:
            assert np.all(modes != STUCK) and np.all(slip > 1.0), model
            assert np.all(window(tr, "gear/actual", 2.21, 2.3) != 1.0)  # 1st is lost
        else:
            assert np.all(window(tr, "mode/A", 2.2, 2.5) == STUCK), model


def test_mu_factor_slip_agrees_in_direction() -> None:
    def slip(tr: Trace) -> float:
        return abs(at(tr, "w/IN", 2.3) - at(tr, "w/s", 2.3))

    effect = {}
    for model in MODELS:
        tr = faulted(model, "load", 2.5, ((2.2, "mu_factor", "A", 0.3),))
        effect[model] = slip(tr) - slip(nominal(model, "load", 2.5))
    same_direction(effect)


def test_freewheel_failed_in_first_gives_no_drive_and_the_turbine_flares() -> None:
    cyl_f = CIRCUIT.cylinder("F")
    effect = {}
    for model in MODELS:
        nom = nominal(model, "first", 2.5)
        tr = faulted(model, "first", 2.5, ((0.0, "freewheel_failed", "FF", 1.0),))
        # nominal: 1st through the freewheel alone (brake F not applied)
        assert at(nom, "gear/actual", 2.4) == 1.0 and at(nom, "mode/F", 2.4) == STUCK
        assert at(nom, "p/F", 2.4) < cyl_f.spring_preload / cyl_f.area  # piston at rest
        assert at(nom, "v/vehicle", 2.4) > 1.0
        # failed: nothing holds x (the carrier turns backwards, which FF would block), no gear,
        # the car does not follow and the unloaded turbine runs up to the impeller
        assert np.all(window(tr, "mode/F", 1.5, 2.5) == FREE), model
        assert at(tr, "w/x", 2.4) < -10.0
        assert np.all(np.isnan(window(tr, "gear/actual", 1.5, 2.5)))
        assert abs(at(tr, "v/vehicle", 2.4)) < 0.05 * at(nom, "v/vehicle", 2.4)
        assert at(tr, "w/turbine", 2.4) / at(tr, "w/engine", 2.4) > 0.95
        assert at(nom, "w/turbine", 2.4) / at(nom, "w/engine", 2.4) < 0.7
        effect[model] = at(tr, "v/vehicle", 2.4) - at(nom, "v/vehicle", 2.4)
    same_direction(effect)


@pytest.mark.parametrize("model", MODELS)
def test_freewheel_failed_leaves_brake_f_working_as_a_plain_brake(model: str) -> None:
    # the paper experiment applies F in 1st (routing 010: F on channel 3, at line pressure)
    tr = faulted(model, "paper", 3.6, ((0.0, "freewheel_failed", "FF", 1.0),))
    assert at(tr, "p/F", 2.5) > 5 * BAR
    assert at(tr, "gear/actual", 2.5) == 1.0 and at(tr, "mode/F", 2.5) == STUCK
    assert at(tr, "gear/actual", 3.5) == 2.0  # and 2nd on E once F is exhausted


# -- switching ------------------------------------------------------------------------------
@pytest.mark.parametrize("model", MODELS)
def test_set_fault_between_advance_calls_acts_from_the_next_chunk(model: str) -> None:
    p: Plant
    if model == "causal":
        p = CausalPlant(PAPER.network, INPUTS["paper"], closed_loop=True)
    else:
        p = AcausalPlant(PAPER.network, INPUTS["paper"], closed_loop=True)
    for k in range(30):
        p.advance((k + 1) * 0.01, {})
    assert p.time == pytest.approx(0.3)
    p.set_fault("eds_stuck", "EDS5", 1.0 * BAR)
    assert p.faults == {("eds_stuck", "EDS5"): 1.0 * BAR}
    for k in range(30, 40):
        p.advance((k + 1) * 0.01, {})
    tr = p.trace()
    assert at(tr, "p/eds5", 0.3) > 4.0 * BAR
    assert np.allclose(window(tr, "p/eds5", 0.32, 0.4), 1.0 * BAR, rtol=0.01)
    if model == "causal":  # no lag between the stuck spool and the causal node
        assert at(tr, "p/eds5", 0.301) == 1.0 * BAR


def test_acausal_switches_off_the_output_grid_as_a_segment_boundary() -> None:
    nom = nominal("acausal", "paper", 1.5)
    tr = faulted("acausal", "paper", 0.52, ((0.5005, "eds_stuck", "EDS5", 1.0 * BAR),))
    assert at(tr, "p/eds5", 0.5) == pytest.approx(at(nom, "p/eds5", 0.5), rel=1e-6)
    assert at(tr, "p/eds5", 0.51) == pytest.approx(1.0 * BAR, rel=0.02)


def test_causal_switches_on_the_step_nearest_the_instant() -> None:
    on_step = {t: faulted("causal", "paper", 0.52, ((t, "eds_stuck", "EDS5", 1.0 * BAR),))
               for t in (0.5, 0.501)}  # fmt: skip
    assert not np.array_equal(on_step[0.5]["p/eds5"], on_step[0.501]["p/eds5"])
    for t, nearest in ((0.5004, 0.5), (0.5006, 0.501)):
        tr = faulted("causal", "paper", 0.52, ((t, "eds_stuck", "EDS5", 1.0 * BAR),))
        assert np.array_equal(tr["p/eds5"], on_step[nearest]["p/eds5"]), t


# -- faults as component state ----------------------------------------------------------------
ACTIVE = {"eds_lag": 2.0, "eds_stuck": 1.0 * BAR, "eds_offset": 0.05, "mv_stuck": 0.0,
          "leak": 1e-10, "pump_delivery": 0.5, "mu_factor": 0.5,
          "freewheel_failed": 1.0}  # fmt: skip


@pytest.mark.parametrize("model", MODELS)
def test_a_plant_fault_is_a_field_of_its_component(model: str) -> None:
    p = plant(model, "paper")
    for kind, spec in PLANT_FAULTS.items():
        target = plant_fault_targets(p.circuit, kind, p.net)[-1]
        comp = components(p.circuit, spec.target, p.net)[target]
        p.set_fault(kind, target, ACTIVE[kind])
        assert getattr(comp, spec.field) == spec.state(ACTIVE[kind]), kind
        p.set_fault(kind, target, spec.neutral)
        now = getattr(comp, spec.field)
        assert (math.isnan(now) and math.isnan(spec.neutral)) or now == spec.state(spec.neutral)
    assert p.faults == {}


def test_the_causal_plant_repacks_a_faulted_component_as_a_fresh_pack_would() -> None:
    p = plant("causal", "paper")
    for kind, value in ACTIVE.items():
        p.set_fault(kind, plant_fault_targets(p.circuit, kind, p.net)[-1], value)
    fresh = pack(p.circuit, p.net, p.h).arrays
    for key, arr in fresh.items():
        assert np.array_equal(arr, p.packed.arrays[key], equal_nan=True), key


def test_a_failed_freewheel_stays_a_target_and_the_rule_is_one_for_scenarios() -> None:
    p = plant("causal", "paper")
    p.set_fault("freewheel_failed", "FF", 1.0)
    assert not p.net.element("FF").one_way
    assert plant_fault_targets(p.circuit, "freewheel_failed", p.net) == ["FF"]
    assert target_names(CIRCUIT, "freewheel") == ["FF"]  # from the network file
    for what in ("eds", "mv", "cylinder", "pump", "element"):
        assert target_names(CIRCUIT, what) == target_names(CIRCUIT, what, NET), what
    with pytest.raises(ValueError, match="expected one of eds, mv"):
        target_names(CIRCUIT, "sensor")
