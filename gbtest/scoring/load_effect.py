"""The load effect: where a pressure falls below its set point because an element fills.

The paper's Figs. 13/14 show p_A dipping while E fills: the pump and the regulators share one
supply, and a piston stroking takes more oil than the pump has to spare. gbtest finds every
such window in a trace, whichever model ran it and whether a controller closed the loop:

- a fill is an element's piston travelling from its back stop to its pack;
- each regulated node (the line, the pilot supply, the channels) has a set point the trace
  gives through its pilot pressure, and each applied cylinder the set point of the node that
  feeds it (at most the line's: what the channel would hold if the line kept up);
- a sag is how far the pressure's shortfall below that set point grows during the fill over
  its level just before. Measured against the set point, not the pressure before the fill, a
  sag stays visible when the controller raises the line for the shift as the fill begins.

The causal model's line holds its set point whatever flows, so it shows no sag: the acausal
reference does, and ``gbtest compare`` puts the two side by side.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from gbtest.hydraulics.actuation import SELECTOR_CODE, selector_name
from gbtest.hydraulics.circuit import Circuit, Cylinder
from gbtest.scenario.model import LoadEffectExpectation
from gbtest.schema import Json
from gbtest.scoring.expectations import settings
from gbtest.scoring.results import CheckResult, failures_of

BAR = 1e5
MOVING = 0.02  # of its stroke: a piston off its back stop


@dataclass(frozen=True)
class Sag:
    """One pressure falling below its set point while one or more elements fill."""

    signal: str  # p/line, p/A, ...
    filling: str  # the elements whose fill it falls in, "E" or "A+F"
    t_start: float  # s, the first of them leaves its back stop
    t_end: float  # s, the last reaches its pack
    depth: float  # Pa, the shortfall's growth over its level just before the fill
    t_min: float  # s, where the shortfall is largest
    shortfall: float  # Pa, set point minus pressure there

    def to_json(self) -> Json:
        return {
            "signal": self.signal,
            "filling": self.filling,
            "window": [self.t_start, self.t_end],
            "depth": self.depth,
            "t_min": self.t_min,
            "shortfall": self.shortfall,
        }

    def describe(self) -> str:
        return (
            f"{self.signal} sags {self.depth / BAR:.2f} bar at {self.t_min:.3f} s while "
            f"{self.filling} fills ({self.t_start:.3f}-{self.t_end:.3f} s)"
        )


def fill_windows(trace: Mapping[str, np.ndarray], cyl: Cylinder) -> list[tuple[float, float]]:
    """Every stroke of a cylinder's piston that travels at least half its stroke: from where
    it began to rise off its back stop to its pack, or to where it turned back."""
    t, x = trace["t"], trace[f"x/{cyl.name}"]
    off = x > MOVING * cyl.stroke
    starts = np.flatnonzero(off[1:] & ~off[:-1]) + 1
    out = []
    for ic in starts:
        i0 = int(ic)
        while i0 > 0 and x[i0 - 1] < x[i0] - 1e-4 * cyl.stroke:  # to where the rise began
            i0 -= 1
        rest = x[ic:]
        packed = np.flatnonzero(rest >= cyl.stroke)
        back = np.flatnonzero(rest <= MOVING * cyl.stroke)
        if packed.size and not (back.size and back[0] < packed[0]):
            j = ic + int(packed[0])
        else:  # turned back first: to its top
            j = ic + int(np.argmax(rest[: back[0]] if back.size else rest))
        if x[j] - x[i0] >= 0.5 * cyl.stroke:
            out.append((float(t[i0]), float(t[j])))
    return out


def set_points(circuit: Circuit, trace: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Each regulated node's set point (Pa) over the trace, from its pilot's pressure: the
    regulators', then the reducing valves', each at most its supply's set point."""
    sets: dict[str, np.ndarray] = {}
    for r in circuit.regulators:
        sets[r.node] = np.vectorize(r.setpoint, otypes=[float])(trace[f"p/{r.pilot}"])
    for v in circuit.valves:
        pilot = trace[f"p/{v.pilot}"] if v.pilot is not None else np.zeros_like(trace["t"])
        own = np.vectorize(v.setpoint, otypes=[float])(pilot)
        sets[v.out] = np.minimum(own, sets.get(v.supply, trace[f"p/{v.supply}"]))
    return sets


