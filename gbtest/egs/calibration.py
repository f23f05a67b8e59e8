"""The virtual EGS's calibration (``reference/egs/calibration.toml``), read against its fields
(``gbtest.schema``), every error of the file together."""

from __future__ import annotations

import copy
import itertools
import json
import math
from dataclasses import dataclass
from pathlib import Path

from gbtest.can.actuators import Actuators
from gbtest.errors import InputError, InputErrors
from gbtest.memo import Memo, depends_on, memo
from gbtest.paths import shown
from gbtest.schema import (
    Checked,
    Doc,
    Errors,
    Field,
    Flag,
    Integer,
    ListOf,
    Number,
    Pairs,
    Table,
    Text,
    fail,
    optional,
    read_toml,
)
from gbtest.tables import Curve
from gbtest.units import RPM as RPM  # the EGS's speeds are in rpm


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
class Garage:
    gear: str  # the gear the lever selects from N at standstill
    on: str  # the element the garage shift fills


@dataclass
class Freewheel:
    element: str  # applied in ``gear`` beside a freewheel that carries the drive
    gear: str


@dataclass
class Calibration:
    file: str
    cycle_s: float
    hw: dict[str, float]
    eds_of: dict[str, EdsOf]  # element (or "line", "lockup") -> EDS
    solenoids: list[str]  # the MVs, in the order of the states in mv_gear and mv_shift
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
    # the fast fill's time over its nominal, by oil temperature (°C): an element's own
    # curve where it has one, else the one for all
    fill_factor: Curve
    fill_factors: dict[str, Curve]
    phases: dict[str, float]
    line: dict[str, float]
    watchdog: dict[str, float]
    lockup: dict[str, float]
    startup: dict[str, float]
    garage: dict[str, Garage]  # lever position (R, D) -> its garage shift
    limp_home_gear: str  # the gear the hydraulics hold in D with every solenoid off
    freewheel: Freewheel | None = None
    adaptation: Adaptation | None = None

    @property
    def forward(self) -> list[str]:
        """The forward gears, lowest first."""
        return sorted((g for g in self.ratio if g.isdigit()), key=int)

    def fast_factor(self, element: str, oil_c: float) -> float:
        """How much longer the element's fast fill lasts in oil at this temperature."""
        return self.fill_factors.get(element, self.fill_factor)(oil_c)


@dataclass
class Adaptation:
    """Fill adaptation (docs/hydraulics.md §2.5): after each power-on upshift the EGS moves the
    on-coming element's fast-fill time by ``step_s`` (flare: longer; a speed change that began
    early, a tie-up: shorter), within ``max_s``, per oil-temperature band."""

    learn: bool
    flare_rpm: float  # rpm above the old gear's speed in the torque phase: underfilled
    early_share: float  # the speed change began before this share of the torque phase
    step_s: float
    max_s: float
    bands: dict[str, float]  # band -> its lowest oil temperature, °C
    fast_fill_s: dict[str, dict[str, float]]  # element -> band -> learned offset, s

    def band(self, oil_c: float) -> str:
        """The band of this oil temperature (below every band's edge: the lowest)."""
        edges = sorted(self.bands.items(), key=lambda kv: kv[1])
        name = edges[0][0]
        for b, lo in edges:
            if oil_c >= lo:
                name = b
        return name

    def offset(self, element: str, oil_c: float) -> float:
        return self.fast_fill_s.get(element, {}).get(self.band(oil_c), 0.0)


NUMBER = Number(finite=False)
FILL_FIELDS = ("fast_bar", "fast_s", "low_bar", "low_s")
# [phases]: every one is needed by the controller (docs/hydraulics.md §2.3)
PHASE_KEYS = (
    "torque_phase_s", "torque_margin", "inertia_ramp_bar_per_s", "sync_rpm", "end_phase_s",
    "torque_reduction", "shift_timeout_s", "garage_ramp_s", "garage_share", "min_torque_nm",
    "kickdown_max_rpm", "inertia_s_low", "inertia_s_full", "inertia_kp_nm", "inertia_ki_nm",
    "inertia_j_kgm2", "inertia_start_rpm", "garage_torque_nm", "garage_fill_torque_nm",
    "launch_s", "launch_max_rpm",
)  # fmt: skip
NUMBERS = Table(rest=NUMBER, what="a table of numbers")
ADAPT_KEYS = ("learn", "flare_rpm", "early_share", "step_s", "max_s")
SPEEDS = ListOf(NUMBER, "a list of output speeds (rpm), one per pedal position")


