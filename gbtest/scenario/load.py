"""Scenario files: which plant, which inputs over time, and what must happen.

A scenario is data (TOML, read with the standard library), read against its fields
(``fields.py``), so that a wrong field gets one line naming the file, the field path and what
was expected, and every error of a file is reported together. Parsing does no physics: it
reads the circuit and network files only for the names they give (inputs, fault targets);
what needs the drivetrain solved is ``checks.py``'s, a pass of its own that the loading entry
points (``load_scenario``, ``load_scenarios``, ``load_document``) run after parsing.
"""

from __future__ import annotations

import hashlib
import json
import math
import tomllib
from collections.abc import Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from pathlib import Path
from typing import Any, cast

import numpy as np

from gbtest.can.bus import parse_bus
from gbtest.egs.calibration import load_calibration
from gbtest.errors import InputError
from gbtest.faults.catalogue import FaultInstance
from gbtest.faults.parse import parse_faults
from gbtest.hydraulics.actuation import SELECTOR_CODE
from gbtest.hydraulics.circuit import Circuit, load_circuit
from gbtest.mechanics.initial import InitialState
from gbtest.mechanics.loader import load_network
from gbtest.parameters import parse as parse_parameters
from gbtest.parameters import vehicle as vehicle_parameters
from gbtest.paths import beside_or_reference, is_dir, is_file, reference_dir, shown
from gbtest.plant.base import OUTPUT_S, input_range, plant_inputs
from gbtest.scenario.checks import check_scenario
from gbtest.scenario.fields import (
    DOCUMENT,
    HEAD,
    INITIAL,
    NEEDS_CONTROLLER,
    PLANT,
    VEHICLE,
    expect_table,
)
from gbtest.scenario.model import (
    DRIVER_INPUTS,
    MANUAL_GEAR,
    MAX_TRACE_BYTES,
    TRACE_BYTES_PER_SAMPLE,
    EmergencyExpectation,
    EventExpectation,
    Expectations,
    LimitExpectation,
    LoadEffectExpectation,
    Scenario,
    ShiftExpectation,
    WindowMax,
    manual_gate,
)
from gbtest.scenario.sweep import expand, variant_label
from gbtest.schema import Checked, Doc, Errors, SignalSpec, check_keys, did_you_mean, read_toml
from gbtest.signals import Constant, InputRef, Signal, Table
from gbtest.units import BAR

# a run's --parameters: a [parameters] table every scenario document read takes over its own
_OVERLAY: ContextVar[Doc | None] = ContextVar("gbtest_parameters_overlay", default=None)


def read_parameter_file(path: Path) -> Doc:
    """A parameter file's [parameters] table (what ``gbtest identify`` writes): the shape of
    its paths checked here, what they name where each scenario loads its files."""
    file = str(shown(path))
    data = read_toml(path, None)
    table = data.get("parameters")
    if not isinstance(table, dict) or set(data) - {"parameters"}:
        raise InputError(file, "", 'expected a file with one [parameters] table of "path" = value')
    parse_parameters(table, file)
    return table


@contextmanager
def parameters_from(table: Doc | None) -> Iterator[None]:
    """Every scenario file read inside takes ``table``'s parameters over its own."""
    token = _OVERLAY.set(table)
    try:
        yield
    finally:
        _OVERLAY.reset(token)


def read_scenario_file(path: Path) -> tuple[str, Doc]:
    """The file as it is shown in messages, and its TOML document (with a run's
    ``--parameters`` in, ``parameters_from``)."""
    file = str(shown(path))
    if is_dir(path):
        raise InputError(file, "", "is a folder, expected a scenario file")
    try:
        with path.open("rb") as f:
            data = tomllib.load(f)
            extra = _OVERLAY.get()
            if extra and "matrix" not in data:  # a sweep file's scenarios take them instead
                own = data.get("parameters", {})
                data["parameters"] = {**own, **extra} if isinstance(own, dict) else own
            return file, data
    except FileNotFoundError:
        raise InputError(file, "", "no such scenario file") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise InputError(file, "", f"not valid TOML (UTF-8): {exc}") from None


def load_scenario(path: str | Path) -> Scenario:
    """One scenario file (without a [sweep]; ``load_scenarios`` expands sweeps), parsed and
    checked."""
    file, data = read_scenario_file(Path(path))
    if "sweep" in data:
        raise InputError(file, "sweep", "a swept scenario has variants: use load_scenarios")
    return load_document(data, file)


