"""Scenario files: which plant, which inputs over time, and what must happen.

A scenario is data (TOML, read with the standard library) and is validated here, so that a
wrong field gets one line naming the file, the field path and what was expected.
"""

from __future__ import annotations

import difflib
import hashlib
import json
import math
import tomllib
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from gbtest.egs.calibration import Calibration
from gbtest.errors import InputError, InputErrors
from gbtest.faults.catalogue import FaultInstance
from gbtest.faults.parse import parse_faults
from gbtest.hydraulics.actuation import SELECTOR_CODE
from gbtest.hydraulics.circuit import load_circuit
from gbtest.mechanics.gearbox import gearbox_of
from gbtest.mechanics.initial import InitialState, rolling_start
from gbtest.mechanics.loader import load_network
from gbtest.mechanics.vehicle import overrides as vehicle_overrides
from gbtest.paths import reference_dir, shown
from gbtest.plant.base import plant_inputs
from gbtest.scenario.model import (
    CONTROLLERS,
    DEFAULT_CIRCUIT,
    DRIVER_INPUTS,
    GEARS,
    MANUAL_GATES,
    MANUAL_GEAR,
    MODE_BY_NAME,
    MODELS,
    PLANT_OPTIONS,
    EmergencyExpectation,
    EventExpectation,
    Expectations,
    LimitExpectation,
    Scenario,
    ShiftExpectation,
    WindowMax,
)
from gbtest.signals import Constant, Signal, Table, parse_signal


class _Errors:
    """Collects the errors of one file, so that all of them are reported together."""

    def __init__(self) -> None:
        self.items: list[InputError] = []

    @contextmanager
    def section(self) -> Iterator[None]:
        try:
            yield
        except InputErrors as exc:
            self.items += exc.errors
        except InputError as exc:
            self.items.append(exc)

    def raise_any(self) -> None:
        if len(self.items) == 1:
            raise self.items[0]
        if self.items:
            raise InputErrors(self.items)


def _get(d: dict[str, Any], key: str, kind: type | tuple[type, ...], file: str, where: str) -> Any:
    v = d.get(key)
    if isinstance(v, bool) and kind is not bool:
        raise InputError(file, f"{where}{key}", f"expected {_kind_name(kind)}")
    if v is None or not isinstance(v, kind):
        raise InputError(file, f"{where}{key}", f"expected {_kind_name(kind)}")
    return v


def _kind_name(kind: type | tuple[type, ...]) -> str:
    names = {str: "a string", float: "a number", int: "a number", list: "a list", dict: "a table"}
    kinds = kind if isinstance(kind, tuple) else (kind,)
    return " or ".join(dict.fromkeys(names.get(k, k.__name__) for k in kinds))


def _number(v: Any, file: str, where: str, what: str = "a number") -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise InputError(file, where, f"expected {what}")
    return float(v)


def _window(d: dict[str, Any], file: str, where: str, duration: float) -> tuple[float, float]:
    after = d.get("after", 0.0)
    before = d.get("before", duration)
    for key, v in (("after", after), ("before", before)):
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise InputError(file, f"{where}.{key}", "expected a time in s")
    if not 0.0 <= after <= before <= duration:
        raise InputError(
            file,
            where,
            f"time window [{after:g}, {before:g}] s must lie within the run [0, {duration:g}] s",
        )
    return float(after), float(before)


def _only(d: dict[str, Any], allowed: set[str], file: str, where: str) -> None:
    for key in d:
        if key not in allowed:
            close = difflib.get_close_matches(key, sorted(allowed), n=1)
            hint = f"did you mean {close[0]}? " if close else ""
            expected = ", ".join(sorted(allowed))
            raise InputError(file, f"{where}{key}", f"unknown field; {hint}expected {expected}")


def _misspelt(d: dict[str, Any], key: str, allowed: set[str]) -> bool:
    """A missing key that an unknown one is a misspelling of (reported once, as unknown)."""
    unknown = [k for k in d if k not in allowed]
    return key not in d and any(difflib.get_close_matches(k, [key], n=1) for k in unknown)


