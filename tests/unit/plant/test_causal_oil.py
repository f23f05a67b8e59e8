"""The causal kernel's copy of what the oil's temperature changes (causal_kernel._follow_oil)
against the rule itself (hydraulics.thermal.set_oil_temperature), bit for bit."""

from __future__ import annotations

import numpy as np
from support import REFERENCE

from gbtest.bench import oil as experiments
from gbtest.plant import causal_layout as L
from gbtest.plant.causal import CausalPlant
from gbtest.plant.models import make_plant

CIRCUIT = REFERENCE / "hydraulics" / "zf5hp24.toml"


def test_the_causal_kernel_sets_what_the_temperature_changes_as_python_does() -> None:
    """After a cold stall (the oil warms by several kelvin), every packed value that follows
    the temperature is what set_oil_temperature gives at the temperature the kernel last set
    them for, bit for bit: the kernel's copy of the rule is the rule."""
    tr, plant = experiments.first_gear_stall("causal", str(CIRCUIT), -20.0, 2.0)
    assert isinstance(plant, CausalPlant)
    applied = float(plant.oil[L.OIL_APPLIED])
    assert applied > -18.0 and abs(tr["T/oil"][-1] - applied) <= 0.011
    fresh = make_plant("causal", CIRCUIT, {}, "fresh", oil_temp_c=applied)
    assert isinstance(fresh, CausalPlant)
    run, want = plant.packed.arrays, fresh.packed.arrays
    for key, cols in (
        ("cyl_r", [L.CYL_LEAK, L.CYL_R_LAM]),
        ("pump_r", [L.PUMP_LEAKAGE]),
        ("freal", [L.FR_DRAG, L.FR_DRAG_MAX, L.FR_MU_K]),
    ):
        got, ref = run[key][..., cols], want[key][..., cols]
        assert np.array_equal(got, ref), (key, got, ref)
    assert not np.array_equal(run["freal"][..., L.FR_MU_K], np.ones(len(plant.net.friction)))
