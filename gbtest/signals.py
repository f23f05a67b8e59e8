"""Time signals for torques, normal forces and driver inputs (MSL ``Blocks.Sources`` semantics).

Every signal knows, besides its value, the instants where it is discontinuous or has a kink and
the instants where it crosses zero. The simulator turns both into time events, so a normal force
that falls to zero (an element becoming free) is located exactly instead of by a root finder.
At a discontinuity a signal takes its right-hand value, as Modelica does after the event.
"""

from __future__ import annotations

import itertools
import math
from bisect import bisect_right
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from gbtest.errors import InputError


class Signal:
    """A scalar function of time with known events."""

    def value(self, t: float) -> float:
        raise NotImplementedError

    def discontinuities(self, t0: float, t1: float) -> list[float]:
        """Instants in (t0, t1] where the value or its slope jumps."""
        return []

    def zero_crossings(self, t0: float, t1: float) -> list[float]:
        """Instants in (t0, t1] where the value crosses or reaches zero between discontinuities."""
        return []

    def slope(self, t: float) -> float:
        """The time derivative (right-hand at a kink); zero for piecewise-constant signals."""
        return 0.0

    def bends(self, t0: float, t1: float) -> list[float]:
        """Instants in (t0, t1) between which the slope is monotone (none for piecewise-linear
        signals, whose slope is constant between discontinuities)."""
        return []

    def sample(self, ts: np.ndarray) -> np.ndarray:
        """Values at many instants (right-hand values at discontinuities)."""
        return np.array([self.value(float(t)) for t in ts], dtype=float)


def _inside(times: list[float], t0: float, t1: float) -> list[float]:
    return sorted(t for t in times if t0 < t <= t1)


@dataclass
class Constant(Signal):
    k: float

    def value(self, t: float) -> float:
        return self.k

    def sample(self, ts: np.ndarray) -> np.ndarray:
        return np.full(len(ts), self.k, dtype=float)


@dataclass
class Step(Signal):
    height: float = 1.0
    offset: float = 0.0
    start_time: float = 0.0

    def value(self, t: float) -> float:
        return self.offset + (self.height if t >= self.start_time else 0.0)

    def discontinuities(self, t0: float, t1: float) -> list[float]:
        return _inside([self.start_time], t0, t1)


@dataclass
class Ramp(Signal):
    height: float = 1.0
    duration: float = 1.0
    offset: float = 0.0
    start_time: float = 0.0

    def value(self, t: float) -> float:
        if t < self.start_time:
            return self.offset
        if t >= self.start_time + self.duration:
            return self.offset + self.height
        return self.offset + (t - self.start_time) * self.height / self.duration

    def slope(self, t: float) -> float:
        inside = self.start_time <= t < self.start_time + self.duration
        return self.height / self.duration if inside else 0.0

    def discontinuities(self, t0: float, t1: float) -> list[float]:
        return _inside([self.start_time, self.start_time + self.duration], t0, t1)

    def zero_crossings(self, t0: float, t1: float) -> list[float]:
        if self.height == 0.0:
            return []
        tz = self.start_time - self.offset * self.duration / self.height
        if self.start_time < tz < self.start_time + self.duration:
            return _inside([tz], t0, t1)
        return []


