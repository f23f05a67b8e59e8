"""Arrays held in one buffer per dtype, for a compiled call that takes them as a few arguments.

numba unboxes every array argument of a call (its type looked up, a memory record made): the
causal kernel took 41 arrays, about 10 µs a call before its first step, more than the ten
steps of a closed-loop cycle. Held as views into one float64 and one int64 buffer with a table
of where each sits, they cross as three arrays; the kernel takes its views again (``view1``,
``view2``, ``view3``), which costs a few nanoseconds each. The views are what the Python side
keeps and writes (a fault's re-packed row, a rolling start's speeds): the buffers see it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit

# a table row: where the array starts in its dtype's buffer, then its shape padded with 1s
T_OFFSET, T_D0, T_D1, T_D2, T_WIDTH = 0, 1, 2, 3, 4


@dataclass(frozen=True)
class Flat:
    """Arrays copied into a float64 and an int64 buffer; ``views[k]`` is array k (its dtype's
    buffer, its shape), ``table[k]`` says where (``T_*`` columns)."""

    floats: np.ndarray
    ints: np.ndarray
    table: np.ndarray
    views: tuple[np.ndarray, ...]


def flatten(arrays: Sequence[np.ndarray]) -> Flat:
    """The arrays (float64 or int64, 1 to 3 dimensions) in one buffer per dtype, in order."""
    sizes = {np.dtype(np.float64): 0, np.dtype(np.int64): 0}
    table = np.zeros((len(arrays), T_WIDTH), dtype=np.int64)
    for k, a in enumerate(arrays):
        if a.dtype not in sizes or not 1 <= a.ndim <= 3:
            raise TypeError(
                f"array {k}: float64 or int64 of 1 to 3 dimensions, not {a.dtype} {a.shape}"
            )
        table[k, T_OFFSET] = sizes[a.dtype]
        table[k, T_D0 : T_D0 + 3] = (*a.shape, 1, 1)[:3]
        sizes[a.dtype] += a.size
    floats = np.empty(sizes[np.dtype(np.float64)])
    ints = np.empty(sizes[np.dtype(np.int64)], dtype=np.int64)
    views = []
    for k, a in enumerate(arrays):
        buf = floats if a.dtype == np.float64 else ints
        o = int(table[k, T_OFFSET])
        v = buf[o : o + a.size].reshape(a.shape)
        v[...] = a
        views.append(v)
    return Flat(floats, ints, table, tuple(views))


@njit(inline="always")
def view1(buf: np.ndarray, table: np.ndarray, k: int) -> np.ndarray:
    o = table[k, T_OFFSET]
    return buf[o : o + table[k, T_D0]]


@njit(inline="always")
def view2(buf: np.ndarray, table: np.ndarray, k: int) -> np.ndarray:
    o, d0, d1 = table[k, T_OFFSET], table[k, T_D0], table[k, T_D1]
    return buf[o : o + d0 * d1].reshape((d0, d1))


@njit(inline="always")
def view3(buf: np.ndarray, table: np.ndarray, k: int) -> np.ndarray:
    o, d0, d1, d2 = table[k, T_OFFSET], table[k, T_D0], table[k, T_D1], table[k, T_D2]
    return buf[o : o + d0 * d1 * d2].reshape((d0, d1, d2))
