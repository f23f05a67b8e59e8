"""The drivetrain checks of a parsed scenario: what its fields cannot say alone, because the
answer needs the drivetrain built and solved. A pass of its own after parsing, which
``gbtest check`` and ``gbtest run`` both go through (``load.load_document``).

A rolling start (``[initial]`` speed and gear): the gear is one of the network's gearbox, the
lever at t = 0 matches it, the drivetrain can take it (``mechanics.initial.rolling_start``:
the engine neither over-revs nor stalls, no freewheel overruns), and the virtual EGS can tell
it from its speed sensors at power-on.
"""

from __future__ import annotations

from gbtest.egs.calibration import RPM, Calibration, load_calibration
from gbtest.errors import InputError
from gbtest.hydraulics.actuation import SELECTOR_CODE
from gbtest.hydraulics.circuit import load_circuit
from gbtest.mechanics.gearbox import gearbox_of
from gbtest.mechanics.initial import InitialState, rolling_start
from gbtest.mechanics.loader import load_network
from gbtest.mechanics.network import Network
from gbtest.mechanics.vehicle import overrides as vehicle_overrides
from gbtest.scenario.model import Scenario
from gbtest.schema import Errors, did_you_mean


def check_scenario(sc: Scenario) -> None:
    """Every drivetrain check of the scenario; its errors raised together."""
    errs = Errors(sc.file)
    with errs.section():
        references(sc, errs)
    if sc.initial is not None:
        with errs.section():
            rolling(sc, sc.initial)
    errs.raise_any()


def network_of(sc: Scenario) -> Network:
    """The scenario's drivetrain: its network, or the one its circuit names."""
    if sc.model == "drivetrain":
        return load_network(sc.network)
    return load_network(load_circuit(sc.network).mechanics)


def element_names(net: Network) -> list[str]:
    """What an event may name: each friction element and freewheel."""
    return sorted({n for e in net.friction for n in (e.name, e.freewheel) if n})


def references(sc: Scenario, errs: Errors) -> None:
    """The elements and gears the expectations name are the drivetrain's (the signals they
    name are the trace's: ``run.dry``)."""
    ex = sc.expect
    if not (ex.events or ex.gear_sequence or ex.shifts):
        return
    net = network_of(sc)
    names = element_names(net)
    for i, ev in enumerate(ex.events):
        if ev.element not in names:
            hint = did_you_mean(ev.element, names)
            why = f"unknown element {ev.element!r}; {hint}expected one of {', '.join(names)}"
            errs.add(f"expect.event[{i}].element", why)
    # a run names its neutral gear N, whatever the shift table calls it
    gears = ["N" if g.neutral else name for name, g in gearbox_of(net).gears.items()]
    for i, g in enumerate(ex.gear_sequence or []):
        if g not in gears:
            errs.add(f"expect.gear_sequence[{i}]", f"{g}: the gearbox has {', '.join(gears)}")
    for i, sh in enumerate(ex.shifts):
        for end, g in (("from", sh.frm), ("to", sh.to)):
            if g not in gears:
                errs.add(f"expect.shift[{i}].{end}", f"{g}: the gearbox has {', '.join(gears)}")


def rolling(sc: Scenario, state: InitialState) -> None:
    """A rolling start, checked against the drivetrain, the lever and the controller."""
    file = sc.file
    circuit = load_circuit(sc.network)
    net = load_network(circuit.mechanics, sc.inputs, vehicle_overrides(sc.vehicle))
    # a run names its neutral gear N, whatever the shift table calls it
    gears = ["N" if g.neutral else name for name, g in gearbox_of(net).gears.items()]
    if state.gear not in gears:
        raise InputError(file, "initial.gear", f"expected one of {', '.join(gears)}")
    lever = {"R": "R"}.get(state.gear, "D" if state.gear.isdigit() else None)
    sel = sc.inputs.get("selector")
    at_0 = sel.value(0.0) if sel is not None else SELECTOR_CODE["N"]
    if lever is not None and at_0 != SELECTOR_CODE[lever]:
        raise InputError(
            file, "initial.gear", f"gear {state.gear} needs the selector in {lever} at t = 0"
        )
    try:
        rs = rolling_start(net, state)
    except ValueError as exc:
        # at rest, what the drivetrain cannot take is the gear; rolling, the speed
        where = "initial.speed_kmh" if state.speed_mps > 0.0 else "initial.gear"
        raise InputError(file, where, str(exc)) from None
    if sc.controller == "virtual" and state.gear != "N":
        cal = load_calibration(circuit.calibration, sc.calibration, file)
        recognisable(rs.w[net.index[gearbox_of(net).output]], state.gear, cal, file)


def recognisable(w_out: float, gear: str, cal: Calibration, file: str) -> None:
    """The virtual EGS takes a gear at power-on only where it can tell it from its speed
    sensors (forward, above its start-up output speed); else it starts in N."""
    least = cal.startup["min_output_rpm"]
    if gear == "R":
        raise InputError(
            file,
            "initial.gear",
            "the virtual EGS's speed sensors have no direction, so it cannot take R at "
            "power-on: start at rest in N and shift to R",
        )
    if w_out < least * RPM:
        raise InputError(
            file,
            "initial.speed_kmh",
            f"the virtual EGS takes a gear at power-on only rolling, above {least:g} rpm "
            f"output speed ({abs(w_out) / RPM:.0f} rpm here): start faster, or at rest in N",
        )
