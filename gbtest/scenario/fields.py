"""The fields of a scenario file, said once as data (``gbtest.schema``): what each table holds,
its types, ranges and units, and the checks across its fields. ``load.py`` reads a file with
them; what needs the drivetrain (a rolling start) is checked apart, in ``checks.py``."""

from __future__ import annotations

import re
from dataclasses import dataclass
from functools import cache

from gbtest.plant.base import INPUT_RANGES
from gbtest.scenario.model import (
    CONTROLLERS,
    DEFAULT_CIRCUIT,
    MODE_BY_NAME,
    MODELS,
    NAMED_GEARS,
    PLANT_OPTIONS,
    is_gear,
)
from gbtest.schema import (
    Checked,
    Choice,
    CrossCheck,
    Errors,
    Field,
    Flag,
    Integer,
    Invalid,
    ListOf,
    Number,
    Spec,
    Table,
    Text,
    optional,
)

# the tables of a scenario file, in the order they are read
DOCUMENT = ("scenario", "inputs", "initial", "vehicle", "parameters", "plant", "calibration",
            "fault", "expect", "sweep")  # fmt: skip

HEAD = Table(
    {
        "name": Field(Text()),
        "description": optional(Text(), ""),
        "tags": optional(ListOf(Text(), "a list of strings"), []),
        "model": optional(Choice(MODELS), "drivetrain"),
        "network": optional(Text()),  # the drivetrain model's (a plant's: its circuit's)
        "circuit": optional(
            Text("a circuit file (beside the scenario, or in reference/)"), DEFAULT_CIRCUIT
        ),
        "duration": Field(Number("a duration", "s", above=0.0, what="a number")),
        "controller": optional(Choice(CONTROLLERS), "none"),
        "seed": optional(Integer(min=0, what="an integer >= 0"), 0),
        "bus": optional(Text("INTERFACE:CHANNEL")),
        "xfail": optional(Text("the reason (a string)")),
    },
    what="the [scenario] table",
    partial=True,
)

PLANT = Table(
    {  # the acausal model's solver method, else step or tolerances
        key: optional(Choice(("BDF", "LSODA", "Radau")) if key == "method" else Number(above=0.0))
        for key in PLANT_OPTIONS
    },
    what="a table of solver options",
    unknown="unknown option",
)


def _vehicle_field(unit: str, lo: float, hi: float) -> Field:
    return optional(Number(unit=unit, min=lo, max=hi))


# [vehicle]: what a scenario may change of the network's vehicle (its fields there), within
# what a road vehicle has [E]: from a light car to a heavy truck, wheels from a scooter's to a
# tractor's; outside them the plant leaves the range its step and tolerances were made for
VEHICLE_FIELDS = {
    "mass": _vehicle_field("kg", 100.0, 60000.0),
    "radius": _vehicle_field("m", 0.1, 1.5),
    "J_wheels": _vehicle_field("kg·m²", 0.0, 500.0),
    "c_w": _vehicle_field("", 0.0, 2.0),
    "A_f": _vehicle_field("m²", 0.0, 15.0),
    "f_r": _vehicle_field("", 0.0, 0.1),
    "rho_air": _vehicle_field("kg/m³", 0.5, 2.0),
}
VEHICLE = Table(VEHICLE_FIELDS, what=f"a table: {', '.join(VEHICLE_FIELDS)}")


@dataclass(frozen=True)
class Gear(Spec[str]):
    """A gear by the name a shift table gives it (the network's gearbox says which exist)."""

    what: str = f"a gear: {', '.join(NAMED_GEARS)} or a forward gear 1, 2, ..."

    def parse(self, value: object) -> str:
        if not isinstance(value, str) or not is_gear(value):
            raise Invalid(f"expected {self.what}")
        return value


@dataclass(frozen=True)
class GearName(Spec[str]):
    """A gear by its name, ``"4"``, or its number, ``4``."""

    what: str = 'the gear the run starts in, e.g. "4"'

    def parse(self, value: object) -> str:
        if isinstance(value, int) and not isinstance(value, bool):
            return str(value)
        if not isinstance(value, str):
            raise Invalid(f"expected {self.what}")
        return value


