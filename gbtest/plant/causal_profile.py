"""The causal step's cost by part: the kernel's own loop, built a second time with a clock.

``causal_kernel._steps`` ticks ``_tick(clock, L.PART_*)`` at the end of every part of a step;
there the tick compiles to nothing. Here the same code object is compiled with a tick that
reads the CPU's time-stamp counter (LLVM's ``readcyclecounter``, ``rdtsc`` on x86) and charges
the counts since the last tick to its part. The production kernel is not touched: the profile
is a separate build, run on its own plant. What it measures and its limits are in
docs/performance.md ("The causal step by part").
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from llvmlite import ir  # type: ignore[import-untyped]
from numba import njit
from numba import types as nbtypes
from numba.core import cgutils
from numba.extending import intrinsic

from gbtest.plant import causal_kernel, flat
from gbtest.plant import causal_layout as L
from gbtest.plant.causal import CausalPlant
from gbtest.plant.causal_pack import sample_inputs
from gbtest.plant.causal_specialise import Structure, specialise
from gbtest.signals import Signal


def _read_counter(typingctx: Any) -> Any:
    """The CPU's cycle counter (a constant-rate clock on current x86: the time-stamp counter)."""
    sig = nbtypes.int64()

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        fnty = ir.FunctionType(ir.IntType(64), [])
        fn = cgutils.get_or_insert_function(  # type: ignore[no-untyped-call]
            builder.module, fnty, "llvm.readcyclecounter"
        )
        return builder.call(fn, [])

    return sig, codegen


_counter: Any = intrinsic(_read_counter)


# Counts between two ticks beyond which the interval held more than the step's own work (the
# process was switched out, or an interrupt ran): left out of the part's figure. A part takes
# well under a microsecond; a time slice lost to another process on a shared machine,
# milliseconds. (1e5 counts: 40 µs at the 2.5 GHz of this machine's counter.)
DISTURBED = 100_000


@njit(inline="always")
def _clocked_tick(clock: np.ndarray, part: int) -> None:
    """clock[0, part]: the counts charged to the part, clock[1, part]: its ticks counted,
    clock[2, part]: all its ticks (the disturbed ones too)."""
    now: int = _counter()
    d = now - clock[0, L.PART_LAST]
    if d < DISTURBED:
        clock[0, part] += d
        clock[1, part] += 1
    clock[2, part] += 1
    clock[0, L.PART_LAST] = now


# the kernel's step code; clocked_for compiles _run_clocked with a twin of it bound here
_steps: Any = causal_kernel._steps


def _run_clocked(
    nsteps: int, h: float, step0: int, fstate: np.ndarray, istate: np.ndarray, ops: np.ndarray,
    fmodel: np.ndarray, imodel: np.ndarray, table: np.ndarray, inputs: np.ndarray, pl2: float,
    out: np.ndarray, out_stride: int, out_phase: int, status: np.ndarray, frozen: bool,
    clock: np.ndarray,
) -> None:  # fmt: skip
    """The kernel's entry with the clock (``clock[:, L.PART_*]``: counts and ticks of each
    part); its ``_steps`` is bound to the kernel's, with the clocked tick (``clocked_for``)."""
    _steps(
        nsteps, h, step0, *causal_kernel._views(fstate, istate, ops, fmodel, imodel, table),
        inputs, pl2, out, out_stride, out_phase, status, frozen, clock,
    )  # fmt: skip


# cached as the production kernel is, stamped with the kernel's files as well as its own
_run_clocked.__gbtest_sources__ = (causal_kernel.__file__, flat.__file__, L.__file__)  # type: ignore[attr-defined]


def clocked_for(structure: Structure) -> Any:
    """The kernel's step, compiled for this structure with the clocked tick for ``_tick``."""
    return specialise(_run_clocked, causal_kernel._steps, structure, {"_tick": _clocked_tick})


def _ticks_py(n: int, clock: np.ndarray) -> None:
    for _ in range(n):
        _clocked_tick(clock, 0)


_ticks: Any = njit(_ticks_py)


def tick_cost(n: int = 200_000) -> float:
    """Counts one tick itself takes, back to back (an upper bound of what each part's figure
    carries besides its own work: in the step, the counter's read overlaps other work)."""
    clock = np.zeros((3, L.PART_WIDTH), dtype=np.int64)
    _ticks(1, clock)
    clock[:] = 0
    clock[0, L.PART_LAST] = _now()
    _ticks(n, clock)
    return float(clock[0, 0]) / max(int(clock[1, 0]), 1)


def _now_py() -> int:
    return int(_counter())


_now: Any = njit(_now_py)


def counts_per_second(wait_s: float = 0.05) -> float:
    """The counter's rate, against the wall clock."""
    a, t0 = _now(), time.perf_counter()
    time.sleep(wait_s)
    b, t1 = _now(), time.perf_counter()
    return float(b - a) / (t1 - t0)


def clocked_rows(plant: CausalPlant, t_end: float) -> tuple[np.ndarray, np.ndarray]:
    """Run a fresh plant open loop to t_end with the clocked build, recording every step (its
    inputs as ``run`` samples them; no fault switches): the recorded rows and the clock
    (counts and ticks per part, as _clocked_tick keeps them)."""
    pk = plant.packed
    nsteps = round(t_end / plant.h)
    inputs = sample_inputs(plant.act, plant.signals, plant.h * np.arange(nsteps))
    out = np.zeros((nsteps, plant.nout))
    clock = np.zeros((3, L.PART_WIDTH), dtype=np.int64)
    clock[0, L.PART_LAST] = _now()
    status = np.zeros(L.STATUS_WIDTH, dtype=np.int64)
    clocked_for(pk.structure)(
        nsteps, plant.h, plant.step_index, *plant.buffers, inputs, pk.pl2, out, 1, 0, status,
        False, clock,
    )  # fmt: skip
    return out, clock


def profile_run(plant: CausalPlant, t_end: float) -> dict[str, float]:
    """clocked_rows' clock as µs per step of each part (the mean of its undisturbed
    intervals less a tick's own cost, times its ticks per step), of the whole clocked step
    and of one tick."""
    nsteps = round(t_end / plant.h)
    _, clock = clocked_rows(plant, t_end)
    rate, tick = counts_per_second(), tick_cost()
    us = {}
    total = 0.0
    for k, name in enumerate(L.PART_NAMES):
        counted = max(int(clock[1, k]), 1)
        mean = float(clock[0, k]) / counted  # counts per tick
        per_step = float(clock[2, k]) / nsteps  # ticks per step
        total += mean * per_step
        us[name] = max(mean - tick, 0.0) * per_step / rate * 1e6
    us["clocked_total"] = total / rate * 1e6
    us["tick"] = tick / rate * 1e6
    us["disturbed_share"] = 1.0 - float(clock[1, : L.PART_LAST].sum()) / float(
        max(clock[2, : L.PART_LAST].sum(), 1)
    )
    return us


def profile_parts(
    circuit: str | Path, inputs: Mapping[str, Signal], t_end: float, repeats: int
) -> dict[str, float]:
    """profile_run's figures, the median of this many runs of fresh plants."""
    runs = [profile_run(CausalPlant(circuit, inputs), t_end) for _ in range(repeats)]
    return {k: statistics.median(r[k] for r in runs) for k in runs[0]}