@dataclass
class Sine(Signal):
    amplitude: float = 1.0
    f: float = 1.0  # Hz
    phase: float = 0.0  # rad
    offset: float = 0.0
    start_time: float = 0.0

    def value(self, t: float) -> float:
        if t < self.start_time:
            return self.offset
        return self.offset + self.amplitude * math.sin(
            2.0 * math.pi * self.f * (t - self.start_time) + self.phase
        )

    def discontinuities(self, t0: float, t1: float) -> list[float]:
        return _inside([self.start_time], t0, t1)

    def slope(self, t: float) -> float:
        if t < self.start_time:
            return 0.0
        omega = 2.0 * math.pi * self.f
        return self.amplitude * omega * math.cos(omega * (t - self.start_time) + self.phase)

    def bends(self, t0: float, t1: float) -> list[float]:
        # The slope is monotone between its own extrema and zeros: every quarter period.
        lo = max(t0, self.start_time)
        if self.f <= 0.0 or lo >= t1:
            return []
        quarter = 0.25 / self.f
        shift = self.phase / (2.0 * math.pi * self.f)  # the phase as a time
        k = math.floor((lo - self.start_time + shift) / quarter)
        out = []
        while (t := self.start_time - shift + k * quarter) < t1:
            if t > lo:
                out.append(t)
            k += 1
        return out

    def zero_crossings(self, t0: float, t1: float) -> list[float]:
        if self.amplitude == 0.0 or self.f <= 0.0 or abs(self.offset) > abs(self.amplitude):
            return []
        r = -self.offset / self.amplitude
        base = math.asin(max(-1.0, min(1.0, r)))
        omega = 2.0 * math.pi * self.f
        lo = max(t0, self.start_time)
        if lo >= t1:
            return []
        out: list[float] = []
        n0 = math.floor((omega * (lo - self.start_time) + self.phase) / (2.0 * math.pi)) - 1
        n = n0
        while True:
            done = True
            for theta in (base, math.pi - base):
                t = self.start_time + (theta + 2.0 * math.pi * n - self.phase) / omega
                if t <= t1:
                    done = False
                    if t > lo:
                        out.append(t)
            if done:
                break
            n += 1
        return sorted(set(out))


@dataclass
class Pulse(Signal):
    amplitude: float = 1.0
    width: float = 50.0  # percent of the period
    period: float = 1.0
    nperiod: int = -1  # -1: forever
    offset: float = 0.0
    start_time: float = 0.0

    def value(self, t: float) -> float:
        if t < self.start_time:
            return self.offset
        n = math.floor((t - self.start_time) / self.period)
        # The edges are computed exactly as discontinuities() reports them, so that at an edge
        # the value is the right-hand one.
        if t < self.start_time + n * self.period:
            n -= 1
        elif t >= self.start_time + (n + 1) * self.period:
            n += 1
        if 0 <= self.nperiod <= n:
            return self.offset
        rise = self.start_time + n * self.period
        on = t < rise + self.period * self.width / 100.0
        return self.offset + (self.amplitude if on else 0.0)

    def discontinuities(self, t0: float, t1: float) -> list[float]:
        out: list[float] = []
        n = max(0, math.floor((t0 - self.start_time) / self.period))
        while True:
            if 0 <= self.nperiod <= n:
                break
            rise = self.start_time + n * self.period
            if rise > t1:
                break
            out += [rise, rise + self.period * self.width / 100.0]
            n += 1
        return _inside(out, t0, t1)