def load_scenarios(path: str | Path) -> list[Scenario]:
    """The scenario of a file, or each variant of its [sweep]."""
    file, data = read_scenario_file(Path(path))
    return [sc for sc, _ in scenarios_of(data, file)]


def scenarios_of(data: Doc, file: str) -> list[tuple[Scenario, Doc]]:
    """The scenario of a document, or each variant of its [sweep] (named ``name[k=v,...]``),
    each with the document it was parsed from; parsed and checked, the errors of all the
    variants together, each line once."""
    errs = Errors(file, unique=True)
    out: list[tuple[Scenario, Doc]] = []
    docs = expand(data, file) if "sweep" in data else iter([({}, data)])
    for values, doc in docs:
        with errs.section():
            sc = load_document(doc, file)
            if values:
                sc.name, sc.variant = f"{sc.name}[{variant_label(values)}]", values
            out.append((sc, doc))
    errs.raise_any()
    return out


def load_document(doc: Doc, file: str) -> Scenario:
    """A scenario document parsed and checked against the drivetrain (``checks.py``)."""
    sc = parse_scenario(doc, file)
    check_scenario(sc)
    return sc


def parse_scenario(doc: Doc, file: str) -> Scenario:
    """A scenario document read against its fields (no physics: ``load_document`` checks it
    against the drivetrain too)."""
    sc = _parse_doc(doc, file)
    canonical = json.dumps(doc, sort_keys=True, default=str)
    sc.doc_sha256 = hashlib.sha256(canonical.encode()).hexdigest()
    return sc


def _parse_doc(data: Doc, file: str) -> Scenario:
    errs = Errors(file)
    check_keys(data, DOCUMENT, "", errs)
    raw = data.get("scenario")
    if not isinstance(raw, dict):
        raise InputError(file, "scenario", "missing the [scenario] table")
    head = HEAD.read(raw, "scenario", errs) or {}
    name, duration = head.get("name"), head.get("duration")
    network = _network(raw, head, errs)
    if errs and not (name and duration and network is not None and is_file(network)):
        errs.raise_any()  # the rest depends on them
    assert name is not None and duration is not None and network is not None
    model: str = head["model"]
    controller = str(head.get("controller", raw.get("controller", "none")))
    if controller != "none" and model == "drivetrain":
        errs.add("scenario.controller", "the closed loop needs a plant model")
    bus = head.get("bus")
    if bus is not None:
        with errs.section():
            parse_bus(bus, None, where=f"{file}: scenario.bus")
    plant = data.get("plant", {})
    if PLANT.read(plant, "plant", errs) is None:
        plant = {}
    circuit: Circuit | None = None
    if model != "drivetrain":
        with errs.section():
            circuit = load_circuit(network)
    calibration = _calibration(data.get("calibration", {}), file, controller, circuit, errs)
    inputs = _inputs(data.get("inputs", {}), model, network, circuit, controller, errs)
    vehicle_table = VEHICLE.read(data.get("vehicle", {}), "vehicle", errs) or {}
    vehicle = {k: v for k, v in vehicle_table.items() if v is not None}
    parameters = vehicle_parameters(vehicle, file)
    if "parameters" in data:
        with errs.section():
            parameters += parse_parameters(data["parameters"], file)
    oil_temp_c, initial = 80.0, None
    initial_table = INITIAL.read(data.get("initial", {}), "initial", errs)
    if initial_table is not None:
        oil_temp_c, initial = _initial(initial_table, inputs, controller, model, errs)
    _input_ranges(inputs, duration, errs)
    cycle_s = None
    if controller != "none" and circuit is not None:
        with errs.section():
            cycle_s = load_calibration(circuit.calibration, calibration, file).cycle_s
    _size(duration, plant, cycle_s, errs)
    expect = _expectations(data.get("expect", {}), duration, controller, errs)
    faults: list[FaultInstance] = []
    if model == "drivetrain" or circuit is not None:  # else the circuit's error is reported
        faults, fault_errors = parse_faults(data.get("fault"), file, duration, circuit)
        for e in fault_errors:
            errs.extend(e)
    for f in faults:
        if controller == "none" and f.spec.acts in ("sensor", "bus"):
            errs.add(f"fault[{f.index}]", f"{f.spec.key} acts on what a controller reads: it "
                     "needs controller = 'virtual'")  # fmt: skip
    errs.raise_any()
    return Scenario(
        file,
        name,
        head["description"],
        head["tags"],
        model,
        network,
        duration,
        inputs,
        expect,
        head.get("xfail"),
        dict(cast(dict[str, float | str], plant)),  # read by PLANT: numbers and a method
        controller,
        dict(calibration),
        faults,
        head["seed"],
        bus,
        oil_temp_c,
        initial=initial,
        vehicle=vehicle,
        parameters=parameters,
    )


