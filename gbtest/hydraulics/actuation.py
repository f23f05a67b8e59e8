"""What the actuators do to the circuit over time: EDS currents, MV valve positions, routing.

The MV valves are functions of time known from their command history (dead time, then a
linear travel), so both formulations see the same valve positions and the acausal solver gets
their kinks as time events. The routing weight of a (cylinder, channel) pair is the
multilinear blend of the routing tables over the MV positions, so a valve in mid-travel
connects both ways partly.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from gbtest.hydraulics.circuit import SELECTORS, Circuit, Mv
from gbtest.signals import Constant, Signal, Sum

SELECTOR_CODE = {s: float(i) for i, s in enumerate(SELECTORS)}  # P=0, R=1, N=2, D=3


def selector_name(code: float) -> str:
    i = round(code)
    return SELECTORS[i] if 0 <= i < len(SELECTORS) else "N"


@dataclass
class MvTrajectory:
    """Valve position 0..1 of an on/off solenoid valve driven by a 0/1 command signal."""

    mv: Mv
    command: Signal
    _kinks: list[tuple[float, float]] = field(default_factory=list)  # (t, position)
    _horizon: float = -1.0
    _version: int = -1  # of a Held command: rebuild when the controller changed it

    def _build(self, horizon: float) -> None:
        changes = [(0.0, 1.0 if self.command.value(0.0) > 0.5 else 0.0)]
        # The solenoid switches where its command crosses 0.5, at a step or on a slope.
        half = Sum([self.command, Constant(-0.5)])
        instants = sorted(
            {*self.command.discontinuities(0.0, horizon), *half.zero_crossings(0.0, horizon)}
        )
        for tc in instants:
            v = 1.0 if self.command.value(tc + 1e-12) > 0.5 else 0.0
            if v != changes[-1][1]:
                changes.append((tc, v))
        m = changes[0][1]
        kinks = [(0.0, m)]
        for i, (tc, v) in enumerate(changes[1:], start=1):
            start = tc + (self.mv.on_delay if v > 0.5 else self.mv.off_delay)
            t_next = changes[i + 1][0] if i + 1 < len(changes) else float("inf")
            # The valve holds its position through the dead time, then travels towards v.
            m = self._at(kinks, start)
            if start >= t_next:
                continue
            kinks.append((start, m))
            t_end = start + abs(v - m) * self.mv.travel
            if t_end <= t_next:
                kinks.append((t_end, v))
            else:
                kinks.append((t_next, m + (v - m) * (t_next - start) / (t_end - start)))
        self._kinks = kinks
        self._horizon = horizon

    @staticmethod
    def _at(kinks: list[tuple[float, float]], t: float) -> float:
        if t <= kinks[0][0]:
            return kinks[0][1]
        for (ta, ma), (tb, mb) in itertools.pairwise(kinks):
            if ta <= t < tb:
                return ma + (mb - ma) * (t - ta) / (tb - ta) if tb > ta else mb
        return kinks[-1][1]

    def _stale(self, t: float) -> bool:
        version = getattr(self.command, "version", 0)
        if version != self._version:
            self._version = version
            return True
        return t > self._horizon

    def position(self, t: float) -> float:
        if self._stale(t):
            self._build(max(2.0 * t, t + 1.0))
        return self._at(self._kinks, t)

    def sample(self, ts: np.ndarray) -> np.ndarray:
        """Positions at many instants (the trajectory is piecewise linear)."""
        self.position(float(ts[-1]) if len(ts) else 0.0)
        kt = np.array([k[0] for k in self._kinks])
        km = np.array([k[1] for k in self._kinks])
        return np.asarray(np.interp(ts, kt, km), dtype=float)

    def kinks(self, t0: float, t1: float) -> list[float]:
        if self._stale(t1):
            self._build(max(2.0 * t1, t1 + 1.0))
        return [t for t, _ in self._kinks if t0 < t <= t1]


class Actuation:
    """The actuator inputs of a circuit: EDS currents, MV commands and the selector lever."""

    def __init__(self, circuit: Circuit, inputs: Mapping[str, Signal]) -> None:
        self.circuit = circuit
        self.eds = [inputs.get(f"i/{e.name}", Constant(0.0)) for e in circuit.eds]
        self.mv = {
            m.name: MvTrajectory(m, inputs.get(f"mv/{m.name}", Constant(0.0))) for m in circuit.mvs
        }
        self.selector = inputs.get("selector", Constant(SELECTOR_CODE["N"]))
        self._cache_t = float("nan")
        self._cache_version = -1
        self._cache: dict[str, dict[str, float]] = {}

    def current(self, k: int, t: float) -> float:
        return self.eds[k].value(t)

    def mv_positions(self, t: float) -> list[float]:
        return [self.mv[name].position(t) for name in self.circuit.routing.mvs]

    def routing(self, t: float) -> dict[str, dict[str, float]]:
        """{cylinder: {channel: weight}}; what is not routed is exhausted."""
        version = sum(
            getattr(sig, "version", 0)
            for sig in (self.selector, *(m.command for m in self.mv.values()))
        )
        if t == self._cache_t and version == self._cache_version:
            return self._cache
        self._cache_version = version
        routing = self.circuit.routing
        sel = selector_name(self.selector.value(t))
        out: dict[str, dict[str, float]] = {}
        if sel != "D":
            for cyl, ch in routing.fixed[sel].items():
                out[cyl] = {ch: 1.0}
        else:
            m = self.mv_positions(t)
            for bits, table in routing.by_mvs.items():
                wgt = 1.0
                for b, mi in zip(bits, m, strict=True):
                    wgt *= mi if b else 1.0 - mi
                if wgt <= 0.0:
                    continue
                for cyl, ch in table.items():
                    row = out.setdefault(cyl, {})
                    row[ch] = row.get(ch, 0.0) + wgt
        self._cache_t, self._cache = t, out
        return out

    def events(self, t0: float, t1: float) -> list[float]:
        times: set[float] = set()
        for sig in [*self.eds, self.selector]:
            times.update(sig.discontinuities(t0, t1))
        for traj in self.mv.values():
            times.update(traj.kinks(t0, t1))
        return sorted(times)