def _read(path: Path) -> tuple[str, dict[str, Any]]:
    file = str(shown(path))
    if path.is_dir():
        raise InputError(file, "", "is a folder, expected a scenario file")
    try:
        with path.open("rb") as f:
            return file, tomllib.load(f)
    except FileNotFoundError:
        raise InputError(file, "", "no such scenario file") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise InputError(file, "", f"not valid TOML (UTF-8): {exc}") from None


def load_scenario(path: str | Path) -> Scenario:
    """One scenario file (without a [sweep]; ``load_scenarios`` expands sweeps)."""
    file, data = _read(Path(path))
    if "sweep" in data:
        raise InputError(file, "sweep", "a swept scenario has variants: use load_scenarios")
    return _parse(data, file)


def load_scenarios(path: str | Path) -> list[Scenario]:
    """The scenario of a file, or each variant of its [sweep]."""
    file, data = _read(Path(path))
    if "sweep" not in data:
        return [_parse(data, file)]
    from gbtest.scenario.sweep import expand

    out: list[Scenario] = []
    errs = _Errors()
    for values, variant in expand(data, file):
        with errs.section():
            sc = _parse(variant, file)
            label = ",".join(f"{k.split('.')[-1]}={v}" for k, v in values.items())
            sc.name, sc.variant = f"{sc.name}[{label}]", values
            out.append(sc)
    errs.raise_any()
    return out


def _parse(data: dict[str, Any], file: str) -> Scenario:
    sc = _parse_doc(data, file)
    canonical = json.dumps(data, sort_keys=True, default=str)
    sc.doc_sha256 = hashlib.sha256(canonical.encode()).hexdigest()
    return sc


def _parse_doc(data: dict[str, Any], file: str) -> Scenario:
    errs = _Errors()
    allowed = {"scenario", "inputs", "expect", "plant", "calibration", "fault", "initial", "sweep",
               "vehicle"}  # fmt: skip
    with errs.section():
        _only(data, allowed, file, "")
    sc = data.get("scenario")
    if not isinstance(sc, dict):
        raise InputError(file, "scenario", "missing the [scenario] table")
    # name, model, network, duration: the rest depends on them
    name, model, network, duration, head_errors = _head(sc, file)
    errs.items += head_errors
    if head_errors and not (name and duration > 0.0 and network.is_file()):
        errs.raise_any()
    description = sc.get("description", "")
    tags: list[str] = []
    with errs.section():
        tags = sc.get("tags", [])
        if not isinstance(tags, list) or not all(isinstance(t, str) for t in tags):
            raise InputError(file, "scenario.tags", "expected a list of strings")
    controller = "none"
    with errs.section():
        controller = sc.get("controller", "none")
        if controller not in CONTROLLERS:
            raise InputError(
                file, "scenario.controller", f"expected one of {', '.join(CONTROLLERS)}"
            )
        if controller != "none" and model == "drivetrain":
            raise InputError(file, "scenario.controller", "the closed loop needs a plant model")
    seed = 0
    with errs.section():
        seed = sc.get("seed", 0)
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise InputError(file, "scenario.seed", "expected an integer >= 0")
    bus = None
    with errs.section():
        bus = sc.get("bus")
        if bus is not None:
            from gbtest.can.bus import parse_bus

            if not isinstance(bus, str):
                raise InputError(file, "scenario.bus", "expected INTERFACE:CHANNEL")
            parse_bus(bus, None, where=f"{file}: scenario.bus")
    xfail = None
    with errs.section():
        xfail = sc.get("xfail")
        if xfail is not None and not isinstance(xfail, str):
            raise InputError(file, "scenario.xfail", "expected the reason (a string)")
    calibration: dict[str, Any] = {}
    cal: Calibration | None = None  # loaded with the overrides, if there are any
    with errs.section():
        calibration = data.get("calibration", {})
        if not isinstance(calibration, dict):
            raise InputError(file, "calibration", "expected tables of EGS calibration overrides")
        if calibration and controller != "virtual":
            raise InputError(
                file, "calibration", "calibration overrides need controller = 'virtual'"
            )
        if calibration:
            from gbtest.egs.calibration import load_calibration
            from gbtest.paths import reference_file

            cal = load_calibration(reference_file("egs", "calibration.toml"), calibration, file)
    plant: dict[str, Any] = {}
    with errs.section():
        plant = _plant_options(data.get("plant", {}), file)
    inputs: dict[str, Signal] = {}
    with errs.section():
        inputs = _inputs(data.get("inputs", {}), file, model, network, controller, errs)
    vehicle: dict[str, float] = {}
    with errs.section():
        vehicle = _vehicle(data.get("vehicle", {}), file)
    oil_temp_c, initial = 80.0, None
    with errs.section():
        oil_temp_c, initial = _initial(
            data.get("initial", {}), file, inputs, (controller, cal), model, network,
            vehicle,
        )  # fmt: skip
    expect = Expectations()
    with errs.section():
        expect = _expectations(data.get("expect", {}), file, float(duration), controller, errs)
    faults: list[FaultInstance] = []
    with errs.section():
        circuit = None
        if model != "drivetrain":
            circuit = load_circuit(network)
        faults, fault_errors = parse_faults(data.get("fault"), file, float(duration), circuit)
        errs.items += fault_errors
        for f in faults:
            if controller == "none" and f.spec.acts in ("sensor", "bus"):
                errs.items.append(
                    InputError(
                        file,
                        f"fault[{f.index}]",
                        f"{f.spec.key} acts on what a controller reads: it needs "
                        "controller = 'virtual'",
                    )
                )
    errs.raise_any()
    return Scenario(
        file,
        name,
        str(description),
        tags,
        model,
        network,
        float(duration),
        inputs,
        expect,
        xfail,
        dict(plant),
        controller,
        dict(calibration),
        faults,
        int(seed),
        bus,
        oil_temp_c,
        initial=initial,
        vehicle=vehicle,
    )