def _input_ranges(inputs: dict[str, Signal], duration: float, errs: Errors) -> None:
    """Each input within the values it may take over the run (``plant.base.input_range``):
    sampled at its breakpoints (the extremes of tables, steps and ramps) and on a grid of at
    most 20001 instants (a sine's)."""
    grid = np.linspace(0.0, duration, min(int(duration / 1e-3) + 1, 20001))
    for name, sig in inputs.items():
        span = input_range(name)
        if span is None or isinstance(sig, InputRef):
            continue
        ts = np.union1d(grid, sig.discontinuities(-1.0, duration))
        ys = sig.sample(ts[ts >= 0.0])
        lo, hi = float(ys.min()), float(ys.max())
        if lo < span[0] or hi > span[1]:
            worst = lo if lo < span[0] else hi
            errs.add(f"inputs.{name}", f"expected values in [{span[0]:g}, {span[1]:g}], the "
                     f"signal reaches {worst:g}")  # fmt: skip


def _divides(step: float, span: float) -> bool:
    n = round(span / step)
    return n >= 1 and abs(n * step - span) <= 1e-9 * max(1.0, span)


def _size(duration: float, plant: object, cycle_s: float | None, errs: Errors) -> None:
    """A run whose trace would not fit in memory is refused before it starts, saying how
    much it would need; the run is a whole number of trace samples (ms), and a causal step
    divides them, the run and the controller's cycle."""
    samples = duration / OUTPUT_S  # the trace keeps a sample per ms, whatever the step
    need = samples * TRACE_BYTES_PER_SAMPLE
    if need > MAX_TRACE_BYTES:
        errs.add("scenario.duration", f"{duration:g} s is {samples:.3g} samples at 1 ms, about "
                 f"{need / 2**30:.3g} GiB of trace; expected at most "
                 f"{MAX_TRACE_BYTES / 2**30:g} GiB "
                 f"({MAX_TRACE_BYTES / TRACE_BYTES_PER_SAMPLE / 3.6e6:.2g} h)")  # fmt: skip
        return
    if not _divides(OUTPUT_S, duration):
        errs.add("scenario.duration", f"expected a whole number of ms, got {duration:g} s")
        return
    step = plant.get("step") if isinstance(plant, dict) else None
    spans = [("the 1 ms between trace samples", OUTPUT_S), ("the duration", duration)]
    if cycle_s is not None:
        spans.append((f"the controller's {cycle_s * 1e3:g} ms cycle", cycle_s))
    for what, span in spans:
        if step is not None and not _divides(float(step), span):
            errs.add("plant.step", f"expected a step that divides {what}, got {step:g} s")
            return


def _network(raw: Doc, head: Checked, errs: Errors) -> Path | None:
    """The drivetrain model's network, or a plant model's circuit (which names its network)."""
    model = head.get("model")
    if model is None:
        return None
    if model == "drivetrain":
        rel = head.get("network")
        if rel is None:
            if "network" not in raw:
                errs.add("scenario.network", "expected a string")
            return None
        network: Path = reference_dir() / rel
        if not is_file(network):
            errs.add("scenario.network", f"no network file {rel!r} in reference/")
        return network
    if "network" in raw:
        errs.add("scenario.network", "a plant model takes a circuit (which names its network)")
    circ = head.get("circuit")
    if circ is None:
        return None
    circuit = beside_or_reference(errs.file, circ)  # a gearbox of its own, or the reference's
    if not is_file(circuit):
        errs.add(
            "scenario.circuit", f"no circuit file {circ!r} beside the scenario or in reference/"
        )
    return circuit


def _calibration(
    raw: object, file: str, controller: str, circuit: Circuit | None, errs: Errors
) -> Doc:
    """[calibration]: overrides of the virtual EGS's calibration, checked against it."""
    if not isinstance(raw, dict):
        errs.add("calibration", "expected tables of EGS calibration overrides")
        return {}
    if raw and controller != "virtual":
        errs.add("calibration", "calibration overrides need controller = 'virtual'")
    elif raw and circuit is not None:  # else the circuit's error is reported
        with errs.section():
            load_calibration(circuit.calibration, raw, file)
    return raw


