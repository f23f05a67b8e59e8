"""The causal line regulator's droop: the steady pressure at which the spill edge passes a
flow, against the acausal reference's own edge and orifice law (solved the other way). The
two formulations' line pressures: tests/integration/test_vehicle.py."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq
from support import REFERENCE

from gbtest.hydraulics.acausal import edge
from gbtest.hydraulics.circuit import EDGE_SMOOTHING, load_circuit, regulator_droop

CIRCUIT = load_circuit(REFERENCE / "hydraulics" / "zf5hp24.toml")
REG = CIRCUIT.regulators[0]
OIL = CIRCUIT.oil
K_SPILL = OIL.discharge_coefficient * REG.area_max * np.sqrt(2.0 / OIL.density)


@pytest.mark.parametrize("p_set", [5e5, 9.4e5, 16e5])
@pytest.mark.parametrize("share", [0.02, 0.2, 0.45, 0.9])
def test_the_droop_is_where_the_acausal_spill_edge_passes_the_flow(
    p_set: float, share: float
) -> None:
    """q = orifice(A_max·edge(0.5 + (p − p_set)/band), p): the pressure that passes a flow
    of share × the half-open edge's, found by root finding on the reference's law."""
    q = share * K_SPILL * np.sqrt(p_set)

    def spill(p: float) -> float:
        s, _ = edge(0.5 + (p - p_set) / REG.band)
        return OIL.orifice(REG.area_max * s, p)[0] - q

    exact = brentq(spill, 1e3, p_set + REG.band, xtol=1e-6)
    got = regulator_droop(p_set, q, 0.0, 0.0, K_SPILL, REG.band, EDGE_SMOOTHING)
    assert got == pytest.approx(exact, abs=20.0)  # Pa: 0.2 mbar
    assert (got < p_set) == (share < 0.5)  # below the set point while it spills little


def test_the_droop_takes_the_spill_at_the_pressure_it_finds() -> None:
    """With what the node takes rising with the pressure (drains, leakage), the spill and the
    pressure are found together: the result passes q_pump less what leaves at it."""
    p_set, q_pump, a, k_d = 9.4e5, 3e-4, 2e-11, 1e-7
    got = regulator_droop(p_set, q_pump, a, k_d, K_SPILL, REG.band, EDGE_SMOOTHING)
    q_spill = q_pump - a * got - k_d * np.sqrt(got)
    s, _ = edge(0.5 + (got - p_set) / REG.band)
    assert OIL.orifice(REG.area_max * s, got)[0] == pytest.approx(q_spill, rel=1e-4)
