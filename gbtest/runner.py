"""Run one scenario on its plant and record the trace under the common signal names."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from gbtest.mechanics.friction import MODE_NAMES, STUCK
from gbtest.mechanics.gearbox import Gearbox, gearbox_of
from gbtest.mechanics.loader import load_network
from gbtest.mechanics.simulate import Result, simulate
from gbtest.scenario import Scenario
from gbtest.scoring import check_expectations

Trace = dict[str, np.ndarray]
NO_GEAR = "-"


@dataclass
class ScenarioResult:
    scenario: Scenario
    verdict: str  # pass | fail | xfail | error
    failures: list[str]
    gear_sequence: list[str]
    trace: Trace
    events: list[tuple[float, str, str, str]] = field(default_factory=list)
    wall_s: float = 0.0
    emergency: float | None = None


def gears_over_time(res: Result, gb: Gearbox) -> list[str]:
    """The gear whose shift elements are all stuck at each sample ('-' while shifting)."""
    net = res.network
    stuck = res.modes == STUCK
    candidates = []
    for name, gear in gb.gears.items():
        cols = [net.element_index(e) for e in gear.elements]
        candidates.append((gear.neutral, -len(cols), name, cols))
    candidates.sort()  # driving gears first, then the ones with more elements
    out = []
    for row in stuck:
        g = next((name for _, _, name, cols in candidates if all(row[c] for c in cols)), NO_GEAR)
        out.append(g)
    return out


def sequence(gears: list[str]) -> list[str]:
    seq: list[str] = []
    for g in gears:
        if g != NO_GEAR and (not seq or seq[-1] != g):
            seq.append(g)
    return seq


def drivetrain_trace(res: Result, gears: list[str]) -> Trace:
    net = res.network
    trace: Trace = {"t": res.t}
    for name, i in net.index.items():
        trace[f"w/{name}"] = res.w[:, i]
    for k, e in enumerate(net.friction):
        trace[f"mode/{e.name}"] = res.modes[:, k].astype(float)
        trace[f"tau/{e.name}"] = res.tau[:, k]
        trace[f"slip/{e.name}"] = res.slip(e.name)
    gb = gearbox_of(net)
    trace["gear/actual"] = np.array([_gear_number(g) for g in gears], dtype=float)
    if "wheels" in net.index:
        radius = next(
            (getattr(ld, "radius", None) for ld in net.loads if hasattr(ld, "radius")), None
        )
        if radius is not None:
            trace["v/vehicle"] = res.speed("wheels") * radius
            trace["a/vehicle"] = res.a[:, net.index["wheels"]] * radius
    trace["w/out"] = res.speed(gb.output)
    return trace


def _gear_number(g: str) -> float:
    if g == "R":
        return -1.0
    if g == "N":
        return 0.0
    return float(g) if g.isdigit() else np.nan


def run_scenario(sc: Scenario) -> ScenarioResult:
    t0 = time.perf_counter()
    net = load_network(sc.network, inputs=sc.inputs)
    res = simulate(net, sc.duration, dt_out=1e-3)
    gears = gears_over_time(res, gearbox_of(net))
    trace = drivetrain_trace(res, gears)
    events = [(ev.t, ev.element, MODE_NAMES[ev.old], MODE_NAMES[ev.new]) for ev in res.events]
    seq = sequence(gears)
    failures = check_expectations(sc, trace, seq, events, net)
    if sc.xfail:
        verdict = "xfail" if failures else "fail"
        if not failures:
            failures = [f"expected to fail ({sc.xfail}) but passed"]
    else:
        verdict = "fail" if failures else "pass"
    return ScenarioResult(
        sc, verdict, failures, seq, trace, events, wall_s=time.perf_counter() - t0
    )
