"""The two plant formulations on the paper's experiment (N->1 at 1 s, 1->2 at 3 s).

Each formulation runs once per module; the tests read the traces.
"""

from __future__ import annotations

import numpy as np
import pytest
from support import ROOT

from gbtest.hydraulics.balance import volume_balance
from gbtest.hydraulics.circuit import load_circuit
from gbtest.plant.causal import CausalPlant
from gbtest.plant.models import make_plant
from gbtest.scenario.load import load_scenario
from gbtest.scoring.deviation import align, compare_traces
from gbtest.scoring.load_effect import fill_windows, load_effect
from gbtest.trace import Trace

BAR = 1e5
PAPER = load_scenario(ROOT / "scenarios" / "paper_n12.toml")
FIG15 = load_scenario(ROOT / "scenarios" / "paper_fig15_e_overfill.toml")
CIRCUIT = load_circuit(PAPER.network)
STROKE = {c.name: c.stroke for c in CIRCUIT.cylinders}
CONTRACT = {
    "t", "p/line", "p/A", "p/B", "p/C", "p/D", "p/E", "p/F", "p/TCC", "x/A", "x/E",
    "w/engine", "w/IN", "w/OUT", "mode/A", "mode/E", "mode/F", "tau/A", "tau/E", "T/out",
    "a/vehicle", "v/vehicle", "gear/actual", "i/EDS1", "mv/MV1", "in/pedal",
}  # fmt: skip


@pytest.fixture(scope="module")
def acausal() -> tuple[Trace, object]:
    plant = make_plant("acausal", PAPER.network, PAPER.inputs)
    return plant.run(PAPER.duration), plant


@pytest.fixture(scope="module")
def causal() -> Trace:
    return make_plant("causal", PAPER.network, PAPER.inputs).run(PAPER.duration)


def test_both_formulations_give_the_same_named_outputs(acausal, causal) -> None:  # type: ignore[no-untyped-def]
    a, _ = acausal
    assert set(a) >= CONTRACT and set(causal) >= CONTRACT
    shared = {k for k in a if k.startswith(("p/", "x/", "w/", "mode/", "tau/"))}
    assert shared <= set(causal)
    for tr in (a, causal):
        assert np.all(np.diff(tr["t"]) > 0) and tr["t"][-1] == pytest.approx(PAPER.duration)


def test_the_experiment_shifts_n_1_2_in_both(acausal, causal) -> None:  # type: ignore[no-untyped-def]
    for tr in (acausal[0], causal):
        g = tr["gear/actual"]
        t = tr["t"]
        # N is F applied: until F's pack holds, the open packs' drag turns the gear set and
        # its freewheel overruns (no gear), then N until the garage shift
        assert np.all(np.isnan(g[t < 0.4]) | (g[t < 0.4] == 0.0))
        assert np.all(g[(t > 0.4) & (t < 1.0)] == 0.0)
        assert g[np.searchsorted(t, 2.5)] == 1.0 and g[-1] == 2.0
        # 2nd is A + E: the freewheel overruns at w_x = w_in / (1 + k2) with k2 = 25/8
        assert tr["w/x"][-1] / tr["w/IN"][-1] == pytest.approx(8 / 33, rel=1e-3)


@pytest.mark.parametrize("cyl,command", [("A", 1.0), ("E", 3.0)])
def test_fill_plateau_steep_rise_and_warm_fill_time(acausal, causal, cyl, command) -> None:  # type: ignore[no-untyped-def]
    c = CIRCUIT.cylinder(cyl)
    for tr in (acausal[0], causal):
        t, p, x = tr["t"], tr[f"p/{cyl}"], tr[f"x/{cyl}"]
        t0, t1 = first_fill(tr, cyl, command - 0.01)
        # warm fill time: command to pack contact
        assert 0.100 <= t1 - command <= 0.300, (cyl, t1 - command)
        # stroke: the pressure sits on the return-spring line (F0 + k·x)/A
        mid = (x > 0.2 * c.stroke) & (x < 0.8 * c.stroke) & (t > t0) & (t < t1)
        spring = (c.spring_preload + c.spring_rate * x[mid]) / c.area
        assert mid.sum() > 20
        assert np.max(np.abs(p[mid] - spring)) < 0.2 * BAR
        # pack contact: it rises a hundred times faster than along the spring line
        rate_stroke = np.median(np.abs(np.gradient(p[mid], t[mid])))
        after = (t > t1) & (t < t1 + 0.03)
        rate_pack = np.max(np.gradient(p, t)[after])
        assert rate_pack > 100 * rate_stroke
        assert p[after].max() > spring.max() + 0.4 * BAR


def first_fill(tr: dict[str, np.ndarray], cyl: str, after: float) -> tuple[float, float]:
    return next(w for w in fill_windows(tr, CIRCUIT.cylinder(cyl)) if w[0] > after)


def sag_of(tr: dict[str, np.ndarray], signal: str, filling: str, after: float):  # type: ignore[no-untyped-def]
    sags = load_effect(CIRCUIT, tr, min_depth=0.0)
    found = [s for s in sags if s.signal == signal and s.filling == filling and s.t_start > after]
    return max(found, key=lambda s: s.depth, default=None)