def feeds(circuit: Circuit, trace: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """{cylinder: the node feeding it at each sample ("" exhausted)}, by the selector and
    the shift valves' positions (a valve past half travel has switched)."""
    routing = circuit.routing
    n = len(trace["t"])
    sel = trace["in/selector"] if "in/selector" in trace else np.full(n, SELECTOR_CODE["N"])
    bits = np.stack([trace[f"pos/{m}"] > 0.5 for m in routing.mvs], axis=1).astype(int)
    # one integer per sample: the lever's position, then the valves' bits
    width = len(routing.mvs)
    codes = (np.round(sel).astype(np.int64) << width) | (bits @ (1 << np.arange(width)[::-1]))
    states, which = np.unique(codes, return_inverse=True)
    out = {c.name: np.full(n, c.feed or "", dtype=object) for c in circuit.cylinders}
    for k, code in enumerate(states.tolist()):
        valves = tuple((code >> (width - 1 - i)) & 1 for i in range(width))
        table = routing.table(selector_name(float(code >> width)), valves)
        at = which == k
        for cyl, node in table.items():
            out[cyl][at] = node
    return out


def _merged(windows: list[tuple[float, float, str]]) -> list[tuple[float, float, str]]:
    """Overlapping fills as one window, labelled with every element filling in it."""
    out: list[tuple[float, float, str]] = []
    for t0, t1, el in sorted(windows):
        if out and t0 <= out[-1][1]:
            p0, p1, names = out[-1]
            out[-1] = (p0, max(p1, t1), f"{names}+{el}")
        else:
            out.append((t0, t1, el))
    return out


def reported_depth() -> float:
    """Pa: a sag this deep or deeper is reported (reference/scoring.toml [load_effect])."""
    return float(settings()["load_effect"]["min_depth_bar"]) * BAR


def load_effect(
    circuit: Circuit,
    trace: Mapping[str, np.ndarray],
    min_depth: float | None = None,
) -> list[Sag]:
    """Every sag of at least ``min_depth`` (Pa; default ``reported_depth()``) while an
    element fills; the level before is the shortfall's median over ``[load_effect]
    before_s`` ahead of the fill. Not counted: the node feeding
    the filling element (its drop is the fill's own flow) and a cylinder whose routing
    changes within the window (it is being switched, not loaded)."""
    if any(f"x/{c.name}" not in trace for c in circuit.cylinders) or "p/line" not in trace:
        return []  # not a trace of the hydraulics
    min_depth = reported_depth() if min_depth is None else min_depth
    before_s = float(settings()["load_effect"]["before_s"])
    t = trace["t"]
    sets = set_points(circuit, trace)
    feed = feeds(circuit, trace)
    fills = [(t0, t1, c.name) for c in circuit.cylinders for t0, t1 in fill_windows(trace, c)]
    out: list[Sag] = []
    for t0, t1, filling in _merged(fills):
        i0 = int(np.searchsorted(t, t0))
        sel = (t >= t0) & (t <= t1)
        ahead = (t >= t0 - before_s) & (t < t0)
        names = filling.split("+")
        own = {node for c in names for node in feed[c][sel]}
        targets = {f"p/{node}": p_set for node, p_set in sets.items() if node not in own}
        for c in circuit.cylinders:  # the other cylinders applied through the window
            node = feed[c.name][i0]
            steady = node and np.all(feed[c.name][sel] == node)
            if c.name not in names and steady and trace[f"x/{c.name}"][i0] >= c.stroke:
                targets[f"p/{c.name}"] = sets[node] if node in sets else trace[f"p/{node}"]
        for signal, target in targets.items():
            short = target - trace[signal]
            level = float(np.median(short[ahead])) if ahead.any() else float(short[i0])
            k = int(np.argmax(np.where(sel, short, -np.inf)))
            depth = float(short[k]) - level
            if depth >= min_depth:
                out.append(Sag(signal, filling, t0, t1, depth, float(t[k]), float(short[k])))
    return out


def check_load_effects(expected: list[LoadEffectExpectation], sags: list[Sag]) -> list[str]:
    """Failures, one sentence each: an expected sag that is missing or too shallow (``sags``:
    every one found, however shallow)."""
    return failures_of(load_effect_checks(expected, sags))


def load_effect_checks(expected: list[LoadEffectExpectation], sags: list[Sag]) -> list[CheckResult]:
    """Each expected sag, found deep enough or not."""
    out = []
    for ex in expected:
        found = [
            s for s in sags
            if s.signal == ex.signal and ex.filling in s.filling.split("+")
            and ex.after <= s.t_start <= ex.before
        ]  # fmt: skip
        deepest = max(found, key=lambda s: s.depth, default=None)
        seen = "no fill of it" if deepest is None else (
            f"at most {deepest.depth / BAR:.2f} bar at {deepest.t_min:.3f} s"
        )  # fmt: skip
        fails = []
        if deepest is None or deepest.depth < ex.min_depth:
            fails.append(
                f"load effect: {ex.signal} expected to sag at least {ex.min_depth / BAR:.2f} bar "
                f"while {ex.filling} fills in [{ex.after:g}, {ex.before:g}] s, seen {seen}"
            )
        out.append(CheckResult(
            f"load effect on {ex.signal} while {ex.filling} fills",
            f"a sag of at least {ex.min_depth / BAR:.2f} bar, fill in [{ex.after:g}, "
            f"{ex.before:g}] s", seen, fails, ex.id, window=(ex.after, ex.before),
            t=None if deepest is None else deepest.t_min,
            value=None if deepest is None else deepest.depth, unit="bar", scale=BAR,
        ))  # fmt: skip
    return out