def _inputs(
    raw: object,
    model: str,
    network: Path,
    circuit: Circuit | None,
    controller: str,
    errs: Errors,
) -> dict[str, Signal]:
    if not isinstance(raw, dict):
        errs.add("inputs", "expected a table of input signals")
        return {}
    known: set[str] = set(DRIVER_INPUTS)
    if controller == "none":
        with errs.section():
            known = _known_inputs(model, network, circuit)
    inputs: dict[str, Signal] = {}
    for k, v in raw.items():
        where = f"inputs.{k}"
        if k not in known:
            errs.add(where, f"unknown input; {did_you_mean(k, known)}expected one of "
                     f"{', '.join(sorted(known))}")  # fmt: skip
        elif k == "selector":
            with errs.section():
                inputs[k], manual = _selector(v, errs.file, controller != "none")
                if manual is not None:
                    inputs[MANUAL_GEAR] = manual
        else:
            signal = SignalSpec().read(v, where, errs)
            if signal is not None:
                inputs[k] = signal
    return inputs


def _known_inputs(model: str, network: Path, circuit: Circuit | None) -> set[str]:
    """The inputs the scenario's plant or network has (none where its circuit is broken)."""
    if model == "drivetrain":
        return set(load_network(network).meta["inputs"])
    return plant_inputs(circuit) if circuit is not None else set()


def _initial(
    t: Checked, inputs: dict[str, Signal], controller: str, model: str, errs: Errors
) -> tuple[float, InitialState | None]:
    """The [initial] conditions: the oil's temperature at the start (the plant's, which its
    sensor reads), road grade, and a rolling start (speed and gear; ``checks.py`` checks it
    against the drivetrain)."""
    oil = 80.0
    if t["oil_temp_c"] is not None:
        oil = t["oil_temp_c"]
        if model == "drivetrain":
            errs.add("initial.oil_temp_c", "a drivetrain network has no oil: the oil's "
                     "temperature needs a plant (a circuit file)")  # fmt: skip
    if t["grade_pct"] is not None:
        if "road/grade" in inputs:
            errs.add("initial.grade_pct", "the inputs give road/grade already: give one of them")
        else:
            inputs["road/grade"] = Constant(t["grade_pct"] / 100.0)
    speed, gear = t["speed_kmh"], t["gear"]
    if speed is None and gear is None:
        return oil, None
    if model == "drivetrain":
        where = "initial.speed_kmh" if speed is not None else "initial.gear"
        errs.add(where, "a rolling start needs the causal or acausal plant model")
        return oil, None
    if gear is None:
        errs.add("initial.gear", 'expected the gear the run starts in, e.g. "4"')
        return oil, None
    return oil, InitialState((speed or 0.0) / 3.6, gear)


def _expectations(raw: object, duration: float, controller: str, errs: Errors) -> Expectations:
    if not isinstance(raw, dict):
        errs.add("expect", "expected a table")
        return Expectations()
    if controller == "none":
        for key, reason in NEEDS_CONTROLLER.items():
            if key in raw:
                errs.add(f"expect.{key}", reason)
        raw = {k: v for k, v in raw.items() if k not in NEEDS_CONTROLLER}
    ex = expect_table(duration).read(raw, "expect", errs) or {}
    jerk = ex.get("max_jerk")
    emergency = _emergency(ex.get("emergency"))
    return Expectations(
        gear_sequence=ex.get("gear_sequence"),
        events=[
            EventExpectation(e["element"], e["to"], e["after"], e["before"], e["id"])
            for e in ex.get("event", [])
        ],
        limits=[_limit(lim) for lim in ex.get("limit", [])],
        shifts=[
            ShiftExpectation(s["from"], s["to"], s["min_s"], s["max_s"], s["id"])
            for s in ex.get("shift", [])
        ],
        max_jerk=(
            WindowMax(jerk["max"], jerk["after"], jerk["before"], jerk["id"]) if jerk else None
        ),
        emergency=emergency,
        no_shift_in_emergency=ex.get("no_shift_in_emergency", False),
        no_tie_up=ex.get("no_tie_up", False),
        shift_limits=ex.get("shift_limits", False),
        load_effects=[
            LoadEffectExpectation(
                e["filling"],
                e["signal"],
                _pascal(e["min_depth"], e["min_depth_bar"]),
                e["after"],
                e["before"],
                e["id"],
            )
            for e in ex.get("load_effect", [])
        ],
        ids=_ids(ex, raw, errs),
    )