@dataclass
class Table(Signal):
    """Linear interpolation through (time, value) points; the end values are held."""

    times: list[float]
    values: list[float]

    def value(self, t: float) -> float:
        ts, ys = self.times, self.values
        if t < ts[0]:
            return ys[0]
        if t >= ts[-1]:
            return ys[-1]
        # the one pair of neighbours with ts[lo] <= t < ts[hi] (ts rises), found in C (a
        # closed loop reads the driver's signals every cycle); a NaN instant, which is
        # neither, reads the first pair (it is NaN then, as the bisection in Python made it)
        hi = bisect_right(ts, t) if t == t else min(1, len(ts) - 1)
        lo = max(hi - 1, 0)
        if ts[hi] == ts[lo]:
            return ys[hi]
        return ys[lo] + (ys[hi] - ys[lo]) * (t - ts[lo]) / (ts[hi] - ts[lo])

    def discontinuities(self, t0: float, t1: float) -> list[float]:
        return _inside(list(self.times), t0, t1)

    def slope(self, t: float) -> float:
        ts, ys = self.times, self.values
        i = bisect_right(ts, t) - 1
        if i < 0 or i >= len(ts) - 1 or ts[i + 1] == ts[i]:
            return 0.0
        return (ys[i + 1] - ys[i]) / (ts[i + 1] - ts[i])

    def sample(self, ts: np.ndarray) -> np.ndarray:
        x = np.asarray(self.times, dtype=float)
        y = np.asarray(self.values, dtype=float)
        ts = np.asarray(ts, dtype=float)
        if len(x) == 1:
            return np.full(len(ts), y[0])
        # Segment i holds x[i] <= t < x[i+1]; a repeated time is a step (right-hand value).
        i = np.clip(np.searchsorted(x, ts, side="right") - 1, 0, len(x) - 2)
        dx = x[i + 1] - x[i]
        safe = np.where(dx > 0.0, dx, 1.0)
        frac = np.clip((ts - x[i]) / safe, 0.0, 1.0) * (dx > 0.0)
        out = np.where(ts >= x[-1], y[-1], y[i] + (y[i + 1] - y[i]) * frac)
        return np.asarray(np.where(ts < x[0], y[0], out), dtype=float)

    def zero_crossings(self, t0: float, t1: float) -> list[float]:
        out = []
        for (ta, ya), (tb, yb) in zip(
            zip(self.times, self.values, strict=True),
            zip(self.times[1:], self.values[1:], strict=True),
            strict=False,
        ):
            if tb > ta and ya * yb < 0.0:
                out.append(ta + (tb - ta) * ya / (ya - yb))
        return _inside(out, t0, t1)


@dataclass
class Held(Signal):
    """A value set from outside while a run goes on (a controller's output), held between
    settings; its changes are its discontinuities."""

    initial: float = 0.0
    times: list[float] | None = None
    values: list[float] | None = None
    version: int = 0

    def start_at(self, v: float) -> None:
        """Hold v from the start (before the run: no change at t = 0)."""
        self.initial = v
        self.version += 1

    def set(self, t: float, v: float) -> None:
        if self.times is None or self.values is None:
            self.times, self.values = [], []
        if v != self.value(t):
            self.times.append(t)
            self.values.append(v)
            self.version += 1

    def value(self, t: float) -> float:
        if not self.times or self.values is None:
            return self.initial
        i = bisect_right(self.times, t) - 1
        return self.initial if i < 0 else self.values[i]

    def discontinuities(self, t0: float, t1: float) -> list[float]:
        return _inside(list(self.times or []), t0, t1)

    def sample(self, ts: np.ndarray) -> np.ndarray:
        return np.array([self.value(float(t)) for t in ts], dtype=float)


@dataclass
class InputRef(Signal):
    """A named input of a network (pedal, a normal force, ...), bound by whoever drives it.

    Until bound it follows its default, so a network file can be simulated on its own.
    """

    name: str
    default: float = 0.0
    target: Signal | None = None

    def bind(self, signal: Signal) -> None:
        self.target = signal

    def _sig(self) -> Signal:
        return self.target if self.target is not None else Constant(self.default)

    def value(self, t: float) -> float:
        return self._sig().value(t)

    def discontinuities(self, t0: float, t1: float) -> list[float]:
        return self._sig().discontinuities(t0, t1)

    def zero_crossings(self, t0: float, t1: float) -> list[float]:
        return self._sig().zero_crossings(t0, t1)

    def slope(self, t: float) -> float:
        return self._sig().slope(t)

    def bends(self, t0: float, t1: float) -> list[float]:
        return self._sig().bends(t0, t1)

    def sample(self, ts: np.ndarray) -> np.ndarray:
        return self._sig().sample(ts)


