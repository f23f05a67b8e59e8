"""How far one trace strays from another, signal by signal, with tolerance tubes.

The tube follows the cross-check tools of the Modelica/FMI world (csv-compare's funnel, FMPy's
`validate_signal`): at each time t it spans the min and max of the reference over
[t - time_tol, t + time_tol], widened by a value tolerance. The time tolerance lets an edge arrive
a little early or late without failing, which no value band alone can do.

Both traces are first resampled onto one uniform grid over the span they share, so the tube is a
sliding min/max on that grid and `time_tol` acts in whole grid steps (rounded down): pass `dt` at
most `time_tol` when the time tolerance matters.

NaN samples (e.g. `gear/actual` while shifting) are compared, not propagated: where both traces are
NaN they agree; where only one is, the sample is outside the tube; rms and max are taken over the
samples where both are finite.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
import scipy

from gbtest.errors import InputError
from gbtest.schema import Json

Trace = dict[str, np.ndarray]
Array = npt.NDArray[np.float64]

DEFAULT_REL_TOL = 0.01  # value tolerance of a signal not given one: this share of the ref's range
MAX_GRID = 50_000_000  # samples; beyond this a mistyped dt would exhaust memory


@dataclass
class SignalDeviation:
    """Deviation of one signal (other - reference) over the compared span."""

    rms: float
    max: float  # max |deviation|
    t_max: float  # s, where it occurs
    window: tuple[float, float]  # s, around t_max while |deviation| > max / 2
    tube_ok: bool
    violations: list[tuple[float, float]] = field(default_factory=list)  # s, outside the tube
    tol: float = 0.0  # value tolerance actually applied (signal units), for the report

    def to_json(self) -> Json:
        return {
            "rms": self.rms,
            "max": self.max,
            "t_max": self.t_max,
            "window": [self.window[0], self.window[1]],
            "tube_ok": self.tube_ok,
            "violations": [[a, b] for a, b in self.violations],
            "tol": self.tol,
        }


def align(
    a: Trace, b: Trace, dt: float | None = None, *, labels: tuple[str, str] = ("a", "b")
) -> tuple[Array, Trace, Trace]:
    """Both traces, every signal, linearly resampled onto one grid over their common span.

    The grid step is `dt`, or by default the finer of the two median sample intervals; it is
    shrunk slightly, if needed, so the grid ends exactly at the end of the common span.
    """
    ta, tb = _time(a, labels[0]), _time(b, labels[1])
    t = _grid(ta, tb, dt, labels)
    return t, _resample(a, ta, t, labels[0]), _resample(b, tb, t, labels[1])


def tube(t: Array, y_ref: Array, value_tol: float, time_tol: float = 0.0) -> tuple[Array, Array]:
    """Lower and upper bound of the tube around `y_ref`, sampled on the uniform grid `t`."""
    k = int(np.floor(time_tol / (t[1] - t[0]) + 1e-9)) if time_tol > 0 and t.size > 1 else 0
    finite = np.isfinite(y_ref)
    # NaN must not widen or poison the envelope: it takes no part in the min or max.
    lo = scipy.ndimage.minimum_filter1d(np.where(finite, y_ref, np.inf), 2 * k + 1, mode="nearest")
    hi = scipy.ndimage.maximum_filter1d(np.where(finite, y_ref, -np.inf), 2 * k + 1, mode="nearest")
    return lo - value_tol, hi + value_tol


def default_value_tol(y_ref: Array) -> float:
    """1 % of the reference's range; 1 % of its magnitude if it is constant (0 if constant 0)."""
    f = y_ref[np.isfinite(y_ref)]
    if f.size == 0:
        return 0.0
    span = float(f.max() - f.min())
    return DEFAULT_REL_TOL * (span if span > 0 else float(np.abs(f).max()))


def signal_deviation(
    t: Array, y_ref: Array, y: Array, value_tol: float, time_tol: float = 0.0
) -> SignalDeviation:
    """Deviation of `y` from `y_ref`, both already on the uniform grid `t`."""
    lower, upper = tube(t, y_ref, value_tol, time_tol)
    inside = ((y >= lower) & (y <= upper)) | (np.isnan(y) & np.isnan(y_ref))
    d = y - y_ref
    valid = np.isfinite(d)
    if not valid.any():
        nan = float("nan")
        rms, peak, i, window = nan, nan, 0, (float(t[0]), float(t[0]))
    else:
        ad = np.where(valid, np.abs(d), 0.0)
        i = int(np.argmax(ad))
        rms = float(np.sqrt(np.mean(d[valid] ** 2)))
        peak = float(ad[i])
        window = _half_window(t, ad, i)
    violations = _runs(t, ~inside)
    return SignalDeviation(rms, peak, float(t[i]), window, not violations, violations, value_tol)


