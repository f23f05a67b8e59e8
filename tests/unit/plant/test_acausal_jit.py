"""The compiled acausal evaluation against the Python one it is compiled from: the same
right-hand side, Jacobian, element and constraint torques and event functions at states and
modes of real runs, and the same traces from whole runs to the solver's tolerance; the
switch to the Python evaluation, the fallback for a network the kernel does not know, and
the faults it sees."""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
import pytest
from support import ROOT

from gbtest.mechanics.simulate import ModeEvent, Simulator
from gbtest.plant.acausal import AcausalPlant
from gbtest.plant.acausal_jit import ENV, CompiledSimulator, acausal_simulator
from gbtest.plant.acausal_pack import pack
from gbtest.plant.faults import plant_fault_targets
from gbtest.plant.models import make_plant
from gbtest.scenario.load import load_scenario
from gbtest.signals import Constant, Signal, Table
from gbtest.trace import Trace

PAPER = load_scenario(ROOT / "scenarios" / "paper_n12.toml")
SIMPSON = ROOT / "tests" / "fixtures" / "simpson3" / "circuit.toml"
# the Simpson gearbox (no thermal state, one viscosity) in 1st: C1 applied, C2 and B1 released
SIMPSON_INPUTS: dict[str, Signal] = {
    "selector": Table([0.0, 1.0, 1.0], [2.0, 2.0, 3.0]),
    "pedal": Table([0.0, 1.5, 1.5], [0.0, 0.0, 0.3]),
    "i/EDS4": Constant(1.0),
}
# a value of every plant fault that acts
ACTIVE = {"eds_lag": 3.0, "eds_stuck": 2e5, "eds_offset": 0.1, "mv_stuck": 1.0, "leak": 2e-12,
          "pump_delivery": 0.6, "mu_factor": 0.7, "freewheel_failed": 1.0}  # fmt: skip
RTOL = 1e-12  # the two evaluations differ by the order of a few sums, no more


def compiled(circuit: object, inputs: dict[str, Signal]) -> AcausalPlant:
    p = make_plant("acausal", str(circuit), inputs)
    assert isinstance(p, AcausalPlant) and isinstance(p.sim, CompiledSimulator)
    return p


def python_twin(sim: CompiledSimulator) -> Simulator:
    """A Python simulator on the same components, in the same state and modes."""
    ref = Simulator(sim.net, method=sim.method, rtol=sim.rtol, atol=sim.atol,
                    coupling=sim.coupling, track_work=False)  # fmt: skip
    ref.modes, ref.free, ref.t, ref.y = list(sim.modes), list(sim.free), sim.t, sim.y.copy()
    return ref


def blocks(p: AcausalPlant) -> list[slice]:
    """The state vector's groups of one unit: accelerations, speeds, pressures, pistons,
    EDS lags, the cumulative volumes, the temperature."""
    n, hyd = p.net.n, p.hyd
    ih = 2 * n
    cuts = [0, n, ih, ih + hyd.ix0, ih + hyd.ie0, ih + hyd.iq0, ih + hyd.it, ih + hyd.it + 1]
    return [slice(a, b) for a, b in itertools.pairwise(cuts) if b > a]


def assert_close_by_block(got: np.ndarray, want: np.ndarray, parts: list[slice]) -> None:
    for part in parts:
        scale = float(np.abs(want[part]).max())
        err = float(np.abs(got[part] - want[part]).max())
        assert err <= RTOL * scale + 1e-300, (part, err, scale)


def assert_close_by_row(got: np.ndarray, want: np.ndarray) -> None:
    scale = np.abs(want).max(axis=1, keepdims=True)
    err = np.abs(got - want)
    assert np.all(err <= RTOL * scale), np.unravel_index(np.argmax(err - RTOL * scale), err.shape)


def assert_close(got: np.ndarray, want: np.ndarray) -> None:
    scale = max(float(np.abs(want).max(initial=0.0)), 1e-300)
    assert float(np.abs(got - want).max(initial=0.0)) <= RTOL * scale


@dataclass
class State:
    plant: AcausalPlant
    label: str