def _curves_match_pedal(sm: Checked, where: str, errs: Errors) -> None:
    if any(b <= a for a, b in itertools.pairwise(sm["pedal_pct"])):
        errs.add(f"{where}.pedal_pct", "expected pedal positions that increase")
    n = len(sm["pedal_pct"])
    for kind in ("up", "down"):
        for key, rpm in sm[kind].items():
            if len(rpm) != n:
                errs.add(f"{where}.{kind}.{key}", f"expected {n} speeds (rpm)")


CALIBRATION = Table(
    {
        "egs": Field(Table({"cycle_s": Field(Number(unit="s", above=0.0))})),
        "hardware": Field(
            Table(
                {
                    "eds": Field(
                        Table(
                            rest=Table(
                                {"eds": Field(Text()), "rising": optional(Flag(), False)},
                                what="{ eds = 'EDSk', rising = bool }",
                            )
                        )
                    ),
                    # what the controller divides by: a pressure it cannot reach or a
                    # valve that does not amplify is a calibration to refuse, not a run
                    "eds_p_max_bar": Field(Number(unit="bar", above=0.0)),
                    "channel_gain": Field(Number(noun="a gain", above=0.0)),
                    "line_gain": Field(Number(noun="a gain", above=0.0)),
                    "mv": Field(
                        Table(
                            {
                                "solenoids": Field(ListOf(Text(), "a list of MV names")),
                                "gear": Field(Table(rest=ListOf(Integer(), "solenoid states"))),
                                "shift": Field(Table(rest=ListOf(Integer(), "solenoid states"))),
                            }
                        )
                    ),
                },
                rest=NUMBER,
            )
        ),
        "gears": Field(
            Table(
                rest=Table(
                    {
                        "ratio": Field(NUMBER),
                        "elements": optional(ListOf(Text(), "a list of elements"), []),
                    }
                )
            )
        ),
        "elements": Field(
            Table(rest=Table({"spring_bar": Field(NUMBER), "nm_per_bar": Field(NUMBER)}))
        ),
        "shares": Field(NUMBERS),
        "shift_map": Field(
            Table(
                {
                    "pedal_pct": Field(ListOf(NUMBER, "at least two pedal positions", min_len=2)),
                    "up": Field(Table(rest=SPEEDS)),
                    "down": Field(Table(rest=SPEEDS)),
                    "kickdown_pct": Field(NUMBER),
                },
                check=_curves_match_pedal,
            )
        ),
        "fill": Field(Table(rest=Table({k: Field(NUMBER) for k in FILL_FIELDS}))),
        "fill_temperature": Field(
            Table(
                {"fast_factor": Field(Pairs("a table [[°C, factor on fast_s], ...]"))},
                rest=Pairs("an element's own table [[°C, factor on fast_s], ...]"),
            )
        ),
        "phases": Field(Table({k: Field(NUMBER) for k in PHASE_KEYS}, what="the shift phases")),
        **{key: Field(NUMBERS) for key in ("line", "watchdog", "lockup", "startup")},
        "garage": Field(
            Table(
                {
                    pos: Field(
                        Table(
                            {"gear": Field(Text("a gear")), "on": Field(Text("an element"))},
                            what="{ gear = 'G', on = 'ELEMENT' }",
                        )
                    )
                    for pos in ("R", "D")
                }
            )
        ),
        "limp_home": Field(Table({"gear": Field(Text("a gear"))})),
        "freewheel": optional(
            Table({"element": Field(Text("an element")), "gear": Field(Text("a gear"))})
        ),
        "adaptation": optional(
            Table(
                {
                    **{k: Field(NUMBER) for k in ADAPT_KEYS},
                    "bands": Field(NUMBERS),
                    "fast_fill_s": Field(Table(rest=NUMBERS)),
                },
                what="the fill adaptation",
            )
        ),
    },
    unknown="unknown table",
)


_CALIBRATIONS: Memo[Calibration] = memo("calibration")


