"""Component equations written once, run by both plant formulations.

A component keeps its equations beside its parameters as small functions of plain numbers and
sequences, marked ``@equation``. The acausal formulation calls them as the Python functions
they are (on lists); the causal kernel calls the same names on packed arrays, and numba
compiles them inline into its step (``gbtest/plant/jit.py`` registers every equation marked
here before it compiles a kernel). One source text, one IEEE arithmetic: the two formulations
cannot drift apart in a component's equations, only in how they connect them.

Marking an equation imports nothing: the components, and every command that only reads
them (``gbtest --help``, ``check``), start without numba.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

Fn = TypeVar("Fn", bound=Callable[..., Any])
Values = Sequence[float] | NDArray[np.float64]  # a table: a list in Python, an array compiled

EQUATIONS: list[Callable[..., Any]] = []  # in the order they were marked
SOURCES: set[str] = set()  # the files that hold equations


def equation(fn: Fn) -> Fn:
    """Mark fn as a component equation: plain Python here, compiled inline into kernels."""
    EQUATIONS.append(fn)
    SOURCES.add(os.path.abspath(fn.__code__.co_filename))
    return fn


@equation
def interp(xs: Values, ys: Values, n: int, x: float) -> tuple[float, float]:
    """Piecewise-linear y(x) through the first n points (x increasing), the end values held
    outside, and its slope dy/dx (0 where held)."""
    if x <= xs[0]:
        return ys[0], 0.0
    if x >= xs[n - 1]:
        return ys[n - 1], 0.0
    lo, hi = 0, n - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if xs[mid] <= x:
            lo = mid
        else:
            hi = mid
    s = (ys[hi] - ys[lo]) / (xs[hi] - xs[lo])
    return ys[lo] + s * (x - xs[lo]), s