def _head(sc: dict[str, Any], file: str) -> tuple[str, str, Path, float, list[InputError]]:
    errs = _Errors()
    allowed = {"name", "description", "tags", "model", "network", "circuit", "duration",
               "xfail", "controller", "seed", "bus"}  # fmt: skip
    with errs.section():
        _only(sc, allowed, file, "scenario.")
    name = ""
    with errs.section():
        if not _misspelt(sc, "name", allowed):
            name = _get(sc, "name", str, file, "scenario.")
    duration = 0.0
    with errs.section():
        if not _misspelt(sc, "duration", allowed):
            duration = _get(sc, "duration", (int, float), file, "scenario.")
        if "duration" in sc and not 0.0 < duration < math.inf:
            duration = 0.0
            raise InputError(file, "scenario.duration", "expected a duration > 0 s")
    model = sc.get("model", "drivetrain")
    network = Path()
    if model not in MODELS:
        errs.items.append(
            InputError(file, "scenario.model", f"expected one of {', '.join(MODELS)}")
        )
    elif model == "drivetrain":
        with errs.section():
            net_rel = _get(sc, "network", str, file, "scenario.")
            network = reference_dir() / net_rel
            if not network.is_file():
                raise InputError(
                    file, "scenario.network", f"no network file {net_rel!r} in reference/"
                )
    else:
        with errs.section():
            if "network" in sc:
                raise InputError(
                    file,
                    "scenario.network",
                    "a plant model takes a circuit (which names its network)",
                )
            circ = sc.get("circuit", DEFAULT_CIRCUIT)
            if not isinstance(circ, str):
                raise InputError(file, "scenario.circuit", "expected a circuit file in reference/")
            network = reference_dir() / circ
            if not network.is_file():
                raise InputError(
                    file, "scenario.circuit", f"no circuit file {circ!r} in reference/"
                )
    return name, model, network, float(duration), errs.items