@dataclass
class Sum(Signal):
    """Sum of signals, e.g. an offset plus a ramp plus a step."""

    parts: list[Signal]

    def value(self, t: float) -> float:
        return sum(p.value(t) for p in self.parts)

    def sample(self, ts: np.ndarray) -> np.ndarray:
        return np.asarray(np.sum([p.sample(ts) for p in self.parts], axis=0), dtype=float)

    def discontinuities(self, t0: float, t1: float) -> list[float]:
        return sorted({x for p in self.parts for x in p.discontinuities(t0, t1)})

    def slope(self, t: float) -> float:
        return sum(p.slope(t) for p in self.parts)

    def bends(self, t0: float, t1: float) -> list[float]:
        return sorted({x for p in self.parts for x in p.bends(t0, t1)})

    def zero_crossings(self, t0: float, t1: float) -> list[float]:
        if len(self.parts) == 1:
            return self.parts[0].zero_crossings(t0, t1)
        return _roots(self, t0, t1)


def _bisect(f: Callable[[float], float], lo: float, hi: float) -> float:
    """The instant in [lo, hi] where f changes sign (f(lo) and f(hi) of opposite signs)."""
    f_lo = f(lo)
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):
            break
        if f(mid) * f_lo > 0.0:
            lo = mid
        else:
            hi = mid
    return hi


def _roots(sig: Signal, t0: float, t1: float, split: int = 4) -> list[float]:
    """Every instant in (t0, t1] where a signal crosses or touches zero.

    The signal is cut at its discontinuities and at its parts' bends, where each part's slope is
    monotone; each piece is cut once more in ``split`` (parts whose slopes bend opposite ways),
    then at the zeros of the slope, so that the value is monotone on every piece and a sign
    change brackets exactly one root. A root where the value only touches zero is kept too.
    """
    jumps = set(sig.discontinuities(t0, t1))
    bends = sig.bends(t0, t1)
    if not bends:
        split = 1  # piecewise linear: the slope is constant between the discontinuities
    cuts = sorted({t0, t1, *jumps, *bends})
    grid = [a + (b - a) * i / split for a, b in itertools.pairwise(cuts) for i in range(split)]
    grid.append(t1)
    out: list[float] = []
    for a, b in itertools.pairwise(grid):
        # Only at a discontinuity do the limits from either side differ.
        eps = 1e-12 * max(1.0, abs(a), abs(b))
        lo = a + eps if a in jumps or a == t0 else a
        hi = b - eps if b in jumps else b
        if hi <= lo:
            continue
        pieces = [lo, hi]
        if sig.slope(lo) * sig.slope(hi) < 0.0:
            pieces.insert(1, _bisect(sig.slope, lo, hi))
        for p, q in itertools.pairwise(pieces):
            fp, fq = sig.value(p), sig.value(q)
            if fp == 0.0:
                out.append(p)
            elif fp * fq < 0.0:
                out.append(_bisect(sig.value, p, q))
            elif fq == 0.0:
                out.append(q)
            elif q < hi and abs(fq) <= 1e-12 * max(abs(fp), 1.0):
                out.append(q)  # an extremum that touches zero
    merged: list[float] = []
    for t in sorted(out):
        if not merged or t - merged[-1] > 1e-9 * max(1.0, abs(t)):
            merged.append(t)
    return _inside(merged, t0, t1)


@dataclass
class Override(Signal):
    """``base``, except in [start, end) where it is ``value`` (a fault forcing an input)."""

    base: Signal
    forced: float
    start: float
    end: float

    def value(self, t: float) -> float:
        return self.forced if self.start <= t < self.end else self.base.value(t)

    def sample(self, ts: np.ndarray) -> np.ndarray:
        out = self.base.sample(ts)
        out[(ts >= self.start) & (ts < self.end)] = self.forced
        return out

    def discontinuities(self, t0: float, t1: float) -> list[float]:
        own = [t for t in (self.start, self.end) if math.isfinite(t)]
        return sorted({*self.base.discontinuities(t0, t1), *_inside(own, t0, t1)})

    def zero_crossings(self, t0: float, t1: float) -> list[float]:
        inside = [t for t in self.base.zero_crossings(t0, t1) if not self.start <= t < self.end]
        return inside

    def slope(self, t: float) -> float:
        return 0.0 if self.start <= t < self.end else self.base.slope(t)

    def bends(self, t0: float, t1: float) -> list[float]:
        return self.base.bends(t0, t1)