def load_calibration(
    path: str | Path, overrides: Doc | None = None, origin: str | None = None
) -> Calibration:
    """Read the calibration; ``overrides`` (e.g. from a scenario) replace values by table.
    With ``origin`` (the file the overrides come from), an error names that file, and where
    an override has the wrong type, the calibration's own value. Read once per content and
    overrides (``gbtest.memo``: a sweep's variants check and run the same one, several
    times each); each call gets its own copy."""
    path = Path(path)
    file = str(shown(path))
    # the overrides by value: 1 and 1.0 apart, as the schema tells them apart
    key = (str(path.resolve()), file, json.dumps(overrides or {}, sort_keys=True, default=repr))
    cal = _CALIBRATIONS.get(key, lambda: _load(path, file, overrides, origin))
    return copy.deepcopy(cal)


def _load(path: Path, file: str, overrides: Doc | None, origin: str | None) -> Calibration:
    depends_on(path)
    data = read_toml(path, None)
    replaced: dict[str, object] = {}  # calibration.path -> the value an override replaced
    try:
        for key, val in (overrides or {}).items():
            table = data.get(key)
            if not isinstance(table, dict) or not isinstance(val, dict):
                raise fail(file, f"calibration.{key}", "no such calibration table to override")
            _merge(table, val, f"calibration.{key}", file, replaced)
        return _build(data, file)
    except InputError as exc:
        if origin is None or not overrides:
            raise
        raise _in_origin(exc, origin, replaced) from None


def _in_origin(exc: InputError, origin: str, replaced: dict[str, object]) -> InputError:
    """The errors of overridden values, on the file the overrides come from."""
    errors = []
    for e in exc.errors if isinstance(exc, InputErrors) else [exc]:
        where = e.field if e.field.startswith("calibration.") else f"calibration.{e.field}"
        like = f" like the calibration's {replaced[where]!r}" if where in replaced else ""
        errors.append(InputError(origin, where, e.reason + like))
    return errors[0] if len(errors) == 1 else InputErrors(errors)


def _build(data: Doc, file: str) -> Calibration:
    errs = Errors(file)
    cal = CALIBRATION.read(data, "", errs)
    errs.raise_any()
    assert cal is not None
    hw, sm, gears = cal["hardware"], cal["shift_map"], cal["gears"]
    pedal = [p / 100.0 for p in sm["pedal_pct"]]
    out = Calibration(
        file=file,
        cycle_s=cal["egs"]["cycle_s"],
        hw={k: v for k, v in hw.items() if not isinstance(v, dict)},
        eds_of={k: EdsOf(v["eds"], v["rising"]) for k, v in hw["eds"].items()},
        solenoids=list(hw["mv"]["solenoids"]),
        mv_gear={k: list(v) for k, v in hw["mv"]["gear"].items()},
        mv_shift={k: list(v) for k, v in hw["mv"]["shift"].items()},
        ratio={k: v["ratio"] for k, v in gears.items()},
        elements={k: list(v["elements"]) for k, v in gears.items()},
        spring_bar={k: v["spring_bar"] for k, v in cal["elements"].items()},
        nm_per_bar={k: v["nm_per_bar"] for k, v in cal["elements"].items()},
        shares=cal["shares"],
        up={k: Curve(pedal, [r * RPM for r in v]) for k, v in sm["up"].items()},
        down={k: Curve(pedal, [r * RPM for r in v]) for k, v in sm["down"].items()},
        kickdown=sm["kickdown_pct"] / 100.0,
        fill={k: Fill(**v) for k, v in cal["fill"].items()},
        fill_factor=Curve.from_pairs(cal["fill_temperature"]["fast_factor"]),
        fill_factors={
            k: Curve.from_pairs(v) for k, v in cal["fill_temperature"].items() if k != "fast_factor"
        },
        phases=cal["phases"],
        line=cal["line"],
        watchdog=cal["watchdog"],
        lockup=cal["lockup"],
        startup=cal["startup"],
        garage={k: Garage(**v) for k, v in cal["garage"].items()},
        limp_home_gear=cal["limp_home"]["gear"],
        freewheel=Freewheel(**cal["freewheel"]) if cal.get("freewheel") else None,
        adaptation=_adaptation(cal.get("adaptation")),
    )
    _check_gears(out, file)
    return out


