"""Component equations written once, run by both plant formulations.

A component keeps its equations beside its parameters as small functions of plain numbers and
sequences, marked ``@equation``. The acausal formulation calls them as the Python functions
they are (on lists); the causal kernel calls the same names on packed arrays, and numba
compiles them inline into its step (``register_jitable``). One source text, one IEEE
arithmetic: the two formulations cannot drift apart in a component's equations, only in how
they connect them.

numba's on-disk cache checks only the file of the function it caches, so a kernel built with
``kernel`` also checks the files of every equation: editing a component recompiles it.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

import numpy as np
from numba import njit
from numba.core.caching import CacheImpl, InTreeCacheLocator, UserProvidedCacheLocator
from numba.core.errors import NumbaIRAssumptionWarning
from numba.extending import register_jitable
from numpy.typing import NDArray

Fn = TypeVar("Fn", bound=Callable[..., Any])
Values = Sequence[float] | NDArray[np.float64]  # a table: a list in Python, an array compiled

# numba's SSA self-check flags the loop variables of an equation inlined into an inlined
# function (numba issue 7802: a pedantic warning). Each equation compiled is held bit for bit
# to its Python run (tests/unit/plant/test_equations.py), and the kernel's traces matched the
# kernel written without equations bit for bit when they were introduced, so the warning says
# nothing a user could act on.
warnings.filterwarnings("ignore", category=NumbaIRAssumptionWarning)

_SOURCES: set[str] = set()  # the files that hold equations


def equation(fn: Fn) -> Fn:
    """Mark fn as a component equation: plain Python here, compiled inline into kernels."""
    register_jitable(inline="always", error_model="numpy")(fn)
    _SOURCES.add(os.path.abspath(fn.__code__.co_filename))
    return fn


class _EquationStamp:
    """A kernel's cache stamped with every equation file besides its own."""

    @classmethod
    def from_function(cls, py_func: Any, py_file: str) -> Any:
        if not getattr(py_func, "_gbtest_kernel", False):
            return None
        return super().from_function(py_func, py_file)  # type: ignore[misc]

    def get_source_stamp(self) -> Any:
        own = super().get_source_stamp()  # type: ignore[misc]
        deps = []
        for path in sorted(_SOURCES):
            st = os.stat(path)
            deps.append((path, st.st_mtime, st.st_size))
        return (own, tuple(deps))


class _UserDirLocator(_EquationStamp, UserProvidedCacheLocator):
    """In NUMBA_CACHE_DIR when it is set."""


class _InTreeLocator(_EquationStamp, InTreeCacheLocator):
    """Else in the __pycache__ beside the kernel."""


for _locator in (_InTreeLocator, _UserDirLocator):  # numba tries them in this order
    if _locator not in CacheImpl._locator_classes:
        CacheImpl._locator_classes.insert(0, _locator)


def kernel(fn: Callable[..., None]) -> Any:
    """Compile fn as a kernel (cached on disk, rebuilt when it or any equation changes)."""
    fn._gbtest_kernel = True  # type: ignore[attr-defined]
    return njit(cache=True, error_model="numpy")(fn)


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