def states() -> Iterator[State]:
    """States of two gearboxes' runs, in every phase: neutral, a fill, a slipping and a
    stuck clutch, a shift with the freewheel releasing, a fault's model."""
    p = compiled(PAPER.network, dict(PAPER.inputs))
    for t_end in (0.3, 1.05, 1.3, 2.2, 3.3, 4.5):
        p.sim.run(t_end, dt_out=0.01)
        yield State(p, f"paper {t_end} s")
    p.set_fault("mu_factor", "E", 0.5)
    p.set_fault("leak", "A", 2e-12)
    p.sim.run(4.7, dt_out=0.01)
    yield State(p, "paper with faults")
    q = compiled(SIMPSON, SIMPSON_INPUTS)
    for t_end in (0.5, 1.2, 2.0):
        q.sim.run(t_end, dt_out=0.01)
        yield State(q, f"simpson3 {t_end} s")


def test_the_compiled_right_hand_side_jacobian_and_torques_equal_the_python_ones() -> None:
    seen: set[int] = set()
    filled = False
    for s in states():
        p, sim = s.plant, s.plant.sim
        assert isinstance(sim, CompiledSimulator)
        seen.update(sim.modes)
        filled = filled or not all(p.hyd.free)
        ref = python_twin(sim)
        t, y = sim.t, sim.y.copy()
        sim._segment()
        assert_close_by_block(sim._rhs(t, y), ref._rhs(t, y), blocks(p))
        assert_close_by_row(sim._jac(t, y), ref._jac(t, y))
        for got, want in zip(sim.element_torques(t, y), ref.element_torques(t, y), strict=True):
            assert_close(got, want)
        # the event functions: slip crossings, breakaways (which need the constraint
        # torques) and the pistons at their packs
        ev, ev_ref = sim._state_events(), ref._state_events()
        assert [type(e) for e in ev] == [type(e) for e in ev_ref], s.label
        g = np.array([e(t, y) for e in ev])
        g_ref = np.array([e(t, y) for e in ev_ref])
        assert np.allclose(g, g_ref, rtol=RTOL, atol=RTOL * float(np.abs(g_ref).max())), s.label
    assert seen == {-1, 0, 1, 2} and filled  # sliding both ways, stuck, free; a pack applied


def test_the_rows_of_a_result_equal_the_python_ones() -> None:
    p = compiled(PAPER.network, dict(PAPER.inputs))
    sim = p.sim
    res = sim.run(3.5, dt_out=0.01)
    ref = python_twin(sim)
    rows = [(float(t), np.concatenate((w, phi, h)), list(md), list(sim.free))
            for t, w, phi, h, md in zip(res.t[::7], res.w[::7], res.phi[::7], res.extra[::7],
                                        res.modes[::7], strict=True)]  # fmt: skip
    got, want = sim._result(rows), ref._result(rows)
    for key in ("a", "tau", "constraint_torques"):
        assert_close(getattr(got, key), getattr(want, key))


def runs(circuit: object, inputs: dict[str, Signal], t_end: float,
         schedule: list[tuple[float, str, str, float]], monkeypatch: pytest.MonkeyPatch,
         ) -> list[tuple[Trace, list[ModeEvent]]]:  # fmt: skip
    out = []
    for mode in ("on", "off"):
        monkeypatch.setenv(ENV, mode)
        p = make_plant("acausal", str(circuit), inputs)
        assert isinstance(p, AcausalPlant)
        assert isinstance(p.sim, CompiledSimulator) == (mode == "on")
        tr = p.run_faulted(t_end, schedule)
        out.append((tr, list(p.sim.events)))
    return out


