"""Run one scenario on its plant and record the trace under the common signal names."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import can
import numpy as np

from gbtest.can.bus import BusSpec, parse_bus
from gbtest.faults.effects import Injection
from gbtest.hydraulics.circuit import load_circuit
from gbtest.mechanics.friction import MODE_NAMES
from gbtest.mechanics.loader import load_network
from gbtest.mechanics.network import Network
from gbtest.mechanics.simulate import simulate
from gbtest.plant.base import mech_trace
from gbtest.plant.models import make_plant, options_for
from gbtest.run.closed_loop import ClosedLoop, ControllerSilent, LoopOptions
from gbtest.run.io_unit import IoUnit
from gbtest.run.realtime import RtSettings
from gbtest.run.start import rolling
from gbtest.scenario.model import Scenario
from gbtest.schema import Entry
from gbtest.scoring.expectations import (
    Event,
    emergency_entry,
    expectation_checks,
    gear_names,
    settings,
)
from gbtest.scoring.golden import GoldenScore
from gbtest.scoring.kpis import shift_kpis
from gbtest.scoring.load_effect import Sag, load_effect, load_effect_checks, reported_depth
from gbtest.scoring.results import CheckResult, failures_of
from gbtest.scoring.shift_limits import shift_limit_checks
from gbtest.trace import Trace

# solver and timing numbers of a run, and the digest of its trace
Stats = dict[str, float | str]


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
    stats: Stats = field(default_factory=dict)
    shifts: list[Entry] = field(default_factory=list)  # KPIs per shift
    seed: int = 0  # the seed the run used
    controller: str = "none"  # the controller it ran against
    # written where the scenario ran (a worker process), so the trace need not travel back
    trace_file: Path | None = None  # the stored trace gbtest reads back (NPZ if written)
    trace_files: dict[str, Path] = field(default_factory=dict)  # every one, by format
    plot_svg: str | None = None  # its plots for report.html
    can_messages: list[can.Message] = field(default_factory=list)  # the closed loop's bus traffic
    can_log: dict[str, Path] = field(default_factory=dict)  # the stored CAN log, by format
    can_start: float = 0.0  # epoch time (s) of the run's t = 0: the CAN log's absolute time
    against: GoldenScore | None = None  # deviations from the golden trace
    # a paced run's (hardware or --realtime): deadline statistics, frames the bus did not take
    realtime: dict[str, object] | None = None
    # the virtual EGS's fill adaptation: what it learned (as [calibration.adaptation.fast_fill_s]
    # takes it) and each change, shift by shift
    adaptation: Entry | None = None
    # where a pressure sagged below its set point while an element filled (the load effect)
    load_effect: list[Sag] = field(default_factory=list)
    # every check of its expectations, passed or failed (``failures``: the failed ones' words)
    checks: list[CheckResult] = field(default_factory=list)


def sequence(gear_codes: np.ndarray, t: np.ndarray | None = None) -> list[str]:
    """The gears engaged, in order (shifting samples left out). With the sample times, a gear
    counts only when it holds for the minimum dwell of ``reference/scoring.toml``: the
    freewheel may lock for a moment inside a shift without 1st being engaged."""
    names = gear_names(gear_codes)
    dwell = settings()["gear_sequence"]["min_dwell_s"] if t is not None else 0.0
    seq: list[str] = []
    i = 0
    while i < len(names):
        j = i
        while j + 1 < len(names) and names[j + 1] == names[i]:
            j += 1
        held = float(t[j] - t[i]) if t is not None else 0.0
        last = j == len(names) - 1
        if names[i] != "-" and (held >= dwell or last) and (not seq or seq[-1] != names[i]):
            seq.append(names[i])
        i = j + 1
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


def _run_drivetrain(sc: Scenario) -> tuple[Trace, list[Event], Network, Stats]:
    net = load_network(sc.network, sc.inputs, sc.parameters)
    res = simulate(net, sc.duration, dt_out=1e-3)
    trace: Trace = {"t": res.t}
    mech_trace(trace, net, res.w, res.a, res.modes, res.tau, res.constraint_torques)
    events = [(ev.t, ev.element, MODE_NAMES[ev.old], MODE_NAMES[ev.new]) for ev in res.events]
    return trace, events, net, dict(res.stats)


@dataclass
class LoopChoice:
    """How to close the loop, from the command line (None: as the scenario says)."""

    controller: str | None = None  # virtual | hardware
    bus: BusSpec | None = None
    realtime: bool = False
    seed: int | None = None  # overrides the scenario's seed
    rt: RtSettings = field(default_factory=RtSettings)  # a paced run's real-time settings


def _run_open_loop(sc: Scenario, model: str, seed: int) -> tuple[Trace, Network, Stats]:
    """The plant driven by the scenario's input signals through the I/O unit (its electrical
    faults force the actuator inputs); the plant makes the plant faults' switches."""
    inject = Injection(sc.faults, seed)
    io = IoUnit(load_circuit(sc.network, sc.parameters), inject)
    plant = make_plant(
        model, sc.network, io.input_signals(sc.inputs), sc.file, parameters=sc.parameters,
        options=options_for(model, sc.plant), oil_temp_c=sc.oil_temp_c,
    )  # fmt: skip
    # those due at t = 0 act at once: while the hydraulics settle, as in the closed loop
    plant.schedule_faults(inject.plant_schedule())
    if sc.initial is not None:
        rolling(plant, sc.initial, sc.faults, sc.file, lambda: None, "the inputs at t = 0")
    return plant.run(sc.duration), plant.net, dict(plant.stats)


