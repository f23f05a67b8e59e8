"""Scenario files: which plant, which inputs over time, and what must happen.

A scenario is data (TOML, read with the standard library) and is validated here, so that a
wrong field gets one line naming the file, the field path and what was expected.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from gbtest.errors import InputError
from gbtest.hydraulics.actuation import SELECTOR_CODE
from gbtest.mechanics.friction import MODE_NAMES
from gbtest.paths import reference_dir, shown
from gbtest.plant import MODELS as PLANT_MODELS
from gbtest.plant import plant_inputs
from gbtest.signals import Signal, Table, parse_signal

MODELS = (*PLANT_MODELS, "drivetrain")
CONTROLLERS = ("none", "virtual")
DRIVER_INPUTS = ("pedal", "brake", "road/grade", "selector")  # what a driver does in closed loop
PLANT_OPTIONS = {"step": "causal", "method": "acausal", "rtol": "acausal", "atol": "acausal"}
DEFAULT_CIRCUIT = "hydraulics/zf5hp24.toml"
MODE_BY_NAME = {v: k for k, v in MODE_NAMES.items()}


@dataclass
class EventExpectation:
    """Element ``element`` enters mode ``to`` at some instant in [after, before]."""

    element: str
    to: str
    after: float
    before: float


@dataclass
class LimitExpectation:
    """Signal ``signal`` stays within [min, max] over [after, before]."""

    signal: str
    min: float | None
    max: float | None
    after: float
    before: float


@dataclass
class Expectations:
    gear_sequence: list[str] | None = None
    events: list[EventExpectation] = field(default_factory=list)
    limits: list[LimitExpectation] = field(default_factory=list)


@dataclass
class Scenario:
    file: str
    name: str
    description: str
    tags: list[str]
    model: str
    network: Path  # the drivetrain network (model "drivetrain") or the hydraulic circuit
    duration: float  # s
    inputs: dict[str, Signal]
    expect: Expectations
    xfail: str | None = None  # why this scenario is expected to fail
    plant: dict[str, Any] = field(default_factory=dict)  # solver / step options
    controller: str = "none"  # none: inputs drive the actuators; virtual: gbtest's EGS over CAN
    calibration: dict[str, Any] = field(default_factory=dict)  # EGS calibration overrides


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
            raise InputError(
                file, f"{where}{key}", f"unknown field; expected {', '.join(sorted(allowed))}"
            )


def load_scenario(path: str | Path) -> Scenario:
    path = Path(path)
    file = str(shown(path))
    if path.is_dir():
        raise InputError(file, "", "is a folder, expected a scenario file")
    try:
        with path.open("rb") as f:
            data = tomllib.load(f)
    except FileNotFoundError:
        raise InputError(file, "", "no such scenario file") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise InputError(file, "", f"not valid TOML (UTF-8): {exc}") from None
    _only(data, {"scenario", "inputs", "expect", "plant", "calibration"}, file, "")
    sc = data.get("scenario")
    if not isinstance(sc, dict):
        raise InputError(file, "scenario", "missing the [scenario] table")
    _only(
        sc,
        {
            "name",
            "description",
            "tags",
            "model",
            "network",
            "circuit",
            "duration",
            "xfail",
            "controller",
        },
        file,
        "scenario.",
    )
    name = _get(sc, "name", str, file, "scenario.")
    description = sc.get("description", "")
    tags = sc.get("tags", [])
    if not isinstance(tags, list) or not all(isinstance(t, str) for t in tags):
        raise InputError(file, "scenario.tags", "expected a list of strings")
    model = sc.get("model", "drivetrain")
    if model not in MODELS:
        raise InputError(file, "scenario.model", f"expected one of {', '.join(MODELS)}")
    if model == "drivetrain":
        net_rel = _get(sc, "network", str, file, "scenario.")
        network = reference_dir() / net_rel
        if not network.is_file():
            raise InputError(file, "scenario.network", f"no network file {net_rel!r} in reference/")
    else:
        if "network" in sc:
            raise InputError(
                file, "scenario.network", "a plant model takes a circuit (which names its network)"
            )
        circ = sc.get("circuit", DEFAULT_CIRCUIT)
        if not isinstance(circ, str):
            raise InputError(file, "scenario.circuit", "expected a circuit file in reference/")
        network = reference_dir() / circ
        if not network.is_file():
            raise InputError(file, "scenario.circuit", f"no circuit file {circ!r} in reference/")
    controller = sc.get("controller", "none")
    if controller not in CONTROLLERS:
        raise InputError(file, "scenario.controller", f"expected one of {', '.join(CONTROLLERS)}")
    if controller != "none" and model == "drivetrain":
        raise InputError(file, "scenario.controller", "the closed loop needs a plant model")
    calibration = data.get("calibration", {})
    if not isinstance(calibration, dict):
        raise InputError(file, "calibration", "expected tables of EGS calibration overrides")
    if calibration and controller != "virtual":
        raise InputError(file, "calibration", "calibration overrides need controller = 'virtual'")
    plant = data.get("plant", {})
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
    duration = _get(sc, "duration", (int, float), file, "scenario.")
    if not duration > 0.0:
        raise InputError(file, "scenario.duration", "expected a duration > 0 s")
    xfail = sc.get("xfail")
    if xfail is not None and not isinstance(xfail, str):
        raise InputError(file, "scenario.xfail", "expected the reason (a string)")

    inputs_raw = data.get("inputs", {})
    if not isinstance(inputs_raw, dict):
        raise InputError(file, "inputs", "expected a table of input signals")
    inputs = {k: _input_signal(k, v, file) for k, v in inputs_raw.items()}
    known = _known_inputs(model, network) if controller == "none" else set(DRIVER_INPUTS)
    for k in inputs:
        if k not in known:
            raise InputError(
                file, f"inputs.{k}", f"unknown input; expected one of {', '.join(sorted(known))}"
            )

    expect = Expectations()
    ex = data.get("expect", {})
    if not isinstance(ex, dict):
        raise InputError(file, "expect", "expected a table")
    _only(ex, {"gear_sequence", "event", "limit"}, file, "expect.")
    if "gear_sequence" in ex:
        seq = ex["gear_sequence"]
        if not isinstance(seq, list) or not all(isinstance(g, str) for g in seq) or not seq:
            raise InputError(file, "expect.gear_sequence", 'expected a list of gears ["1", "2"]')
        expect.gear_sequence = seq
    for i, ev in enumerate(ex.get("event", [])):
        where = f"expect.event[{i}]"
        if not isinstance(ev, dict):
            raise InputError(file, where, "expected a table")
        _only(ev, {"element", "to", "after", "before"}, file, f"{where}.")
        element = _get(ev, "element", str, file, f"{where}.")
        to = _get(ev, "to", str, file, f"{where}.")
        if to not in MODE_BY_NAME:
            raise InputError(file, f"{where}.to", f"expected a mode: {', '.join(MODE_BY_NAME)}")
        after, before = _window(ev, file, where, float(duration))
        expect.events.append(EventExpectation(element, to, after, before))
    for i, lim in enumerate(ex.get("limit", [])):
        where = f"expect.limit[{i}]"
        if not isinstance(lim, dict):
            raise InputError(file, where, "expected a table")
        _only(lim, {"signal", "min", "max", "after", "before"}, file, f"{where}.")
        signal = _get(lim, "signal", str, file, f"{where}.")
        bounds: list[float | None] = []
        for key in ("min", "max"):
            v = lim.get(key)
            if v is not None and (isinstance(v, bool) or not isinstance(v, int | float)):
                raise InputError(file, f"{where}.{key}", "expected a number (SI units)")
            bounds.append(None if v is None else float(v))
        if bounds == [None, None]:
            raise InputError(file, where, "a limit needs min, max or both")
        after, before = _window(lim, file, where, float(duration))
        expect.limits.append(LimitExpectation(signal, bounds[0], bounds[1], after, before))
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
    )


def _known_inputs(model: str, network: Path) -> set[str]:
    """The inputs the scenario's plant or network has."""
    if model == "drivetrain":
        from gbtest.mechanics.loader import load_network

        return set(load_network(network).meta["inputs"])
    from gbtest.hydraulics.circuit import load_circuit

    return plant_inputs(load_circuit(network))


def _input_signal(name: str, spec: Any, file: str) -> Signal:
    """An input's signal; the selector lever also takes "D" or steps [[t, "N"], [1.0, "D"]]."""
    if name != "selector":
        return parse_signal(spec, file, f"inputs.{name}")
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
    for t, pos in spec:
        if pos not in SELECTOR_CODE:
            raise InputError(file, where, f"lever position {pos!r}: expected P, R, N or D")
        if times and t < times[-1]:
            raise InputError(file, where, "step times must not decrease")
        if times:
            times.append(float(t))
            codes.append(codes[-1])
        times.append(float(t))
        codes.append(SELECTOR_CODE[pos])
    return Table(times, codes)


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