@pytest.mark.parametrize(
    "case", ["paper", "paper faulted", "simpson3"], ids=lambda c: c.replace(" ", "_")
)
def test_whole_runs_give_the_same_traces_to_the_solvers_tolerance(
    case: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The two evaluations differ in the last bits, so the solver's steps differ a little:
    the traces agree within what its tolerances (rtol 1e-6) make of a run's transients, the
    mode changes happen in the same order at the same instants (to 0.1 ms)."""
    schedule: list[tuple[float, str, str, float]] = []
    circuit, inputs, t_end = PAPER.network, dict(PAPER.inputs), PAPER.duration
    if case == "paper faulted":
        t_end = 3.8
        schedule = [(1.2, "leak", "A", 2e-12), (2.0, "mu_factor", "A", 0.8),
                    (3.1, "eds_lag", "EDS5", 2.0), (3.4, "pump_delivery", "pump", 0.7)]  # fmt: skip
    elif case == "simpson3":
        circuit, inputs, t_end = SIMPSON, SIMPSON_INPUTS, 3.0
    (a, ev_a), (b, ev_b) = runs(circuit, inputs, t_end, schedule, monkeypatch)
    assert len(ev_a) >= 3
    assert [(e.element, e.old, e.new) for e in ev_a] == [(e.element, e.old, e.new) for e in ev_b]
    for x, y in zip(ev_a, ev_b, strict=True):
        assert abs(x.t - y.t) < 1e-4, (str(x), str(y))
    assert set(a) == set(b) and np.array_equal(a["t"], b["t"])
    for key in a:
        if key.startswith("p/"):
            tol = 1e3  # Pa: 10 mbar, where a step of 1e5 bar/s is 4 µs early
        elif key.startswith("w/"):
            tol = 0.05  # rad/s
        elif key.startswith(("mode/", "gear/", "i/", "mv/", "pos/", "in/")):
            tol = 0.0
        else:
            continue
        assert np.allclose(a[key], b[key], rtol=0.0, atol=tol, equal_nan=True), key


def test_a_closed_loop_gives_the_same_outputs(monkeypatch: pytest.MonkeyPatch) -> None:
    """Advanced 1 ms at a time with inputs set as it goes (held values, constant between the
    time events the compiled evaluation reads them once in): the garage shift's fill."""
    schedule = {0.0: {"selector": 2.0, "i/EDS1": 0.85, "i/EDS2": 0.9, "mv/MV2": 0.0},
                0.05: {"selector": 3.0, "mv/MV2": 1.0, "i/EDS2": 0.776},
                0.2: {"i/EDS2": 0.808}}  # fmt: skip
    outputs = []
    for mode in ("on", "off"):
        monkeypatch.setenv(ENV, mode)
        p = make_plant("acausal", PAPER.network, PAPER.inputs, closed_loop=True)
        values: dict[str, float] = {}
        rows = []
        for k in range(400):
            values.update(schedule.get(round(k * 1e-3, 6), {}))
            rows.append(dict(p.advance((k + 1) * 1e-3, dict(values))))
        outputs.append(rows)
    on, off = outputs
    assert on[-1]["x/A"] > on[0]["x/A"] + 1e-3  # A's piston has moved
    for a, b in zip(on, off, strict=True):
        for key in a:
            tol = 1e3 if key.startswith("p/") else 1e-6 if key.startswith("x/") else 0.05
            assert abs(a[key] - b[key]) <= tol, key


def test_the_switch_and_the_fallback_give_the_python_evaluation(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setenv(ENV, "off")
    p = make_plant("acausal", PAPER.network, PAPER.inputs)
    assert isinstance(p, AcausalPlant) and type(p.sim) is Simulator
    monkeypatch.delenv(ENV)
    q = compiled(PAPER.network, dict(PAPER.inputs))

    @dataclass
    class Unknown:  # a load the kernel does not know
        name: str = "unknown"

    q.net.loads.append(Unknown())  # type: ignore[arg-type]
    sim = acausal_simulator(q.net, q.hyd, "BDF", 1e-6, 1e-6)
    assert type(sim) is Simulator


def test_a_fault_repacks_what_a_fresh_pack_would_read() -> None:
    p = compiled(PAPER.network, dict(PAPER.inputs))
    sim = p.sim
    assert isinstance(sim, CompiledSimulator)
    before = pack(p.circuit, p.net, p.hyd)
    for kind, value in ACTIVE.items():
        p.set_fault(kind, plant_fault_targets(p.circuit, kind, p.net)[-1], value)
    fresh = pack(p.circuit, p.net, p.hyd)
    changed = False
    for key in ("R", "Z", "MU"):
        now = getattr(sim.pk, key)
        assert np.array_equal(getattr(fresh, key), now, equal_nan=True), key
        changed = changed or not np.array_equal(getattr(before, key), now, equal_nan=True)
    assert changed
    assert math.isfinite(float(sim._rhs(0.0, sim.y.copy()).sum()))