def _ids(ex: Checked, raw: dict[str, Any], errs: Errors) -> dict[str, str]:
    """[expect.ids]: each names an expectation the file gives, and one without an id of
    its own (max_jerk and emergency as tables take ``id`` there)."""
    out: dict[str, str] = {}
    for key, req in (ex.get("ids") or {}).items():
        if req is None:
            continue
        where = f"expect.ids.{key}"
        given = raw.get(key)
        if given is None or (given is False and key != "emergency"):
            errs.add(where, f"names {key}, which [expect] does not give")
        elif isinstance(given, dict) and "id" in given:
            errs.add(where, f"{key} has an id of its own (expect.{key}.id); give one of them")
        else:
            out[key] = req
    return out


def _pascal(pa: float | None, bar: float | None) -> float:
    """A pressure given in Pa or in bar (the field check asks for one of them)."""
    return pa if pa is not None else 1e5 * (bar or 0.0)


def _emergency(t: Checked | None) -> EmergencyExpectation | None:
    """None: no expectation; {} (``emergency = false``): never; else entered in a window."""
    if t is None:
        return None
    if not t:
        return EmergencyExpectation(never=True)
    return EmergencyExpectation(False, t["after"], t["within"], t["fault_code"], t["id"])


def _limit(lim: Checked) -> LimitExpectation:
    bounds: list[float | None] = []
    for key in ("min", "max"):
        bar = lim[f"{key}_bar"]
        bounds.append(lim[key] if lim[key] is not None else None if bar is None else BAR * bar)
    in_bar = lim["min_bar"] is not None or lim["max_bar"] is not None
    unit, scale = ("bar", BAR) if in_bar else ("", 1.0)
    return LimitExpectation(
        lim["signal"], bounds[0], bounds[1], lim["after"], lim["before"], unit, scale, lim["id"]
    )


def _selector(
    spec: Any,  # a TOML value as it is: checked below
    file: str,
    closed_loop: bool,
) -> tuple[Signal, Signal | None]:
    """The lever: "D" or steps [[0.0, "N"], [1.0, "D"], [9.0, "M3"]]. The valve body sees D
    in the manual gate (its shifts are electronic); the gear asked for there is a second
    signal, read only by the controller (None when the lever never goes there)."""
    where = "inputs.selector"
    if isinstance(spec, str):
        spec = [[0.0, spec]]
    ok = (
        isinstance(spec, list)
        and spec
        and all(isinstance(s, list) and len(s) == 2 and _time(s[0]) for s in spec)
    )
    if not ok:
        raise InputError(
            file, where, 'expected "D" or steps [[0.0, "N"], [1.0, "D"]] at finite times in s'
        )
    times: list[float] = []
    codes: list[float] = []
    gears: list[float] = []
    for t, pos in spec:
        if not isinstance(pos, str) or (pos not in SELECTOR_CODE and not manual_gate(pos)):
            raise InputError(
                file, where, f"lever position {pos!r}: expected P, R, N, D or M1, M2, ... "
                "(the manual gate: that gear)",
            )  # fmt: skip
        if manual_gate(pos) and not closed_loop:
            raise InputError(file, where, f"{pos}: the manual gate needs controller = 'virtual'")
        if times and t < times[-1]:
            raise InputError(file, where, "step times must not decrease")
        if times:
            times.append(float(t))
            codes.append(codes[-1])
            gears.append(gears[-1])
        times.append(float(t))
        codes.append(SELECTOR_CODE.get(pos, SELECTOR_CODE["D"]))
        gears.append(float(manual_gate(pos)))
    manual = Table(times, gears) if any(gears) else None
    return Table(times, codes), manual


def _time(v: object) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _no_project() -> str:
    """A hint where the working directory is no gbtest project (an installed gbtest run
    elsewhere): paths name files here, never the examples the package carries."""
    if is_dir("scenarios"):
        return ""
    return " (no scenarios/ here: `gbtest init DIR` makes a project with the examples)"


def collect(paths: list[str]) -> list[Path]:
    """Scenario files from files, folders (all *.toml inside, sorted) and glob patterns."""
    out: list[Path] = []
    for p in paths:
        path = Path(p)
        if is_dir(path):
            out += sorted(path.rglob("*.toml"))
        elif is_file(path):
            out.append(path)
        else:
            matches = sorted(Path().glob(p)) if any(c in p for c in "*?[") else []
            if not matches:
                raise InputError(p, "", "no such scenario file or folder" + _no_project())
            out += [m for m in matches if is_file(m)]
    return list(dict.fromkeys(out))