_KINDS: dict[str, tuple[type[Signal], set[str]]] = {
    "constant": (Constant, {"k"}),
    "step": (Step, {"height", "offset", "start_time"}),
    "ramp": (Ramp, {"height", "duration", "offset", "start_time"}),
    "sine": (Sine, {"amplitude", "f", "phase", "offset", "start_time"}),
    "pulse": (Pulse, {"amplitude", "width", "period", "nperiod", "offset", "start_time"}),
    "table": (Table, {"times", "values"}),
}


def _finite(v: object) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def parse_signal(spec: object, file: object, field_path: str) -> Signal:
    """Build a signal from a TOML value: a number, a table ``{type = "step", ...}`` or a list.
    Every number in it is finite: a NaN or an infinity is no value a plant input can take."""
    if isinstance(spec, bool):
        raise InputError(str(file), field_path, "expected a number or a signal table, got a bool")
    if isinstance(spec, int | float):
        if not math.isfinite(spec):
            raise InputError(str(file), field_path, f"expected a finite number, got {spec}")
        return Constant(float(spec))
    if isinstance(spec, list):
        if not spec:
            raise InputError(str(file), field_path, "expected a number, a signal table or a "
                             "non-empty list of them (their sum)")  # fmt: skip
        return Sum([parse_signal(s, file, f"{field_path}[{i}]") for i, s in enumerate(spec)])
    if not isinstance(spec, Mapping):
        raise InputError(str(file), field_path, "expected a number or a signal table")
    kind = spec.get("type")
    if kind == "input":
        name = spec.get("name")
        default = spec.get("default", 0.0)
        if not isinstance(name, str) or not name:
            raise InputError(str(file), f"{field_path}.name", "an input signal needs a name")
        if not _finite(default):
            raise InputError(str(file), f"{field_path}.default", "expected a finite number")
        extra = set(spec) - {"type", "name", "default"}
        if extra:
            raise InputError(
                str(file), f"{field_path}.{sorted(extra)[0]}", "unknown field for an input signal"
            )
        return InputRef(name, float(default))
    if not isinstance(kind, str) or kind not in _KINDS:
        raise InputError(
            str(file),
            f"{field_path}.type",
            f"unknown signal type {kind!r}; expected one of "
            f"{', '.join(sorted([*_KINDS, 'input']))}",
        )
    cls, allowed = _KINDS[kind]
    kwargs: dict[str, Any] = {}  # the keyword arguments of the kind's class: numbers, lists
    for key, val in spec.items():
        if key == "type":
            continue
        if key not in allowed:
            raise InputError(
                str(file),
                f"{field_path}.{key}",
                f"unknown field for a {kind} signal; expected {', '.join(sorted(allowed))}",
            )
        if key in ("times", "values"):
            if not isinstance(val, list) or not all(map(_finite, val)):
                raise InputError(
                    str(file), f"{field_path}.{key}", "expected a list of finite numbers"
                )
            kwargs[key] = [float(v) for v in val]
        elif not _finite(val):
            raise InputError(str(file), f"{field_path}.{key}", "expected a finite number")
        else:
            kwargs[key] = int(val) if key == "nperiod" else float(val)
    if kind == "table":
        ts, ys = kwargs.get("times", []), kwargs.get("values", [])
        if len(ts) < 1 or len(ts) != len(ys):
            raise InputError(str(file), field_path, "a table needs equally long times and values")
        if any(b < a for a, b in itertools.pairwise(ts)):
            raise InputError(str(file), f"{field_path}.times", "times must not decrease")
    if kind == "ramp" and kwargs.get("duration", 1.0) <= 0.0:
        raise InputError(str(file), f"{field_path}.duration", "a ramp needs a duration > 0 s")
    if kind == "pulse" and kwargs.get("period", 1.0) <= 0.0:
        raise InputError(str(file), f"{field_path}.period", "a pulse needs a period > 0 s")
    return cls(**kwargs)
