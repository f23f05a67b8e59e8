"""Run one scenario on its plant and record the trace under the common signal names."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gbtest.mechanics.friction import MODE_NAMES
from gbtest.mechanics.loader import load_network
from gbtest.mechanics.network import Network
from gbtest.mechanics.simulate import simulate
from gbtest.plant import Trace, _mech_trace, make_plant
from gbtest.scenario import Scenario
from gbtest.scoring import Event, check_expectations


@dataclass
class ScenarioResult:
    scenario: Scenario
    model: str
    verdict: str  # pass | fail | xfail | error
    failures: list[str]
    gear_sequence: list[str]
    trace: Trace
    events: list[Event] = field(default_factory=list)
    wall_s: float = 0.0
    emergency: float | None = None
    stats: dict[str, Any] = field(default_factory=dict)


def gear_name(code: float) -> str:
    if np.isnan(code):
        return "-"
    return "R" if code < -0.5 else "N" if abs(code) < 0.5 else str(round(code))


def sequence(gear_codes: np.ndarray) -> list[str]:
    """The gears engaged, in order (shifting samples left out)."""
    seq: list[str] = []
    for code in gear_codes:
        g = gear_name(float(code))
        if g != "-" and (not seq or seq[-1] != g):
            seq.append(g)
    return seq


def mode_events(trace: Trace, net: Network) -> list[Event]:
    """Mode changes of every friction element, from the sampled trace."""
    out: list[Event] = []
    t = trace["t"]
    for e in net.friction:
        m = trace[f"mode/{e.name}"]
        for i in np.flatnonzero(np.diff(m) != 0) + 1:
            out.append((float(t[i]), e.name, MODE_NAMES[int(m[i - 1])], MODE_NAMES[int(m[i])]))
    return sorted(out)


def _run_drivetrain(sc: Scenario) -> tuple[Trace, list[Event], Network, dict[str, Any]]:
    net = load_network(sc.network, inputs=sc.inputs)
    res = simulate(net, sc.duration, dt_out=1e-3)
    trace: Trace = {"t": res.t}
    _mech_trace(trace, net, res.w, res.a, res.modes, res.tau, res.constraint_torques)
    events = [(ev.t, ev.element, MODE_NAMES[ev.old], MODE_NAMES[ev.new]) for ev in res.events]
    return trace, events, net, dict(res.stats)


@dataclass
class LoopChoice:
    """How to close the loop, from the command line (None: as the scenario says)."""

    controller: str | None = None  # virtual | hardware
    bus: Any = None  # BusSpec
    realtime: bool = False


def run_scenario(
    sc: Scenario, model: str | None = None, loop: LoopChoice | None = None
) -> ScenarioResult:
    """Run the scenario on its model (or the one given) and check its expectations."""
    t0 = time.perf_counter()
    model = model or sc.model
    loop = loop or LoopChoice()
    # The command line chooses the controller of closed-loop scenarios only; an open-loop
    # scenario drives its actuators itself.
    controller = sc.controller if sc.controller == "none" else (loop.controller or sc.controller)
    emergency = None
    if model == "drivetrain":
        trace, events, net, stats = _run_drivetrain(sc)
    elif controller in ("virtual", "hardware"):
        from gbtest.loop import ClosedLoop, LoopOptions

        closed = ClosedLoop(
            sc.network, sc.inputs, LoopOptions(sc.calibration), sc.file, controller, loop.bus, model
        )
        trace = closed.run(sc.duration, realtime=loop.realtime)
        net = closed.plant.net
        events = mode_events(trace, net)
        stats = dict(closed.plant.stats)
        if closed.timing.steps:
            stats.update(closed.timing.summary())
        em = np.flatnonzero(trace["egs/emergency"] > 0.5)
        emergency = float(trace["t"][em[0]]) if len(em) else None
    else:
        plant = make_plant(model, sc.network, sc.inputs, sc.file, **sc.plant)
        trace = plant.run(sc.duration)
        net = plant.net
        events = mode_events(trace, net)
        stats = dict(plant.stats)
    seq = sequence(trace["gear/actual"])
    failures = check_expectations(sc, trace, seq, events, net)
    if sc.xfail:
        verdict = "xfail" if failures else "fail"
        if not failures:
            failures = [f"expected to fail ({sc.xfail}) but passed"]
    else:
        verdict = "fail" if failures else "pass"
    return ScenarioResult(
        sc, model, verdict, failures, seq, trace, events, time.perf_counter() - t0, emergency, stats
    )
