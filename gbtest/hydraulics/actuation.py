"""What the actuators do to the circuit over time: EDS currents, MV valve positions, routing.

The MV valves are functions of time known from their command history (dead time, then a
linear travel), so both formulations see the same valve positions and the acausal solver gets
their kinks as time events. The routing weight of a (cylinder, channel) pair is the
multilinear blend of the routing tables over the MV positions, so a valve in mid-travel
connects both ways partly.
"""

from __future__ import annotations

import math
from bisect import bisect_right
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
    """Valve position 0..1 of an on/off solenoid valve driven by a 0/1 command signal.

    After a command change the valve holds its position for the dead time, then travels
    towards the command at 1/travel per second. A stuck spool (plant fault ``mv_stuck``) sits
    at its stuck position whatever the solenoid does; freed, it travels on from there.
    """

    mv: Mv
    command: Signal
    _kinks: list[tuple[float, float]] = field(default_factory=list)  # (t, position)
    _horizon: float = -1.0
    _version: int = -1  # of a Held command: rebuild when the controller changed it
    _stuck: list[tuple[float, float]] = field(default_factory=list)  # (from t, position|NaN)

    def stick(self, t: float, position: float) -> None:
        """From t on the spool sits at this position (NaN: free again)."""
        self._stuck = [(ts, m) for ts, m in self._stuck if ts < t]
        self._stuck.append((t, position))
        self._horizon = -1.0  # rebuild

    def _switches(self, horizon: float) -> list[tuple[float, float]]:
        """(t, 0/1): the instants the solenoid switches, its state at 0 first."""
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
        return changes

    def _build(self, horizon: float) -> None:
        changes = self._switches(horizon)
        m = changes[0][1]
        kinks = [(0.0, m)]
        target, start, stuck, t_now = m, 0.0, math.nan, 0.0

        def travel_to(t: float) -> None:
            """Free travel from t_now to t: the valve moves once its dead time is over."""
            nonlocal m, t_now
            if math.isnan(stuck) and m != target:
                begin = max(t_now, start)
                if begin < t:
                    kinks.append((begin, m))
                    t_end = begin + abs(target - m) * self.mv.travel
                    if t_end <= t:
                        kinks.append((t_end, target))
                        m = target
                    else:
                        m = m + (target - m) * (t - begin) / (t_end - begin)
                        kinks.append((t, m))
            t_now = t

        events = [(tc, v, False) for tc, v in changes[1:]] + [(t, s, True) for t, s in self._stuck]
        for te, value, is_stuck in sorted(events, key=lambda e: e[0]):
            travel_to(te)
            if not is_stuck:  # the solenoid switched: dead time, then travel towards it
                target = value
                start = te + (self.mv.on_delay if value > 0.5 else self.mv.off_delay)
            elif math.isnan(value):  # freed: it travels on from where it stuck
                stuck = math.nan
            else:  # the spool jumps to where it sticks (a kink pair at one instant)
                kinks += [(te, m), (te, value)]
                m = stuck = value
        travel_to(math.inf)
        self._kinks = kinks
        self._horizon = horizon

    @staticmethod
    def _at(kinks: list[tuple[float, float]], t: float) -> float:
        # the last kink at or before t: at a jump (two kinks at one instant) the later one
        i = bisect_right(kinks, t, key=lambda k: k[0]) - 1
        if i < 0:
            return kinks[0][1]
        if i == len(kinks) - 1:
            return kinks[-1][1]
        (ta, ma), (tb, mb) = kinks[i], kinks[i + 1]
        return ma + (mb - ma) * (t - ta) / (tb - ta)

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
        i = np.searchsorted(kt, ts, side="right") - 1  # as _at: the later kink of a jump
        lo = np.clip(i, 0, len(kt) - 1)
        hi = np.clip(i + 1, 0, len(kt) - 1)
        span = kt[hi] - kt[lo]
        frac = np.divide(ts - kt[lo], span, out=np.zeros(len(ts)), where=span > 0.0)
        out = km[lo] + (km[hi] - km[lo]) * frac
        return np.asarray(np.where(i < 0, km[0], out), dtype=float)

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
        self._stuck_version = 0  # counts the spool faults switched: the routing changes

    def stick_mv(self, name: str, t: float, position: float) -> None:
        """From t on the spool of this shift valve sits at the position (NaN: free again)."""
        self.mv[name].stick(t, position)
        self._stuck_version += 1

    def current(self, k: int, t: float) -> float:
        return self.eds[k].value(t)

    def mv_positions(self, t: float) -> list[float]:
        return [self.mv[name].position(t) for name in self.circuit.routing.mvs]

    def routing(self, t: float) -> dict[str, dict[str, float]]:
        """{cylinder: {channel: weight}}; what is not routed is exhausted."""
        version = self._stuck_version + sum(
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
