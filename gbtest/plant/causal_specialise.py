"""The causal kernel compiled for one gearbox's structure.

The step's loops run over the gearbox's shafts, elements, cylinders, nodes, valves and EDS, and
it reads which shaft, node or channel each part connects to from integer tables. Taken from the
arrays at run time, every bound and index is a load and every loop a counted loop the compiler
cannot unroll. Compiled in (the sizes, and the integer tables no fault re-packs,
``L.FIXED_ARRAYS``), they are constants the compiler can fold and unroll loops over: the
same arithmetic in the same order (the results bit for bit the same), measured about a fifth
less time a step (docs/performance.md, "The kernel compiled for its gearbox").

``specialise`` compiles the kernel's code once per structure, as numba compiles a function
whose globals it reads at compile time: a twin of the step's code with the structure bound to
its globals (``SIZES``, ``FIXED``). It is cached on disk under a name carrying the structure's
digest, so a gearbox compiles once (about a minute) and loads after; every variant of a sweep,
every fault and calibration of the same gearbox, shares it.
"""

from __future__ import annotations

import hashlib
import types
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit

from gbtest.plant import causal_layout as L
from gbtest.plant.jit import kernel


@dataclass(frozen=True, eq=False)  # arrays: compared by their digest, not by ==
class Structure:
    """What the kernel is compiled for: the sizes (``L.SIZES``' order) and the fixed integer
    tables (``L.FIXED_ARRAYS``' order, read-only), and a digest of both."""

    sizes: tuple[int, ...]
    fixed: tuple[np.ndarray, ...]
    digest: str


def structure_of(arrays: Mapping[str, np.ndarray], nnode: int, nc: int) -> Structure:
    """The structure of packed arrays (causal_pack's, by name) with nnode pressure nodes and
    nc constraints."""
    sizes = (
        arrays["A_all"].shape[1], arrays["fint"].shape[0], arrays["cyl_r"].shape[0], nnode,
        arrays["mv_r"].shape[0], arrays["eds_r"].shape[0], nc,
    )  # fmt: skip
    fixed = tuple(np.array(arrays[name], dtype=np.int64) for name in L.FIXED_ARRAYS)
    h = hashlib.sha256(repr(sizes).encode())
    for a in fixed:
        a.flags.writeable = False
        h.update(repr(a.shape).encode())
        h.update(a.tobytes())
    return Structure(sizes, fixed, h.hexdigest()[:16])


def twin(fn: Callable[..., Any], name: str, bound: Mapping[str, Any]) -> types.FunctionType:
    """fn's code with these globals bound instead of its module's (numba reads a global when
    it compiles, as a constant), under this name."""
    py = getattr(fn, "py_func", fn)
    made = types.FunctionType(py.__code__, dict(py.__globals__, **bound), name, py.__defaults__)
    made.__qualname__ = name  # numba names its cache files by it
    made.__gbtest_sources__ = getattr(py, "__gbtest_sources__", ())  # type: ignore[attr-defined]
    return made


_BUILT: dict[tuple[str, str], Any] = {}


def specialise(
    entry: Callable[..., Any],
    steps: Callable[..., Any],
    structure: Structure,
    bound: Mapping[str, Any] | None = None,
) -> Any:
    """entry (a function that calls ``_steps``), compiled as a kernel (cached on disk, named
    by entry's name and the structure's digest) with ``_steps`` a twin of steps for this
    structure; ``bound``: globals of that twin besides the structure's (the profile's
    clock). Built once per process."""
    key = (f"{entry.__module__}.{entry.__qualname__}", structure.digest)
    if key not in _BUILT:
        suffix = f"_{structure.digest}"
        names = {"SIZES": structure.sizes, "FIXED": structure.fixed, **(bound or {})}
        step = njit(error_model="numpy")(twin(steps, f"{steps.__name__}{suffix}", names))
        run = twin(entry, f"{entry.__name__}{suffix}", {"_steps": step})
        # the structure's order is this file's: its cache is stamped with it as well
        run.__gbtest_sources__ = (*run.__gbtest_sources__, __file__)  # type: ignore[attr-defined]
        _BUILT[key] = kernel(run)
    return _BUILT[key]
