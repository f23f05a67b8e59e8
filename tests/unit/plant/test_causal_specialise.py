"""The causal kernel compiled for its gearbox (causal_specialise): one build per structure,
shared by every variant of that gearbox, never run on another gearbox's arrays."""

from __future__ import annotations

import numpy as np
import pytest
from support import ROOT

from gbtest.errors import SimulationError
from gbtest.plant import causal_layout as L
from gbtest.plant import causal_specialise, flat
from gbtest.plant.causal import CausalPlant
from gbtest.plant.causal_kernel import kernel_for
from gbtest.plant.causal_pack import REPACKED
from gbtest.scenario.load import load_scenario

PAPER = load_scenario(ROOT / "scenarios" / "paper_n12.toml")
SIMPSON = load_scenario(ROOT / "tests" / "fixtures" / "simpson3" / "upshift_1_2.toml")


def test_the_fixed_tables_are_what_no_fault_repacks_and_read_only() -> None:
    assert not set(L.FIXED_ARRAYS) & set(REPACKED)
    pk = CausalPlant(PAPER.network, PAPER.inputs).packed
    for name, compiled in zip(L.FIXED_ARRAYS, pk.structure.fixed, strict=True):
        assert not pk.arrays[name].flags.writeable, name
        assert np.array_equal(pk.arrays[name], compiled), name
    n, nf, ncyl, nnode, nmv, ne, nc = pk.structure.sizes
    assert (n, nf, nc) == (pk.net.n, len(pk.net.friction), pk.nc)
    assert (ncyl, nnode, nmv, ne) == (len(pk.circuit.cylinders), len(pk.nodes),
                                      len(pk.circuit.routing.mvs), len(pk.circuit.eds))  # fmt: skip


def test_variants_of_one_gearbox_share_its_kernel_and_another_gearbox_has_its_own() -> None:
    a = CausalPlant(PAPER.network, PAPER.inputs)
    cold = CausalPlant(PAPER.network, PAPER.inputs, oil_temp_c=-10.0)
    cold.set_fault("mu_factor", "A", 0.5)  # re-packs element A's rows
    other = CausalPlant(SIMPSON.network, SIMPSON.inputs)
    assert a.packed.structure.digest == cold.packed.structure.digest
    assert kernel_for(a.packed.structure) is kernel_for(cold.packed.structure)
    assert other.packed.structure.digest != a.packed.structure.digest
    # numba names the cache files by the build's name, which carries the digest; the cache
    # is stamped with the files whose code or constants the build compiles in
    built = kernel_for(a.packed.structure).py_func
    assert a.packed.structure.digest in built.__qualname__
    assert {causal_specialise.__file__, L.__file__, flat.__file__} <= set(built.__gbtest_sources__)


def test_a_kernel_refuses_another_gearboxs_arrays() -> None:
    plant = CausalPlant(SIMPSON.network, SIMPSON.inputs)
    paper = CausalPlant(PAPER.network, PAPER.inputs)
    before = plant.w.copy()
    plant._run_steps = paper._run_steps  # the 5HP24's kernel on the Simpson set's arrays
    with pytest.raises(SimulationError, match="not this gearbox's"):
        plant.run(0.01)
    assert np.array_equal(plant.w, before) and plant.step_index == 0