@dataclass(frozen=True)
class RequirementId(Spec[str]):
    """A requirement's id, as a requirements tool (DOORS, Polarion, Jira) spells it: letters,
    digits and ``- _ . : /``, starting with a letter or digit, at most 64 characters."""

    what: str = 'a requirement id, e.g. "REQ-TCU-042"'

    def parse(self, value: object) -> str:
        if not isinstance(value, str) or not REQUIREMENT_ID.fullmatch(value):
            raise Invalid(f"expected {self.what} (letters, digits and - _ . : /)")
        return value


REQUIREMENT_ID = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.:/-]{0,63}")
REQUIREMENT = optional(RequirementId())
# the expectations that are no table, whose requirement ids [expect.ids] gives
UNTABLED = ("gear_sequence", "max_jerk", "emergency", "no_shift_in_emergency", "no_tie_up",
            "shift_limits")  # fmt: skip

GRADE = INPUT_RANGES["road/grade"]  # rise/run
INITIAL = Table(
    {
        "oil_temp_c": optional(Number("a temperature", "°C", min=-40.0, max=150.0)),
        "grade_pct": optional(  # the road/grade input's range, in %
            Number(
                "a grade",
                "%",
                min=100.0 * GRADE[0],
                max=100.0 * GRADE[1],
                what="a grade in % (rise/run)",
            )
        ),
        "speed_kmh": optional(Number("a road speed", "km/h", min=0.0, max=300.0)),
        "gear": optional(GearName()),
    },
    what="a table: oil_temp_c, grade_pct, speed_kmh, gear",
)

TIME = Number("a time", "s")


def _window_fields(duration: float) -> dict[str, Field]:
    return {"after": optional(TIME, 0.0), "before": optional(TIME, duration)}


def _window(duration: float) -> CrossCheck:
    def check(t: Checked, where: str, errs: Errors) -> None:
        after, before = t["after"], t["before"]
        if not 0.0 <= after <= before <= duration:
            errs.add(where, f"time window [{after:g}, {before:g}] s must lie within the run "
                     f"[0, {duration:g}] s")  # fmt: skip

    return check


def _limit_check(duration: float) -> CrossCheck:
    window = _window(duration)

    def check(t: Checked, where: str, errs: Errors) -> None:
        for key in ("min", "max"):
            si, bar = t[key], t[f"{key}_bar"]
            if si is not None and bar is not None:
                errs.add(f"{where}.{key}_bar", f"give {key} (SI) or {key}_bar, not both")
            elif bar is not None and not t["signal"].startswith("p/"):
                errs.add(f"{where}.{key}_bar", "bar is for pressures (p/...); use SI units")
        if all(t[k] is None for k in ("min", "max", "min_bar", "max_bar")):
            errs.add(where, "a limit needs min, max or both")
        window(t, where, errs)

    return check


def _load_effect_check(duration: float) -> CrossCheck:
    window = _window(duration)

    def check(t: Checked, where: str, errs: Errors) -> None:
        if not t["signal"].startswith("p/"):
            errs.add(f"{where}.signal", f"{t['signal']}: expected a pressure, p/...")
        if (t["min_depth"] is None) == (t["min_depth_bar"] is None):
            errs.add(where, "give min_depth (Pa) or min_depth_bar, one of them")
        window(t, where, errs)

    return check


def _shift_check(t: Checked, where: str, errs: Errors) -> None:
    if not 0.0 <= t["min_s"] < t["max_s"]:
        errs.add(where, "expected 0 <= min_s < max_s")


def _emergency_check(duration: float) -> CrossCheck:
    def check(t: Checked, where: str, errs: Errors) -> None:
        if not 0.0 <= t["after"] < duration or t["within"] <= 0.0:
            errs.add(where, f"expected 0 <= after < {duration:g} s and within > 0 s")

    return check