def _plant_options(plant: Any, file: str) -> dict[str, Any]:
    if not isinstance(plant, dict):
        raise InputError(file, "plant", "expected a table of solver options")
    for key, val in plant.items():
        if key not in PLANT_OPTIONS:
            raise InputError(
                file, f"plant.{key}", f"unknown option; expected {', '.join(PLANT_OPTIONS)}"
            )
        if key == "method":
            if val not in ("BDF", "LSODA", "Radau"):
                raise InputError(file, "plant.method", "expected BDF, LSODA or Radau")
        elif isinstance(val, bool) or not isinstance(val, int | float) or val <= 0:
            raise InputError(file, f"plant.{key}", "expected a number > 0")
    return plant


def _inputs(
    raw: Any, file: str, model: str, network: Path, controller: str, errs: _Errors
) -> dict[str, Signal]:
    if not isinstance(raw, dict):
        raise InputError(file, "inputs", "expected a table of input signals")
    known = _known_inputs(model, network) if controller == "none" else set(DRIVER_INPUTS)
    inputs: dict[str, Signal] = {}
    for k, v in raw.items():
        with errs.section():
            if k not in known:
                raise InputError(
                    file,
                    f"inputs.{k}",
                    f"unknown input; expected one of {', '.join(sorted(known))}",
                )
            if k == "selector":
                inputs[k], manual = _selector(v, file, controller != "none")
                if manual is not None:
                    inputs[MANUAL_GEAR] = manual
            else:
                inputs[k] = parse_signal(v, file, f"inputs.{k}")
    return inputs


# [vehicle]: what a scenario may change of the network's vehicle (its fields there), and
# whether 0 is allowed
VEHICLE_FIELDS = {"mass": ("kg", False), "radius": ("m", False), "J_wheels": ("kg·m²", True),
                  "c_w": ("", True), "A_f": ("m²", True), "f_r": ("", True),
                  "rho_air": ("kg/m³", False)}  # fmt: skip


def _vehicle(raw: Any, file: str) -> dict[str, float]:
    """[vehicle]: values that replace the network's vehicle's (a loaded car, other tyres)."""
    if not isinstance(raw, dict):
        raise InputError(file, "vehicle", f"expected a table: {', '.join(VEHICLE_FIELDS)}")
    _only(raw, set(VEHICLE_FIELDS), file, "vehicle.")
    out = {}
    for key, val in raw.items():
        unit, zero_ok = VEHICLE_FIELDS[key]
        v = _number(val, file, f"vehicle.{key}", f"a number{' in ' + unit if unit else ''}")
        if not math.isfinite(v) or not (v >= 0.0 if zero_ok else v > 0.0):
            raise InputError(
                file, f"vehicle.{key}", f"expected a number {'>=' if zero_ok else '>'} 0"
            )
        out[key] = v
    return out


def _initial(
    raw: Any,
    file: str,
    inputs: dict[str, Signal],
    control: tuple[str, Calibration | None],
    model: str,
    network: Path,
    vehicle: dict[str, float],
) -> tuple[float, InitialState | None]:
    """The [initial] conditions: oil temperature (what its sensor reads), road grade, and
    a rolling start (speed and gear). ``control``: the controller and its calibration (None:
    the reference one)."""
    controller = control[0]
    if not isinstance(raw, dict):
        raise InputError(
            file, "initial", "expected a table: oil_temp_c, grade_pct, speed_kmh, gear"
        )
    _only(raw, {"oil_temp_c", "grade_pct", "speed_kmh", "gear"}, file, "initial.")
    oil = 80.0
    if "oil_temp_c" in raw:
        oil = _number(raw["oil_temp_c"], file, "initial.oil_temp_c", "a temperature in °C")
        if not -40.0 <= oil <= 150.0:
            raise InputError(file, "initial.oil_temp_c", "expected -40 to 150 °C")
        if controller == "none":
            raise InputError(
                file, "initial.oil_temp_c", "only a controller reads the oil temperature"
            )
    if "grade_pct" in raw:
        g = _number(raw["grade_pct"], file, "initial.grade_pct", "a grade in % (rise/run)")
        if not -40.0 <= g <= 40.0:
            raise InputError(file, "initial.grade_pct", "expected -40 to 40 %")
        if "road/grade" in inputs:
            raise InputError(
                file, "initial.grade_pct", "the inputs give road/grade already: give one of them"
            )
        inputs["road/grade"] = Constant(g / 100.0)
    if "speed_kmh" not in raw and "gear" not in raw:
        return oil, None
    return oil, _rolling_start(raw, file, inputs, control, model, network, vehicle)