def compare_traces(
    ref: Trace,
    other: Trace,
    signals: Sequence[str] | None = None,
    value_tol: float | Mapping[str, float] | None = None,
    rel_tol: float = 0.0,
    time_tol: float = 0.0,
    *,
    dt: float | None = None,
    labels: tuple[str, str] = ("reference", "other"),
) -> dict[str, SignalDeviation]:
    """Deviation of every signal of `other` from `ref`, keyed by signal name.

    `signals` defaults to those both traces have (in `ref`'s order); having none in common is an
    error, not an empty pass. The tube half-width of a signal is its value tolerance plus
    `rel_tol` times the reference's range; the value tolerance is `value_tol` if a number, its
    entry if a mapping, and `default_value_tol` (1 % of the range) where neither gives one.
    `labels` name the traces (file names, formulations) in error messages.
    """
    for name, v in (("rel_tol", rel_tol), ("time_tol", time_tol)):
        if not v >= 0:
            raise InputError(None, name, f"must be >= 0, got {v}")
    t_ref, t_other = _time(ref, labels[0]), _time(other, labels[1])
    if signals is None:
        signals = [k for k in ref if k != "t" and k in other]
        if not signals:
            raise InputError(labels[1], "signal", f"no signal in common with {labels[0]}")
    t = _grid(t_ref, t_other, dt, labels)
    a = _resample(ref, t_ref, t, labels[0], signals)
    b = _resample(other, t_other, t, labels[1], signals)
    out: dict[str, SignalDeviation] = {}
    for name in signals:
        y_ref = a[name]
        given = value_tol.get(name) if isinstance(value_tol, Mapping) else value_tol
        if given is not None and not given >= 0:
            raise InputError(None, f"value_tol[{name}]", f"must be >= 0, got {given}")
        tol = default_value_tol(y_ref) if given is None else float(given)
        finite = y_ref[np.isfinite(y_ref)]
        if rel_tol and finite.size:
            tol += rel_tol * float(finite.max() - finite.min())
        out[name] = signal_deviation(t, y_ref, b[name], tol, time_tol)
    return out


def _time(tr: Trace, label: str) -> Array:
    if "t" not in tr:
        raise InputError(label, "t", "the trace has no time signal 't'")
    t = np.asarray(tr["t"], dtype=float)
    if t.ndim != 1 or t.size < 2 or not t[-1] > t[0]:
        raise InputError(label, "t", "needs at least two samples spanning a time > 0")
    if not np.all(np.diff(t) >= 0):
        raise InputError(label, "t", "time must be increasing")
    return t


def _signal(tr: Trace, name: str, n: int, label: str) -> Array:
    if name not in tr:
        have = sorted(k for k in tr if k != "t")
        listed = ", ".join(have[:12]) + (", ..." if len(have) > 12 else "")
        raise InputError(label, "signal", f"{name!r} is missing; the trace has {listed or 'none'}")
    try:
        y = np.asarray(tr[name], dtype=float)
    except (TypeError, ValueError):
        raise InputError(label, "signal", f"{name!r} is not numeric") from None
    if y.shape != (n,):
        raise InputError(label, "signal", f"{name!r} has shape {y.shape}, 't' has {n} samples")
    return y


def _median_step(t: Array) -> float:
    d = np.diff(t)
    return float(np.median(d[d > 0]))


def _grid(ta: Array, tb: Array, dt: float | None, labels: tuple[str, str]) -> Array:
    t0, t1 = max(ta[0], tb[0]), min(ta[-1], tb[-1])
    if not t1 > t0:
        raise InputError(
            labels[1],
            "t",
            f"time span {tb[0]:g}..{tb[-1]:g} s does not overlap "
            f"{labels[0]}'s {ta[0]:g}..{ta[-1]:g} s",
        )
    step = min(_median_step(ta), _median_step(tb)) if dt is None else dt
    if not 0 < step < np.inf:
        raise InputError(None, "dt", f"must be > 0, got {step}")
    q = (t1 - t0) / step
    steps = max(1, int(np.ceil(q * (1 - 1e-9))))  # tolerate rounding in q, e.g. 1000.0000000001
    if steps >= MAX_GRID:
        raise InputError(None, "dt", f"{step:g} s gives {steps} samples over {t1 - t0:g} s")
    return np.linspace(t0, t1, steps + 1)


def _resample(
    tr: Trace, t_src: Array, t: Array, label: str, names: Sequence[str] | None = None
) -> Trace:
    names = [k for k in tr if k != "t"] if names is None else names
    out: Trace = {"t": t}
    for k in names:
        out[k] = np.interp(t, t_src, _signal(tr, k, t_src.size, label))
    return out


def _half_window(t: Array, ad: Array, i: int) -> tuple[float, float]:
    """Contiguous span around sample i where ad > ad[i] / 2, edges interpolated linearly."""
    half = ad[i] / 2
    if half <= 0:
        return float(t[i]), float(t[i])
    below = ad <= half
    left = np.flatnonzero(below[:i])
    right = np.flatnonzero(below[i + 1 :])
    lo = _crossing(t, ad, int(left[-1]), half) if left.size else float(t[0])
    hi = _crossing(t, ad, i + int(right[0]), half) if right.size else float(t[-1])
    return lo, hi


def _crossing(t: Array, ad: Array, j: int, level: float) -> float:
    """Time where ad crosses `level` between samples j and j + 1 (one is above, one not)."""
    frac = (level - ad[j]) / (ad[j + 1] - ad[j])
    return float(t[j] + frac * (t[j + 1] - t[j]))


def _runs(t: Array, mask: npt.NDArray[np.bool_]) -> list[tuple[float, float]]:
    """First and last time of each contiguous run of True in mask."""
    edges = np.diff(np.concatenate(([0], mask.astype(np.int8), [0])))
    starts = np.flatnonzero(edges == 1)
    ends = np.flatnonzero(edges == -1) - 1
    return [(float(t[s]), float(t[e])) for s, e in zip(starts, ends, strict=True)]
