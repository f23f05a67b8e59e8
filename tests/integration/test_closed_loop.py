"""The closed loop over CAN: the virtual EGS, reached only through DBC frames on a virtual
bus, drives the causal plant in lock-step."""

from __future__ import annotations

import numpy as np
import pytest
from support import REFERENCE, ROOT

from gbtest.egs.calibration import RPM, load_calibration
from gbtest.faults.parse import make_fault
from gbtest.mechanics.gearbox import gearbox_of
from gbtest.mechanics.loader import load_network
from gbtest.run.closed_loop import ClosedLoop, LoopOptions
from gbtest.run.runner import run_scenario, sequence
from gbtest.scenario.load import load_scenario
from gbtest.signals import Table

CAL = load_calibration(REFERENCE / "egs" / "calibration.toml")
CIRCUIT = REFERENCE / "hydraulics" / "zf5hp24.toml"
DRIVE_AWAY = {"selector": Table([0.0, 0.5, 0.5], [2.0, 2.0, 3.0])}


def _run(inputs: dict, duration: float, **opts) -> dict:  # type: ignore[type-arg, no-untyped-def]
    return ClosedLoop(CIRCUIT, inputs, LoopOptions(**opts)).run(duration)


def test_calibration_ratios_match_the_topology() -> None:
    gb = gearbox_of(load_network(REFERENCE / "gearbox" / "zf5hp24.toml"))
    for g in ("R", "1", "2", "3", "4", "5"):
        assert CAL.ratio[g] == pytest.approx(gb.ratio(g), abs=1e-3)


def test_paper_experiment_in_closed_loop() -> None:
    res = run_scenario(load_scenario(ROOT / "scenarios" / "paper_n12_closed_loop.toml"))
    assert res.verdict == "pass", res.failures
    tr = res.trace
    t = tr["t"]
    assert np.all(tr["p/A"][t < 1.0] < 0.05e5)  # neutral: A open
    assert tr["p/A"][np.searchsorted(t, 2.5)] > 5e5  # 1st: A at line pressure
    assert tr["p/E"][-1] > 5e5 and tr["gear/actual"][-1] == 2.0


def test_paper_experiment_in_closed_loop_on_both_plant_models() -> None:
    sc = load_scenario(ROOT / "scenarios" / "paper_n12_closed_loop.toml")
    traces = {m: ClosedLoop(sc.network, sc.inputs, model=m).run(sc.duration) for m in
              ("causal", "acausal")}  # fmt: skip
    for model, tr in traces.items():
        assert sequence(tr["gear/actual"]) == ["N", "1", "2"], model
    c, a = traces["causal"], traces["acausal"]
    i = np.searchsorted(c["t"], 2.5)
    assert abs(a["p/A"][i] - c["p/A"][i]) < 1.0e5  # 1st gear, steady: the models agree
    up_c = c["t"][np.argmax(c["egs/gear_target"] == 2)]
    up_a = a["t"][np.argmax(a["egs/gear_target"] == 2)]
    assert abs(up_c - up_a) < 0.1  # the EGS decides the 1->2 at the same speed on both


def test_part_load_upshifts_at_the_shift_map_speeds() -> None:
    pedal = Table([0.0, 1.2, 1.2], [0.0, 0.0, 0.3])
    tr = _run({**DRIVE_AWAY, "pedal": pedal}, 40.0)
    assert sequence(tr["gear/actual"]) == ["N", "1", "2", "3", "4", "5"]
    t, target, out = tr["t"], tr["egs/gear_target"], tr["w/OUT"]
    for n in (1, 2, 3, 4):
        i = int(np.argmax(target == n + 1))  # the EGS starts the shift n -> n+1
        line = CAL.up[f"{n}-{n + 1}"](0.3)
        # decided on the output speed it read in the cycle before (10 ms, one frame)
        assert out[i - 20] < line <= out[i] + 2 * RPM * 10, (n, out[i] / RPM, line / RPM)
        done = int(np.argmax((t > t[i]) & (tr["gear/actual"] == n + 1)))
        assert 0.1 < t[done] - t[i] < 1.0, (n, t[done] - t[i])  # synchronised in its time


