"""Compiling with numba: the component equations inline, the causal kernel cached on disk.

numba's on-disk cache checks only the file of the function it caches, so a kernel built with
``kernel`` is stamped with the files of every equation as well: editing a component
recompiles it.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Callable
from typing import Any

from numba import njit
from numba.core.caching import (
    CacheImpl,
    InTreeCacheLocator,
    UserProvidedCacheLocator,
    UserWideCacheLocator,
)
from numba.core.errors import NumbaIRAssumptionWarning
from numba.extending import register_jitable

from gbtest.equations import EQUATIONS, SOURCES

# numba's SSA self-check flags the loop variables of an equation inlined into an inlined
# function (numba issue 7802: a pedantic warning). Each equation compiled is held bit for bit
# to its Python run (tests/unit/plant/test_equations.py), and the kernel's traces matched the
# kernel written without equations bit for bit when they were introduced, so the warning says
# nothing a user could act on.
warnings.filterwarnings("ignore", category=NumbaIRAssumptionWarning)

_registered: set[Callable[..., Any]] = set()


def register_equations() -> None:
    """Make every equation marked so far callable from compiled code, inlined."""
    for fn in EQUATIONS:
        if fn not in _registered:
            register_jitable(inline="always", error_model="numpy")(fn)
            _registered.add(fn)


class _EquationStamp:
    """A kernel's cache stamped with every equation file besides its own (and the files it
    names in ``__gbtest_sources__``: code it compiles from another module)."""

    _extra: tuple[str, ...] = ()

    @classmethod
    def from_function(cls, py_func: Any, py_file: str) -> Any:
        if not getattr(py_func, "_gbtest_kernel", False):
            return None
        locator = super().from_function(py_func, py_file)  # type: ignore[misc]
        if locator is not None:
            locator._extra = tuple(getattr(py_func, "__gbtest_sources__", ()))
        return locator

    def get_source_stamp(self) -> Any:
        own = super().get_source_stamp()  # type: ignore[misc]
        deps = []
        for path in sorted({*SOURCES, *self._extra}):
            st = os.stat(path)
            deps.append((path, st.st_mtime, st.st_size))
        return (own, tuple(deps))


class _UserDirLocator(_EquationStamp, UserProvidedCacheLocator):
    """In NUMBA_CACHE_DIR when it is set."""


class _InTreeLocator(_EquationStamp, InTreeCacheLocator):
    """Else in the __pycache__ beside the kernel."""


class _UserWideLocator(_EquationStamp, UserWideCacheLocator):
    """Else, where that cannot be written (a read-only install, say on a remote sweep worker),
    in the user's cache directory: stamped as well, so that an edited equation is not loaded
    stale from there."""


# numba tries them in this order, then its own
for _locator in (_UserWideLocator, _InTreeLocator, _UserDirLocator):
    if _locator not in CacheImpl._locator_classes:
        CacheImpl._locator_classes.insert(0, _locator)


def kernel(fn: Callable[..., Any]) -> Any:
    """Compile fn as a kernel (cached on disk, rebuilt when it or any equation changes); the
    equations it calls must be marked (imported) before it."""
    register_equations()
    fn._gbtest_kernel = True  # type: ignore[attr-defined]
    return njit(cache=True, error_model="numpy")(fn)
