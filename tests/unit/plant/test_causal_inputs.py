"""The causal run's compiled input sampling (causal_inputs) against each signal's own
``sample``, bit for bit: tables with steps, flat and sloped segments, instants before,
between, on and after their points, rising or not."""

from __future__ import annotations

import numpy as np
import pytest

from gbtest.plant.causal_inputs import sample_columns
from gbtest.signals import Constant, Ramp, Signal, Table


def _bits(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a).view(np.int64)  # -0.0 and 0.0 apart


TABLES = [
    Table([0.0, 1.0, 1.0, 1.15, 1.15, 1.45, 2.05], [0.9, 0.9, 0.776, 0.776, 0.808, 0.808, 0.1]),
    Table([0.0, 1.5, 1.5, 10.0], [0.0, 0.0, 0.3, 0.3]),
    Table([0.5], [-0.0]),
    Table([0.0, 0.3, 0.3, 0.7], [-0.0, -0.0, 2.0, -1.0]),
    Table([0.2, 0.2, 0.2, 0.9], [1.0, 5.0, 3.0, 3.0]),
]


@pytest.mark.parametrize("order", ["grid", "shuffled", "on_points"])
def test_compiled_sampling_is_each_signals_own_bit_for_bit(order: str) -> None:
    rng = np.random.default_rng(7)
    if order == "grid":
        ts = 1e-3 * np.arange(3000) - 0.25
    elif order == "shuffled":
        ts = rng.uniform(-0.5, 3.0, 2000)  # not rising: each instant searched afresh
    else:
        ts = np.repeat(sorted({t for tab in TABLES for t in tab.times}), 3)
    sigs: list[Signal] = [*TABLES, Constant(1e9), Constant(0), Ramp(2.0, 0.5, 0.1, 0.3)]
    got = sample_columns(sigs, ts)
    want = np.column_stack([s.sample(ts) for s in sigs])
    assert got.flags.c_contiguous and got.shape == want.shape
    assert np.array_equal(_bits(got), _bits(want))
