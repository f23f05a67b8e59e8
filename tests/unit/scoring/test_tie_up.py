"""The tie-up KPI counts clamped packs fighting each other, not the drag of an open pack:
in oil at -20 °C the open brake F drags with about 20 N·m during the 1->2, its piston on
its back stop."""

from __future__ import annotations

import numpy as np
from support import ROOT

from gbtest.hydraulics.circuit import load_circuit
from gbtest.mechanics.loader import load_network
from gbtest.run.runner import run_scenario
from gbtest.scoring.expectations import settings, tie_ups
from gbtest.session.matrix import load_variants


def test_an_open_pack_s_drag_in_cold_oil_is_no_tie_up() -> None:
    variants, _ = load_variants(ROOT / "scenarios" / "cold_oil_sweep.toml")
    cold = next(v.scenario for v in variants if v.scenario.oil_temp_c == -20.0)
    res = run_scenario(cold)
    tr, net = res.trace, load_network(load_circuit(res.scenario.network).mechanics)
    t, tau_f, x_f = tr["t"], tr["tau/F"], tr["x/F"]
    open_drag = (np.abs(tau_f) > settings()["tie_up"]["torque_nm"]) & (x_f <= 0.0)
    assert open_drag.sum() * float(t[1] - t[0]) > 0.35  # the case is there, for long enough
    assert tie_ups(tr, net) == []
    # the same torques with F's pack clamped: A, E and F fight, a tie-up
    clamped = dict(tr)
    clamped["x/F"] = np.where(open_drag, 2.1e-3, x_f)
    (found,) = tie_ups(clamped, net)
    assert found[2] == "A+E+F" and found[1] > settings()["tie_up"]["max_s"]