def passed_unexpectedly(sc: Scenario) -> str:
    """The failure of an expected failure that passed."""
    return f"expected to fail ({sc.xfail}) but passed"


def judged(sc: Scenario, failures: list[str]) -> tuple[str, list[str]]:
    """The verdict of a run with these failures, and its failures as reported: an expected
    failure (``xfail``) that failed is one, and one that passed fails."""
    if not sc.xfail:
        return ("fail" if failures else "pass"), failures
    return ("xfail", failures) if failures else ("fail", [passed_unexpectedly(sc)])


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
    realtime: dict[str, object] | None = None
    adaptation: Entry | None = None
    can_messages: list[can.Message] = []
    can_start = 0.0
    seed = loop.seed if loop.seed is not None else sc.seed
    if model == "drivetrain":
        trace, events, net, stats = _run_drivetrain(sc)
    elif controller in ("virtual", "hardware"):
        opts = LoopOptions(
            sc.calibration, sc.faults, seed, sc.oil_temp_c, sc.initial, sc.parameters,
            options_for(model, sc.plant), rt=loop.rt,
        )  # fmt: skip
        bus = loop.bus
        if bus is None and sc.bus is not None and controller == "hardware":
            bus = parse_bus(sc.bus)
        closed = ClosedLoop(sc.network, sc.inputs, opts, sc.file, controller, bus, model)
        can_start = time.time()
        try:
            trace = closed.run(sc.duration, realtime=loop.realtime)
        except ControllerSilent as exc:
            exc.can_messages, exc.can_start = closed.recorder.messages, can_start
            raise
        net = closed.plant.net
        events = mode_events(trace, net)
        stats = dict(closed.plant.stats)
        realtime = closed.realtime_stats()
        if closed.fault_bus is not None:
            stats["can_frames_dropped"] = len(closed.fault_bus.dropped)
            stats["can_frames_delayed"] = closed.fault_bus.delayed
        emergency = emergency_entry(trace)
        can_messages = closed.recorder.messages
        adaptation = closed.adaptation()
    else:
        trace, net, stats = _run_open_loop(sc, model, seed)
        events = mode_events(trace, net)
    seq = sequence(trace["gear/actual"], trace["t"])
    checks = expectation_checks(sc, trace, seq, events, net)
    kpis = shift_kpis(trace, net)
    if sc.expect.shift_limits:
        checks += shift_limit_checks(kpis, sc.expect.ids.get("shift_limits"))
    shifts = [k.as_dict() for k in kpis]
    sags: list[Sag] = []
    if model != "drivetrain":
        sags = load_effect(load_circuit(sc.network, sc.parameters), trace, min_depth=0.0)
        checks += load_effect_checks(sc.expect.load_effects, sags)
        sags = [s for s in sags if s.depth >= reported_depth()]
    verdict, failures = judged(sc, failures_of(checks))
    return ScenarioResult(
        sc,
        model,
        verdict,
        failures,
        seq,
        trace,
        events,
        time.perf_counter() - t0,
        emergency,
        stats,
        shifts,
        can_messages=can_messages,
        seed=seed,
        controller=controller,
        realtime=realtime,
        adaptation=adaptation,
        load_effect=sags,
        can_start=can_start,
        checks=checks,
    )