def _check_gears(cal: Calibration, file: str) -> None:
    """The gears, their MV states and the shift lines between neighbours belong together."""
    forward = cal.forward
    for n, g in enumerate(forward, 1):
        if g != str(n):
            raise fail(file, f"gears.{n}", "the forward gears are numbered 1, 2, ... without a gap")
    for g in forward:
        if g not in cal.mv_gear:
            raise fail(file, f"gears.{g}", "every forward gear needs a ratio and MV states")
    for g, ratio in cal.ratio.items():
        # what the ratio monitoring divides by: a forward gear turns the output forward
        sign = 1.0 if g.isdigit() else -1.0 if g == "R" else 0.0
        if sign and not 0.0 < sign * ratio < math.inf:
            want = "> 0" if sign > 0 else "< 0 (reverse)"
            raise fail(file, f"gears.{g}.ratio", f"expected a finite ratio {want}, got {ratio:g}")
    for a, b in itertools.pairwise(forward):
        for key, tab in ((f"{a}-{b}", cal.up), (f"{b}-{a}", cal.down)):
            if key not in tab:
                raise fail(file, "shift_map", f"missing the line {key}")
    n_mv = len(cal.solenoids)
    for kind, states in (("gear", cal.mv_gear), ("shift", cal.mv_shift)):
        for key, bits in states.items():
            if len(bits) != n_mv:
                raise fail(file, f"hardware.mv.{kind}.{key}", f"expected {n_mv} solenoid states")
    for pos, garage in cal.garage.items():
        if garage.gear not in cal.elements or garage.on not in cal.elements[garage.gear]:
            raise fail(file, f"garage.{pos}", "expected a gear of [gears] and one of its elements")
    if cal.limp_home_gear not in cal.elements:
        raise fail(file, "limp_home.gear", "expected a gear of [gears]")
    fw = cal.freewheel
    if fw is not None and (fw.gear not in cal.elements or fw.element not in cal.elements[fw.gear]):
        raise fail(file, "freewheel", "expected a gear of [gears] and one of its elements")


def check_controller(cal: Calibration, actuators: Actuators, eds: list[str]) -> None:
    """The calibration drives the actuators the signal table puts on the bus."""
    mvs = actuators.names("mv")
    if sorted(cal.solenoids) != sorted(mvs):
        raise fail(cal.file, "hardware.mv.solenoids", f"expected the MVs of {actuators.file}: "
                   f"{', '.join(mvs) or 'none'}")  # fmt: skip
    for key, of in cal.eds_of.items():
        if of.eds not in eds:
            raise fail(cal.file, f"hardware.eds.{key}.eds", f"expected one of {', '.join(eds)}")


def _adaptation(a: Checked | None) -> Adaptation | None:
    if not a:
        return None
    return Adaptation(
        bool(a["learn"]), a["flare_rpm"], a["early_share"], a["step_s"], a["max_s"],
        dict(a["bands"]), {k: dict(v) for k, v in a["fast_fill_s"].items()},
    )  # fmt: skip


def _merge(base: Doc, new: Doc, where: str, file: str, replaced: dict[str, object]) -> None:
    """The overrides into the calibration's tables: only values it has (their types are the
    schema's to check, once merged); ``replaced`` notes what each replaced."""
    for k, v in new.items():
        if k not in base:
            raise fail(file, f"{where}.{k}", "no such calibration value to override")
        old = base[k]
        if isinstance(old, dict) and isinstance(v, dict):
            _merge(old, v, f"{where}.{k}", file, replaced)
        else:
            replaced[f"{where}.{k}"] = old
            _keeps_sign(k, old, v, f"{where}.{k}", file)
            base[k] = v


# The unit a calibration value's name ends in, in words: a time, a pressure, a speed, a share
QUANTITIES = {"_bar_per_s": ("a pressure rate", "bar/s"), "_s": ("a time", "s"),
              "_bar": ("a pressure", "bar"), "_rpm": ("a speed", "rpm"),
              "_pct": ("a percentage", "%")}  # fmt: skip  # the first that matches


def _keeps_sign(key: str, old: object, new: object, where: str, file: str) -> None:
    """A quantity the calibration has as a finite number >= 0 (a debounce time, a pressure, a
    shift speed) stays one: a negative or infinite override would switch a monitor off or
    time a phase backwards, not calibrate it."""
    quantity = next((q for suffix, q in QUANTITIES.items() if key.endswith(suffix)), None)
    numbers = [x for x in (new if isinstance(new, list) else [new]) if isinstance(x, int | float)]
    olds = old if isinstance(old, list) else [old]
    if quantity is None or not all(isinstance(x, int | float) and x >= 0 for x in olds):
        return
    noun, unit = quantity
    bad = [x for x in numbers if not isinstance(x, bool) and not (0.0 <= x < math.inf)]
    if bad:
        raise fail(file, where, f"expected {noun} >= 0 {unit}, got {bad[0]:g}")