def test_acausal_p_a_dips_while_e_fills_and_causal_does_not(acausal, causal) -> None:  # type: ignore[no-untyped-def]
    a, _ = acausal
    dip_a = sag_of(a, "p/A", "E", after=2.9)
    dip_c = sag_of(causal, "p/A", "E", after=2.9)
    assert dip_a is not None and dip_a.depth > 0.5 * BAR
    assert 3.0 < dip_a.t_min < dip_a.t_end
    assert dip_c is None or dip_c.depth < 0.1 * dip_a.depth
    # The largest deviation of p_A between the models is that window.
    dev = compare_traces(a, causal, ["p/A"], value_tol=0.3 * BAR, time_tol=0.01, dt=1e-3)["p/A"]
    assert dip_a.t_start <= dev.t_max <= dip_a.t_end
    # ... and as large as the sag on top of the models' steady offset just before the fill
    before = int(np.searchsorted(a["t"], dip_a.t_start - 0.01))
    offset = abs(a["p/A"][before] - causal["p/A"][np.searchsorted(causal["t"], a["t"][before])])
    assert dev.max == pytest.approx(dip_a.depth + offset, rel=0.25)


def test_acausal_oil_volume_balance_closes(acausal) -> None:  # type: ignore[no-untyped-def]
    tr, plant = acausal
    bal = volume_balance(tr, plant.circuit)
    assert bal.pumped > 1e-3  # about 1.4 L over the run: no trivial balance
    assert bal.to_sump > 0.9 * bal.pumped and bal.stored_pistons > 0.0
    assert bal.relative < 1e-3


def test_causal_at_1_ms_agrees_with_itself_at_0_1_ms(causal) -> None:  # type: ignore[no-untyped-def]
    fine = CausalPlant(PAPER.network, PAPER.inputs, step=1e-4).run(PAPER.duration)
    signals = ["p/A", "p/E", "p/F", "p/line", "w/engine", "w/IN", "v/vehicle"]
    tol = {"p/A": 0.15 * BAR, "p/E": 0.15 * BAR, "p/F": 0.15 * BAR, "p/line": 0.15 * BAR}
    tol |= {"w/engine": 1.0, "w/IN": 1.0, "v/vehicle": 0.01}
    devs = compare_traces(fine, causal, signals, value_tol=tol, time_tol=0.01, dt=1e-3)
    bad = {k: d.violations for k, d in devs.items() if not d.tube_ok}
    assert not bad
    assert devs["p/A"].rms < 0.05 * BAR and devs["w/IN"].rms < 0.2


def test_causal_inside_a_tube_of_acausal_outside_the_load_sharing_windows(acausal, causal) -> None:  # type: ignore[no-untyped-def]
    """Stated tube: 0.6 bar and 20 ms on pressures, 3 rad/s on speeds, outside the windows
    where a cylinder strokes (plus 50 ms) and the start-up fill of the line and F."""
    a, _ = acausal
    windows = [(0.0, 1.0)]  # engine start: pump fills the line and F
    for cyl, after in (("A", 0.9), ("E", 2.9)):
        t0, t1 = first_fill(a, cyl, after)
        windows.append((t0 - 0.02, t1 + 0.05))
    t, A, C = align(a, causal, dt=1e-3)
    keep = np.ones(len(t), bool)
    for w0, w1 in windows:
        keep &= (t < w0) | (t > w1)
    sub_a = {"t": t[keep], **{k: v[keep] for k, v in A.items()}}
    sub_c = {"t": t[keep], **{k: v[keep] for k, v in C.items()}}
    for k in ("p/A", "p/E", "p/line", "w/engine", "w/IN"):
        tol = 0.6 * BAR if k.startswith("p/") else 3.0
        ya, yc = sub_a[k], sub_c[k]
        assert np.max(np.abs(ya - yc)) < tol + 1e-9, (k, np.max(np.abs(ya - yc)))


@pytest.mark.parametrize("model", ["causal", "acausal"])
def test_fig15_poor_fast_fill_gives_a_p_e_peak_the_nominal_run_does_not(
    model, acausal, causal
) -> None:  # type: ignore[no-untyped-def]
    nominal = causal if model == "causal" else acausal[0]
    poor = make_plant(model, FIG15.network, FIG15.inputs).run(FIG15.duration)

    def peak(tr: Trace) -> float:
        sel = (tr["t"] > 3.05) & (tr["t"] < 3.2)  # while E should be at fill pressure
        return float(tr["p/E"][sel].max())

    assert peak(nominal) < 2.5 * BAR
    assert peak(poor) > 5.0 * BAR


def test_causal_lock_step_is_bit_identical() -> None:
    a = make_plant("causal", PAPER.network, PAPER.inputs).run(PAPER.duration)
    b = make_plant("causal", PAPER.network, PAPER.inputs).run(PAPER.duration)
    for k in a:
        assert np.array_equal(a[k], b[k], equal_nan=True), k
