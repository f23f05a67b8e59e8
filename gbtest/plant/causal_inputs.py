"""The causal run's input rows, sampled into one array: tables and constants compiled, any
other signal by its own ``sample``.

Sampling the inputs of a 5 s run with numpy cost about a quarter of the compiled run itself
(each table a dozen passes over 5000 instants, then a copy into rows). Here one compiled pass
a column writes the rows (its kind and its table's segment held across them), each
table with ``Table.sample``'s arithmetic operation for operation, so that the values are the
same bit for bit (tests/unit/plant/test_causal_inputs.py).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from gbtest.signals import Constant, Signal, Table

_TABLE, _CONSTANT, _SAMPLED = 0, 1, 2  # how a column is filled


@njit(inline="always", error_model="numpy")
def _inside(xs: np.ndarray, ys: np.ndarray, j: int, i: int, t: float) -> float:
    """Table j's Table.sample at t in its segment i (x[i] <= t < x[i+1], the segment
    searchsorted gives, between its first and last point): a repeated time is a step (its
    right-hand value). (Indexed in place: a row's view would cost its reference count per
    value.)"""
    y0, y1 = ys[j, i], ys[j, i + 1]
    if y1 == y0 and math.isfinite(y0):  # flat: what follows adds +0.0
        return float(y0 + 0.0)
    dx = xs[j, i + 1] - xs[j, i]
    safe = dx if dx > 0.0 else 1.0
    frac = min(max((t - xs[j, i]) / safe, 0.0), 1.0) * (1.0 if dx > 0.0 else 0.0)
    return float(y0 + (y1 - y0) * frac)


@njit(inline="always", error_model="numpy")
def _table_at(xs: np.ndarray, ys: np.ndarray, j: int, m: int, i: int, t: float) -> float:
    """Table j's Table.sample at t, in segment i inside its points, the end values held."""
    if m == 1 or t < xs[j, 0]:
        return float(ys[j, 0])
    if t >= xs[j, m - 1]:
        return float(ys[j, m - 1])
    return _inside(xs, ys, j, i, t)


@njit(cache=True, error_model="numpy")
def _rows(
    ts: np.ndarray, kind: np.ndarray, npts: np.ndarray, xs: np.ndarray, ys: np.ndarray,
    sampled: np.ndarray, out: np.ndarray,
) -> None:  # fmt: skip
    """out[r, j]: column j at ts[r]; a table's points in xs[j, :npts[j]], ys[j, :npts[j]], a
    constant in ys[j, 0], anything else already in sampled[j]."""
    nrow = ts.shape[0]
    rising = nrow == 0 or ts[0] == ts[0]  # no NaN, each instant at or after the one before
    for r in range(1, nrow):
        rising = rising and ts[r] >= ts[r - 1]
    for j in range(kind.shape[0]):  # a column at a time: its kind and segment in registers
        m = npts[j]
        if kind[j] == _CONSTANT:
            y = ys[j, 0]
            for r in range(nrow):
                out[r, j] = y
        elif kind[j] == _SAMPLED:
            for r in range(nrow):
                out[r, j] = sampled[j, r]
        elif rising and m > 1:
            # before the first point, between the points, from the last on: the ends' tests
            # out of the loop between them (in it they cost that loop three times its time)
            r = 0
            while r < nrow and ts[r] < xs[j, 0]:
                out[r, j] = float(ys[j, 0])
                r += 1
            above = 0  # the table's times <= the instant: at least 1, less than m inside
            while r < nrow and ts[r] < xs[j, m - 1]:
                t = ts[r]
                while xs[j, above] <= t:
                    above += 1
                out[r, j] = _inside(xs, ys, j, above - 1, t)
                r += 1
            while r < nrow:
                out[r, j] = float(ys[j, m - 1])
                r += 1
        else:
            last = max(m - 2, 0)
            for r in range(nrow):
                t = ts[r]
                above = np.searchsorted(xs[j, :m], t, side="right")
                out[r, j] = _table_at(xs, ys, j, m, min(max(above - 1, 0), last), t)


def sample_columns(signals: list[Signal], ts: np.ndarray) -> np.ndarray:
    """Row r, column j: signal j at ts[r] (as its ``sample`` gives it), C-ordered."""
    ts = np.ascontiguousarray(ts, dtype=float)
    ncol = len(signals)
    tables = [s for s in signals if type(s) is Table]  # a subclass may sample otherwise
    width = max([len(s.times) for s in tables] + [1])
    kind = np.full(ncol, _SAMPLED, dtype=np.int64)
    npts = np.ones(ncol, dtype=np.int64)
    xs, ys = np.zeros((ncol, width)), np.zeros((ncol, width))
    others = [j for j, s in enumerate(signals) if type(s) not in (Table, Constant)]
    sampled = np.zeros((ncol, len(ts) if others else 0))
    for j, sig in enumerate(signals):
        if type(sig) is Table:
            kind[j], npts[j] = _TABLE, len(sig.times)
            xs[j, : npts[j]] = np.asarray(sig.times, dtype=float)
            ys[j, : npts[j]] = np.asarray(sig.values, dtype=float)
        elif type(sig) is Constant:
            kind[j] = _CONSTANT
            ys[j, 0] = float(sig.k)
        else:
            sampled[j] = sig.sample(ts)
    out = np.empty((len(ts), ncol))
    _rows(ts, kind, npts, xs, ys, sampled, out)
    return out