def _rolling_start(
    raw: dict[str, Any],
    file: str,
    inputs: dict[str, Signal],
    control: tuple[str, Calibration | None],
    model: str,
    network: Path,
    vehicle: dict[str, float],
) -> InitialState:
    """initial.speed_kmh and initial.gear, checked against the drivetrain and the lever."""
    where = "initial.speed_kmh" if "speed_kmh" in raw else "initial.gear"
    if model == "drivetrain":
        raise InputError(file, where, "a rolling start needs the causal or acausal plant model")
    speed = 0.0
    if "speed_kmh" in raw:
        speed = _number(raw["speed_kmh"], file, "initial.speed_kmh", "a road speed in km/h")
        if not 0.0 <= speed <= 300.0:
            raise InputError(file, "initial.speed_kmh", "expected 0 to 300 km/h")
    gear = raw.get("gear")
    if gear is None:
        raise InputError(file, "initial.gear", 'expected the gear the run starts in, e.g. "4"')
    if isinstance(gear, int) and not isinstance(gear, bool):
        gear = str(gear)
    net = load_network(load_circuit(network).mechanics, inputs, vehicle_overrides(vehicle))
    gears = list(gearbox_of(net).gears)
    if not isinstance(gear, str) or gear not in gears:
        raise InputError(file, "initial.gear", f"expected one of {', '.join(gears)}")
    lever = {"R": "R"}.get(gear, "D" if gear.isdigit() else None)
    sel = inputs.get("selector")
    at_0 = sel.value(0.0) if sel is not None else SELECTOR_CODE["N"]
    if lever is not None and at_0 != SELECTOR_CODE[lever]:
        raise InputError(
            file, "initial.gear", f"gear {gear} needs the selector in {lever} at t = 0"
        )
    state = InitialState(speed / 3.6, gear)
    try:
        rs = rolling_start(net, state)
    except ValueError as exc:
        raise InputError(file, where, str(exc)) from None
    if control[0] == "virtual" and gear != "N":
        _recognisable(rs.w[net.index[gearbox_of(net).output]], gear, control[1], file)
    return state


def _recognisable(w_out: float, gear: str, cal: Calibration | None, file: str) -> None:
    """The virtual EGS takes a gear at power-on only where it can tell it from its speed
    sensors (forward, above its start-up output speed); else it starts in N."""
    from gbtest.egs.calibration import RPM, load_calibration
    from gbtest.paths import reference_file

    if cal is None:
        cal = load_calibration(reference_file("egs", "calibration.toml"))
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