@dataclass(frozen=True)
class NumberOrTable(Spec[Checked]):
    """A bound given as a number alone or as a table with it (and a window): the number is
    the table's ``key``."""

    table: Table
    key: str
    number: Number
    what: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "what", self.what or self.number.what)

    def read(self, value: object, where: str, errs: Errors) -> Checked | None:
        if isinstance(value, dict):
            return self.table.read(value, where, errs)
        if self.number.read(value, where, errs) is None:
            return None
        return self.table.read({self.key: value}, where, errs)


@dataclass(frozen=True)
class FalseOrTable(Spec[Checked]):
    """``false`` (read as ``{}``) or a table."""

    table: Table
    what: str

    def read(self, value: object, where: str, errs: Errors) -> Checked | None:
        if value is False:
            return {}
        if not isinstance(value, dict):
            errs.add(where, f"expected {self.what}")
            return None
        return self.table.read(value, where, errs)


def _tables_of(item: Table, key: str) -> Field:
    return optional(ListOf(item, f"[[expect.{key}]] tables", each=True), [])


@cache
def expect_table(duration: float) -> Table:
    """[expect], for a run of ``duration`` s (the time windows lie within it)."""
    window = _window_fields(duration)
    jerk = Number("a jerk", "m/s³", above=0.0)
    return Table(
        {
            "gear_sequence": optional(ListOf(Gear(), 'a list of gears ["N", "1", "2"]', min_len=1)),
            "event": _tables_of(
                Table(
                    {
                        "element": Field(Text()),
                        "to": Field(Choice(tuple(MODE_BY_NAME), "a mode")),
                        **window,
                        "id": REQUIREMENT,
                    },
                    check=_window(duration),
                ),
                "event",
            ),
            "limit": _tables_of(
                Table(
                    {
                        "signal": Field(Text()),
                        "min": optional(Number(what="a number (SI units)")),
                        "max": optional(Number(what="a number (SI units)")),
                        "min_bar": optional(Number("a pressure", "bar")),
                        "max_bar": optional(Number("a pressure", "bar")),
                        **window,
                        "id": REQUIREMENT,
                    },
                    check=_limit_check(duration),
                ),
                "limit",
            ),
            "shift": _tables_of(
                Table(
                    {
                        "from": Field(Gear()),
                        "to": Field(Gear()),
                        "min_s": optional(TIME, 0.0),
                        "max_s": Field(TIME),
                        "id": REQUIREMENT,
                    },
                    check=_shift_check,
                ),
                "shift",
            ),
            "load_effect": _tables_of(
                Table(
                    {
                        "filling": Field(Text()),
                        "signal": Field(Text()),
                        "min_depth": optional(Number("a pressure", "Pa", above=0.0)),
                        "min_depth_bar": optional(Number("a pressure", "bar", above=0.0)),
                        **window,
                        "id": REQUIREMENT,
                    },
                    check=_load_effect_check(duration),
                ),
                "load_effect",
            ),
            "max_jerk": optional(
                NumberOrTable(
                    Table(
                        {"max": Field(jerk), **window, "id": REQUIREMENT}, check=_window(duration)
                    ),
                    "max",
                    jerk,
                )
            ),
            "emergency": optional(
                FalseOrTable(
                    Table(
                        {
                            "after": Field(TIME),
                            "within": Field(TIME),
                            "fault_code": optional(Integer(what="an integer fault code")),
                            "id": REQUIREMENT,
                        },
                        check=_emergency_check(duration),
                    ),
                    "false or { after = s, within = s }",
                )
            ),
            "no_shift_in_emergency": optional(Flag(), False),
            "no_tie_up": optional(Flag(), False),
            "shift_limits": optional(Flag(), False),
            "ids": optional(
                Table(
                    {k: REQUIREMENT for k in UNTABLED},
                    what=f"a table of requirement ids: {', '.join(UNTABLED)}",
                    unknown="not an expectation without a table of its own (those take id)",
                ),
                {},
            ),
        },
        partial=True,
    )


# what a closed-loop [expect] field needs: the controller
NEEDS_CONTROLLER = {
    "emergency": "the emergency program needs controller = 'virtual'",
    "no_shift_in_emergency": "needs controller = 'virtual'",
}