def test_lockup_closes_at_cruise_and_opens_for_shifts() -> None:
    pedal = Table([0.0, 1.2, 1.2], [0.0, 0.0, 0.3])
    tr = _run({**DRIVE_AWAY, "pedal": pedal}, 40.0)
    tcc = tr["mode/TCC"]
    locked = tcc == 0.0
    gears = tr["gear/actual"][locked]
    assert locked[-1] and np.all(gears[~np.isnan(gears)] >= CAL.lockup["min_gear"])
    assert tr["w/engine"][-1] == pytest.approx(tr["w/turbine"][-1], abs=1e-6)
    # The 4->5 shift starts with the lock-up closed; the EGS opens it for the shift.
    start = int(np.argmax(tr["egs/gear_target"] == 5))
    assert locked[start - 1] and tr["p/TCC"][start - 1] > 5e5
    # it drains through its feed orifice (the pack holds oil): open within half a second
    assert tr["p/TCC"][start + 500] < 1e5 and not locked[start + 500]


def test_kickdown_downshifts_as_the_map_says() -> None:
    pedal = Table([0.0, 1.2, 1.2, 20.0, 20.0], [0.0, 0.0, 0.3, 0.3, 1.0])
    tr = _run({**DRIVE_AWAY, "pedal": pedal}, 21.0)
    t, target = tr["t"], tr["egs/gear_target"]
    before = target[np.searchsorted(t, 19.99)]
    assert before >= 3.0
    after = target[(t > 20.0) & (t < 20.2)]
    assert after.min() == before - 1  # one gear down within two cycles of the kickdown
    assert tr["w/engine"][-1] > tr["w/engine"][np.searchsorted(t, 19.99)]  # revs rise


def test_limp_home_when_the_engine_frames_stop() -> None:
    pedal = Table([0.0, 1.2, 1.2], [0.0, 0.0, 0.3])
    tr = _run(
        {**DRIVE_AWAY, "pedal": pedal}, 14.0, faults=[make_fault("can.timeout", "ENG_1", 8.0)]
    )
    t, em = tr["t"], tr["egs/emergency"]
    assert np.all(em[t < 8.0] == 0.0)
    entered = float(t[np.argmax(em > 0.5)])
    assert 8.0 + CAL.watchdog["timeout_s"] <= entered <= 8.0 + CAL.watchdog["timeout_s"] + 0.03
    late = t > entered + 1.0
    assert np.all(tr["gear/actual"][late] == 4.0)  # hydraulic 4th
    assert np.all(tr["p/line"][late] > 17e5)  # maximum line pressure: EDS1 de-energised
    assert np.all(tr["in/T/request"][late] > 1e8)  # no torque intervention any more
    assert np.all(np.diff(tr["egs/gear_target"][late]) == 0.0)  # no more shifts


def test_limp_home_on_a_missing_actuator_load() -> None:
    pedal = Table([0.0, 1.2, 1.2], [0.0, 0.0, 0.3])
    tr = _run(
        {**DRIVE_AWAY, "pedal": pedal},
        10.0,
        faults=[make_fault("electrical.open_circuit", "EDS5", 6.0)],
    )
    t, em = tr["t"], tr["egs/emergency"]
    assert np.all(em[t < 6.0] == 0.0)
    entered = float(t[np.argmax(em > 0.5)])
    debounce = CAL.watchdog["open_load_debounce"] * CAL.cycle_s
    assert 6.0 + debounce - 0.011 <= entered <= 6.0 + debounce + 0.021
    assert np.all(tr["egs/fault"][t > entered + 0.02] == 6.0)  # reported as an actuator fault
    assert np.all(tr["gear/actual"][t > entered + 1.0] == 4.0)


def test_lock_step_reruns_are_bit_identical() -> None:
    pedal = Table([0.0, 1.2, 1.2], [0.0, 0.0, 0.3])
    a = _run({**DRIVE_AWAY, "pedal": pedal}, 6.0)
    b = _run({**DRIVE_AWAY, "pedal": pedal}, 6.0)
    for k in a:
        assert np.array_equal(a[k], b[k], equal_nan=True), k
