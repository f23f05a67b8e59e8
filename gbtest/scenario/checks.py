"""The drivetrain checks of a parsed scenario: what its fields cannot say alone, because the
answer needs the drivetrain built and solved. A pass of its own after parsing, which
``gbtest check`` and ``gbtest run`` both go through (``load.load_document``).

A rolling start (``[initial]`` speed and gear): the gear is one of the network's gearbox, the
lever at t = 0 matches it, the drivetrain can take it (``mechanics.initial.rolling_start``:
the engine neither over-revs nor stalls, no freewheel overruns), and the virtual EGS can tell
it from its speed sensors at power-on.
"""

from __future__ import annotations

from functools import cache

from gbtest.egs.calibration import RPM, Calibration, load_calibration
from gbtest.errors import InputError
from gbtest.hydraulics.actuation import SELECTOR_CODE
from gbtest.hydraulics.circuit import load_circuit
from gbtest.mechanics.gearbox import gearbox_of
from gbtest.mechanics.initial import InitialState, rolling_start
from gbtest.mechanics.loader import load_network
from gbtest.scenario.model import Scenario
from gbtest.schema import Errors, did_you_mean


def check_scenario(sc: Scenario) -> None:
    """Every drivetrain check of the scenario; its errors raised together."""
    errs = Errors(sc.file)
    with errs.section():
        references(sc, errs)
    if sc.parameters:
        with errs.section():
            parameters(sc)
    if sc.initial is not None:
        with errs.section():
            rolling(sc, sc.initial)
    errs.raise_any()


@cache
def _names(model: str, file: str) -> tuple[list[str], list[str]]:
    """What expectations may name in a drivetrain file (a network, or a circuit that names
    one): each friction element and freewheel, and the gears as a run names them (its
    neutral N, whatever the shift table calls it). Once per file: a sweep's variants share
    it."""
    net = load_network(file if model == "drivetrain" else load_circuit(file).mechanics)
    elements = sorted({n for e in net.friction for n in (e.name, e.freewheel) if n})
    gears = ["N" if g.neutral else name for name, g in gearbox_of(net).gears.items()]
    return elements, gears


def references(sc: Scenario, errs: Errors) -> None:
    """The elements and gears the expectations name are the drivetrain's (the signals they
    name are the trace's: ``run.dry``)."""
    ex = sc.expect
    for i, le in enumerate(ex.load_effects):
        where = f"expect.load_effect[{i}]"
        if sc.model == "drivetrain":
            errs.add(
                where, "the drivetrain model has no hydraulics: the load effect needs a circuit"
            )
            continue
        cylinders = [c.name for c in load_circuit(str(sc.network)).cylinders]
        if le.filling not in cylinders:
            hint = did_you_mean(le.filling, cylinders)
            errs.add(f"{where}.filling", f"unknown cylinder {le.filling!r}; {hint}expected one "
                     f"of {', '.join(cylinders)}")  # fmt: skip
    if not (ex.events or ex.gear_sequence or ex.shifts):
        return
    names, gears = _names(sc.model, str(sc.network))
    for i, ev in enumerate(ex.events):
        if ev.element not in names:
            hint = did_you_mean(ev.element, names)
            why = f"unknown element {ev.element!r}; {hint}expected one of {', '.join(names)}"
            errs.add(f"expect.event[{i}].element", why)
    for i, g in enumerate(ex.gear_sequence or []):
        if g not in gears:
            errs.add(f"expect.gear_sequence[{i}]", f"{g}: the gearbox has {', '.join(gears)}")
    for i, sh in enumerate(ex.shifts):
        for end, g in (("from", sh.frm), ("to", sh.to)):
            if g not in gears:
                errs.add(f"expect.shift[{i}].{end}", f"{g}: the gearbox has {', '.join(gears)}")


def parameters(sc: Scenario) -> None:
    """The fields ``[vehicle]`` and ``[parameters]`` set are fields of the scenario's files,
    and their values what those fields take: the files are loaded with them."""
    if sc.model == "drivetrain":
        for o in sc.parameters.of("circuit"):
            raise o.fail("the drivetrain model has no circuit: expected a network. path")
        load_network(sc.network, None, sc.parameters)
        return
    circuit = load_circuit(sc.network, sc.parameters)
    load_network(circuit.mechanics, None, sc.parameters)


def rolling(sc: Scenario, state: InitialState) -> None:
    """A rolling start, checked against the drivetrain, the lever and the controller."""
    file = sc.file
    circuit = load_circuit(sc.network, sc.parameters)
    net = load_network(circuit.mechanics, sc.inputs, sc.parameters)
    gears = list(gearbox_of(net).gears)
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
