"""The virtual EGS's calibration (``reference/egs/calibration.toml``), validated."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from gbtest.errors import InputError
from gbtest.paths import shown
from gbtest.schema import fail, read_toml
from gbtest.tables import Curve

RPM = 2.0 * 3.141592653589793 / 60.0


@dataclass
class EdsOf:
    eds: str
    rising: bool


@dataclass
class Fill:
    fast_bar: float
    fast_s: float
    low_bar: float
    low_s: float


@dataclass
class Calibration:
    file: str
    cycle_s: float
    hw: dict[str, float]
    eds_of: dict[str, EdsOf]  # element (or "line", "lockup") -> EDS
    mv_gear: dict[str, list[int]]
    mv_shift: dict[str, list[int]]
    ratio: dict[str, float]
    elements: dict[str, list[str]]  # gear -> applied elements
    spring_bar: dict[str, float]
    nm_per_bar: dict[str, float]
    shares: dict[str, float]
    up: dict[str, Curve]  # "1-2" -> output rad/s over pedal 0..1
    down: dict[str, Curve]  # "2-1" -> output rad/s over pedal 0..1
    kickdown: float  # pedal 0..1
    fill: dict[str, Fill]
    phases: dict[str, float]
    line: dict[str, float]
    watchdog: dict[str, float]
    lockup: dict[str, float]
    startup: dict[str, float]


def _num(file: str, where: str, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise fail(file, where, "expected a number")
    return float(v)


def _table(file: str, data: dict[str, Any], key: str) -> dict[str, Any]:
    t = data.get(key)
    if not isinstance(t, dict):
        raise fail(file, key, "missing table")
    return t


def load_calibration(
    path: str | Path, overrides: dict[str, Any] | None = None, origin: str | None = None
) -> Calibration:
    """Read the calibration; ``overrides`` (e.g. from a scenario) replace values by table.
    With ``origin`` (the file the overrides come from), an error names that file."""
    if origin is None or not overrides:
        return _load(Path(path), overrides)
    try:
        return _load(Path(path), overrides)
    except InputError as exc:
        where = exc.field if exc.field.startswith("calibration.") else f"calibration.{exc.field}"
        raise InputError(origin, where, exc.reason) from None


def _load(path: Path, overrides: dict[str, Any] | None) -> Calibration:
    path = Path(path)
    file = str(shown(path))
    data = read_toml(path, None)
    for key, val in (overrides or {}).items():
        if key not in data or not isinstance(data[key], dict) or not isinstance(val, dict):
            raise fail(file, f"calibration.{key}", "no such calibration table to override")
        _merge(data[key], val, f"calibration.{key}", file)
    hw = _table(file, data, "hardware")
    eds_of = {}
    for name, spec in _table(file, hw, "eds").items():
        if not isinstance(spec, dict) or not isinstance(spec.get("eds"), str):
            raise fail(file, f"hardware.eds.{name}", "expected { eds = 'EDSk', rising = bool }")
        eds_of[name] = EdsOf(spec["eds"], bool(spec.get("rising", False)))
    mv = _table(file, hw, "mv")
    gears = _table(file, data, "gears")
    sm = _table(file, data, "shift_map")
    pedal = [p / 100.0 for p in sm.get("pedal_pct", [])]
    if len(pedal) < 2:
        raise fail(file, "shift_map.pedal_pct", "expected at least two pedal positions")

    def curves(kind: str) -> dict[str, Curve]:
        out = {}
        for key, rpm in _table(file, sm, kind).items():
            if not isinstance(rpm, list) or len(rpm) != len(pedal):
                raise fail(file, f"shift_map.{kind}.{key}", f"expected {len(pedal)} speeds (rpm)")
            out[key] = Curve(pedal, [_num(file, f"shift_map.{kind}.{key}", r) * RPM for r in rpm])
        return out

    def numbers(key: str, sub: str | None = None) -> dict[str, float]:
        tab = _table(file, data, key)
        if sub is None:
            return {k: _num(file, f"{key}.{k}", v) for k, v in tab.items()}
        return {k: _num(file, f"{key}.{k}.{sub}", v.get(sub)) for k, v in tab.items()}

    fills = {}
    for name, spec in _table(file, data, "fill").items():
        fills[name] = Fill(*(_num(file, f"fill.{name}.{k}", spec.get(k)) for k in
                             ("fast_bar", "fast_s", "low_bar", "low_s")))  # fmt: skip
    cal = Calibration(
        file=file,
        cycle_s=_num(file, "egs.cycle_s", _table(file, data, "egs").get("cycle_s")),
        hw={k: _num(file, f"hardware.{k}", v) for k, v in hw.items() if not isinstance(v, dict)},
        eds_of=eds_of,
        mv_gear={str(k): list(v) for k, v in _table(file, mv, "gear").items()},
        mv_shift={str(k): list(v) for k, v in _table(file, mv, "shift").items()},
        ratio={str(k): _num(file, f"gears.{k}.ratio", v.get("ratio")) for k, v in gears.items()},
        elements={str(k): list(v.get("elements", [])) for k, v in gears.items()},
        spring_bar=numbers("elements", "spring_bar"),
        nm_per_bar=numbers("elements", "nm_per_bar"),
        shares=numbers("shares"),
        up=curves("up"),
        down=curves("down"),
        kickdown=_num(file, "shift_map.kickdown_pct", sm.get("kickdown_pct")) / 100.0,
        fill=fills,
        phases=numbers("phases"),
        line=numbers("line"),
        watchdog=numbers("watchdog"),
        lockup=numbers("lockup"),
        startup=numbers("startup"),
    )  # fmt: skip
    for g in ("1", "2", "3", "4", "5"):
        if g not in cal.ratio or g not in cal.mv_gear:
            raise fail(file, f"gears.{g}", "every forward gear needs a ratio and MV states")
    for a, b in (("1", "2"), ("2", "3"), ("3", "4"), ("4", "5")):
        for key, tab in ((f"{a}-{b}", cal.up), (f"{b}-{a}", cal.down)):
            if key not in tab:
                raise fail(file, "shift_map", f"missing the line {key}")
    return cal


def _merge(base: dict[str, Any], new: dict[str, Any], where: str, file: str) -> None:
    for k, v in new.items():
        if k not in base:
            raise fail(file, f"{where}.{k}", "no such calibration value to override")
        if isinstance(base[k], dict) and isinstance(v, dict):
            _merge(base[k], v, f"{where}.{k}", file)
        elif (
            isinstance(base[k], dict)
            or (
                type(v) is not type(base[k])
                and not (isinstance(v, int | float) and isinstance(base[k], int | float))
            )
            or isinstance(v, bool) != isinstance(base[k], bool)
        ):
            kinds = {dict: "a table", float: "a number", int: "a number", list: "a list",
                     str: "a string", bool: "true or false"}  # fmt: skip
            kind = kinds.get(type(base[k]), type(base[k]).__name__)
            raise fail(file, f"{where}.{k}", f"expected {kind} like the calibration's {base[k]!r}")
        else:
            base[k] = v