def _expectations(
    ex: Any, file: str, duration: float, controller: str, errs: _Errors
) -> Expectations:
    expect = Expectations()
    if not isinstance(ex, dict):
        raise InputError(file, "expect", "expected a table")
    allowed = {"gear_sequence", "event", "limit", "shift", "max_jerk", "emergency",
               "no_shift_in_emergency", "no_tie_up"}  # fmt: skip
    with errs.section():
        _only(ex, allowed, file, "expect.")
    with errs.section():
        if "gear_sequence" in ex:
            seq = ex["gear_sequence"]
            ok = isinstance(seq, list) and seq and all(isinstance(g, str) for g in seq)
            if not ok or not all(g in GEARS for g in seq):
                raise InputError(
                    file, "expect.gear_sequence", 'expected a list of gears ["N", "1", "2"]'
                )
            expect.gear_sequence = seq
    for i, ev in enumerate(_tables(ex, "event", file, errs)):
        with errs.section():
            where = f"expect.event[{i}]"
            _only(ev, {"element", "to", "after", "before"}, file, f"{where}.")
            element = _get(ev, "element", str, file, f"{where}.")
            to = _get(ev, "to", str, file, f"{where}.")
            if to not in MODE_BY_NAME:
                raise InputError(file, f"{where}.to", f"expected a mode: {', '.join(MODE_BY_NAME)}")
            after, before = _window(ev, file, where, duration)
            expect.events.append(EventExpectation(element, to, after, before))
    for i, lim in enumerate(_tables(ex, "limit", file, errs)):
        with errs.section():
            expect.limits.append(_limit(lim, file, f"expect.limit[{i}]", duration))
    for i, sh in enumerate(_tables(ex, "shift", file, errs)):
        with errs.section():
            where = f"expect.shift[{i}]"
            _only(sh, {"from", "to", "min_s", "max_s"}, file, f"{where}.")
            frm, to = sh.get("from"), sh.get("to")
            for key, g in (("from", frm), ("to", to)):
                if g not in GEARS:
                    raise InputError(file, f"{where}.{key}", f"expected a gear: {', '.join(GEARS)}")
            lo = _number(sh.get("min_s", 0.0), file, f"{where}.min_s", "a time in s")
            hi = _number(sh.get("max_s"), file, f"{where}.max_s", "a time in s")
            if not 0.0 <= lo < hi:
                raise InputError(file, where, "expected 0 <= min_s < max_s")
            expect.shifts.append(ShiftExpectation(str(frm), str(to), lo, hi))
    with errs.section():
        if "max_jerk" in ex:
            j = ex["max_jerk"]
            table = j if isinstance(j, dict) else {"max": j}
            _only(table, {"max", "after", "before"}, file, "expect.max_jerk.")
            mx = _number(table.get("max"), file, "expect.max_jerk", "a jerk in m/s³")
            if not mx > 0.0:
                raise InputError(file, "expect.max_jerk", "expected a jerk > 0 m/s³")
            after, before = _window(table, file, "expect.max_jerk", duration)
            expect.max_jerk = WindowMax(mx, after, before)
    with errs.section():
        if "emergency" in ex:
            expect.emergency = _emergency(ex["emergency"], file, duration, controller)
    for key in ("no_shift_in_emergency", "no_tie_up"):
        with errs.section():
            if key in ex:
                if not isinstance(ex[key], bool):
                    raise InputError(file, f"expect.{key}", "expected true or false")
                if key == "no_shift_in_emergency" and controller == "none":
                    raise InputError(file, f"expect.{key}", "needs controller = 'virtual'")
                setattr(expect, key, ex[key])
    return expect


def _tables(ex: dict[str, Any], key: str, file: str, errs: _Errors) -> list[dict[str, Any]]:
    items = ex.get(key, [])
    if not isinstance(items, list):
        errs.items.append(InputError(file, f"expect.{key}", f"expected [[expect.{key}]] tables"))
        return []
    out = []
    for i, item in enumerate(items):
        if isinstance(item, dict):
            out.append(item)
        else:
            errs.items.append(InputError(file, f"expect.{key}[{i}]", "expected a table"))
    return out


def _limit(lim: dict[str, Any], file: str, where: str, duration: float) -> LimitExpectation:
    keys = {"signal", "min", "max", "min_bar", "max_bar", "after", "before"}
    _only(lim, keys, file, f"{where}.")
    signal = _get(lim, "signal", str, file, f"{where}.")
    bounds: list[float | None] = [None, None]
    for j, key in enumerate(("min", "max")):
        si, bar = lim.get(key), lim.get(f"{key}_bar")
        if si is not None and bar is not None:
            raise InputError(file, f"{where}.{key}_bar", f"give {key} (SI) or {key}_bar, not both")
        if bar is not None:
            if not signal.startswith("p/"):
                raise InputError(
                    file, f"{where}.{key}_bar", "bar is for pressures (p/...); use SI units"
                )
            bounds[j] = 1e5 * _number(bar, file, f"{where}.{key}_bar", "a pressure in bar")
        elif si is not None:
            bounds[j] = _number(si, file, f"{where}.{key}", "a number (SI units)")
    if bounds == [None, None]:
        raise InputError(file, where, "a limit needs min, max or both")
    after, before = _window(lim, file, where, duration)
    return LimitExpectation(signal, bounds[0], bounds[1], after, before)


