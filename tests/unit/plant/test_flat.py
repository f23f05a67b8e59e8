"""The kernel's arrays as views into a few buffers (gbtest.plant.flat): the buffers hold the
values, the views write through, and the kernel's own views (causal_kernel._views) are the
plant's arrays, name for name, in dtype and shape."""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit
from support import ROOT

from gbtest.plant import causal_layout as L
from gbtest.plant.causal import CausalPlant
from gbtest.plant.causal_kernel import _views
from gbtest.plant.flat import flatten, view1, view2, view3
from gbtest.scenario.load import load_scenario


@njit
def _take(buf: np.ndarray, table: np.ndarray) -> tuple:  # type: ignore[type-arg]
    return view1(buf, table, 0), view2(buf, table, 1), view3(buf, table, 2)


def test_flatten_keeps_values_shapes_and_writes_through() -> None:
    rng = np.random.default_rng(1)
    arrays = [rng.normal(size=5), np.arange(6, dtype=np.int64).reshape(2, 3),
              rng.normal(size=(3, 0)), rng.normal(size=(2, 3, 4))]  # fmt: skip
    fl = flatten(arrays)
    assert fl.floats.size == 5 + 0 + 24 and fl.ints.size == 6
    for a, v in zip(arrays, fl.views, strict=True):
        assert v.dtype == a.dtype and v.shape == a.shape and np.array_equal(v, a)
        assert np.shares_memory(v, fl.floats if a.dtype == np.float64 else fl.ints) or a.size == 0
    fl.views[3][1, 2, 3] = 7.5  # written through the view, seen by the compiled one
    got = _take(fl.floats, fl.table[[0, 2, 3]])  # the float arrays of 1, 2 and 3 dimensions
    assert np.array_equal(got[0], arrays[0]) and got[1].shape == (3, 0)
    assert got[2][1, 2, 3] == 7.5 and np.array_equal(got[2], fl.views[3])
    with pytest.raises(TypeError, match="array 0"):
        flatten([np.zeros(3, dtype=np.float32)])


def test_the_kernels_views_are_the_plants_arrays() -> None:
    sc = load_scenario(ROOT / "scenarios" / "paper_n12.toml")
    p = CausalPlant(sc.network, sc.inputs)
    fstate, istate, ops, fmodel, imodel, table = p.buffers
    got = _views(fstate, istate, ops, fmodel, imodel, table)
    want = [getattr(p, name) for name in L.STATE_ARRAYS]
    # the fixed integer tables are compiled in (causal_specialise), not taken as views
    taken = [name for name in L.KERNEL_ARRAYS if name not in L.FIXED_ARRAYS]
    want += [p.packed.arrays[name] for name in (*L.OPS_ARRAYS, *taken)]
    assert len(got) == len(want)
    for name, g, w in zip((*L.STATE_ARRAYS, *L.OPS_ARRAYS, *taken), got, want,
                          strict=True):  # fmt: skip
        assert g.dtype == w.dtype and g.shape == w.shape, name
        assert np.array_equal(g, w, equal_nan=True), name
        assert np.shares_memory(g, w) or w.size == 0, name  # the very memory, not a copy