def _emergency(v: Any, file: str, duration: float, controller: str) -> EmergencyExpectation:
    where = "expect.emergency"
    if controller == "none":
        raise InputError(file, where, "the emergency program needs controller = 'virtual'")
    if v is False:
        return EmergencyExpectation(never=True)
    if not isinstance(v, dict):
        raise InputError(file, where, "expected false or { after = s, within = s }")
    _only(v, {"after", "within", "fault_code"}, file, f"{where}.")
    after = _number(v.get("after"), file, f"{where}.after", "a time in s")
    within = _number(v.get("within"), file, f"{where}.within", "a time in s")
    if not 0.0 <= after < duration or within <= 0.0:
        raise InputError(file, where, f"expected 0 <= after < {duration:g} s and within > 0 s")
    code = v.get("fault_code")
    if code is not None and (isinstance(code, bool) or not isinstance(code, int)):
        raise InputError(file, f"{where}.fault_code", "expected an integer fault code")
    return EmergencyExpectation(False, after, within, code)


def _known_inputs(model: str, network: Path) -> set[str]:
    """The inputs the scenario's plant or network has."""
    if model == "drivetrain":
        return set(load_network(network).meta["inputs"])
    return plant_inputs(load_circuit(network))


def _selector(spec: Any, file: str, closed_loop: bool) -> tuple[Signal, Signal | None]:
    """The lever: "D" or steps [[0.0, "N"], [1.0, "D"], [9.0, "M3"]]. The valve body sees D
    in the manual gate (its shifts are electronic); the gear asked for there is a second
    signal, read only by the controller (None when the lever never goes there)."""
    where = "inputs.selector"
    if isinstance(spec, str):
        spec = [[0.0, spec]]
    ok = (
        isinstance(spec, list)
        and spec
        and all(isinstance(s, list) and len(s) == 2 and isinstance(s[0], int | float) for s in spec)
    )
    if not ok:
        raise InputError(file, where, 'expected "D" or steps [[0.0, "N"], [1.0, "D"]]')
    times: list[float] = []
    codes: list[float] = []
    gears: list[float] = []
    for t, pos in spec:
        if not isinstance(pos, str) or (pos not in SELECTOR_CODE and pos not in MANUAL_GATES):
            raise InputError(
                file, where, f"lever position {pos!r}: expected P, R, N, D or M1-M5 (manual gate)"
            )
        if pos in MANUAL_GATES and not closed_loop:
            raise InputError(file, where, f"{pos}: the manual gate needs controller = 'virtual'")
        if times and t < times[-1]:
            raise InputError(file, where, "step times must not decrease")
        if times:
            times.append(float(t))
            codes.append(codes[-1])
            gears.append(gears[-1])
        times.append(float(t))
        codes.append(SELECTOR_CODE.get(pos, SELECTOR_CODE["D"]))
        gears.append(float(MANUAL_GATES.get(pos, 0)))
    manual = Table(times, gears) if any(gears) else None
    return Table(times, codes), manual


def collect(paths: list[str]) -> list[Path]:
    """Scenario files from files, folders (all *.toml inside, sorted) and glob patterns."""
    out: list[Path] = []
    for p in paths:
        path = Path(p)
        if path.is_dir():
            out += sorted(path.rglob("*.toml"))
        elif path.is_file():
            out.append(path)
        else:
            matches = sorted(Path().glob(p)) if any(c in p for c in "*?[") else []
            if not matches:
                raise InputError(p, "", "no such scenario file or folder")
            out += [m for m in matches if m.is_file()]
    return list(dict.fromkeys(out))
