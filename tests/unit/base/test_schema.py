"""The field idiom of gbtest.schema: types, units and ranges, enumerations with "did you mean",
lists and nested tables, cross-field checks, and every error of a file collected."""

from __future__ import annotations

import math
from typing import Any

import pytest

from gbtest.errors import InputError, InputErrors
from gbtest.schema import (
    Choice,
    Errors,
    Field,
    Flag,
    Integer,
    ListOf,
    Number,
    Pairs,
    Table,
    Text,
    check_fields,
    check_keys,
    optional,
)


def _read(spec: Any, value: object, where: str = "t") -> tuple[Any, list[str]]:
    errs = Errors("f.toml")
    got = spec.read(value, where, errs)
    return got, [str(e) for e in errs.items]


@pytest.mark.parametrize(
    "spec,value,message",
    [
        (Text(), 3, "f.toml: t: expected a string"),
        (Text("a name", empty=False), "", "f.toml: t: expected a name"),
        (Flag(), 1, "f.toml: t: expected true or false"),
        (Number(), True, "f.toml: t: expected a number"),  # a bool is no number
        (Number("a time", "s"), "8 s", "f.toml: t: expected a time in s"),
        (Integer(), 1.5, "f.toml: t: expected an integer"),
        (Integer(min=0), -1, "f.toml: t: expected an integer >= 0, got -1"),
        (Pairs(), [[0.0, 1.0], [0.0, 2.0]], "f.toml: t: the first column must increase"),
    ],
)
def test_a_wrong_value_says_what_was_expected(spec: Any, value: object, message: str) -> None:
    got, errors = _read(spec, value)
    assert got is None and errors == [message]


@pytest.mark.parametrize(
    "spec,value,message",
    [
        (Number(unit="kg", above=0.0), -2.0, "expected a number > 0 kg, got -2"),
        (Number(unit="kg", above=0.0), math.inf, "expected a number > 0 kg, got inf"),
        (Number(min=0.0), math.nan, "expected a number >= 0, got nan"),
        (Number("a temperature", "°C", min=-40, max=150), 353, "expected -40 to 150 °C, got 353"),
        (Number("a time", "s", min=0.0, below=14.0), 14.0, "expected a time in [0, 14) s, got 14"),
        (Number("fraction", min=0.0, max=1.0, interval=True), 2, "expected fraction in [0, 1]"),
        (Number(), math.inf, "expected a finite number, got inf"),
    ],
)
def test_a_number_out_of_range_says_the_range_with_its_unit(
    spec: Number, value: float, message: str
) -> None:
    _, errors = _read(spec, value)
    assert len(errors) == 1 and message in errors[0], errors


def test_numbers_in_range_are_floats_and_infinity_only_where_allowed() -> None:
    assert _read(Number(min=0.0, max=1.0), 1) == (1.0, [])
    assert isinstance(_read(Number(), 3)[0], float)
    assert _read(Number(finite=False, above=0.0), math.inf) == (math.inf, [])
    assert _read(Integer(min=0), 0) == (0, [])


def test_a_choice_names_the_nearest_value() -> None:
    spec = Choice(("causal", "acausal", "drivetrain"))
    assert _read(spec, "causal") == ("causal", [])
    _, errors = _read(spec, "Causal")
    assert errors == [
        "f.toml: t: expected one of causal, acausal, drivetrain; did you mean causal?"
    ]
    _, errors = _read(Choice(("R", "N", "1"), "a gear"), "first")
    assert errors == ["f.toml: t: expected a gear: R, N, 1"]  # nothing near: no guess


def test_a_list_checks_its_items_and_length() -> None:
    gears = ListOf(Choice(("N", "1", "2")), "a list of gears", min_len=1)
    assert _read(gears, ["N", "1"]) == (["N", "1"], [])
    for bad in ([], ["N", 1], "N"):  # a bad item makes the whole list wrong, said once
        assert _read(gears, bad) == (None, ["f.toml: t: expected a list of gears"])
    pair = ListOf(Number(), "two numbers", min_len=2, max_len=2)
    assert _read(pair, [1.0, 2.0, 3.0])[1] == ["f.toml: t: expected two numbers"]


def test_a_list_of_tables_reports_each_bad_item_and_keeps_the_good_ones() -> None:
    item = Table({"x": Field(Number())})
    got, errors = _read(ListOf(item, "[[t]] tables", each=True), [{"x": 1}, {"x": "a"}, 3])
    assert got == [{"x": 1.0}]
    assert errors == ["f.toml: t[1].x: expected a number", "f.toml: t[2]: expected a table"]


def test_a_table_collects_every_error_in_it_nested_tables_included() -> None:
    spec = Table(
        {
            "name": Field(Text()),
            "mass": Field(Number(unit="kg", above=0.0)),
            "wheel": Field(Table({"radius": Field(Number(unit="m", above=0.0))})),
            "tags": optional(ListOf(Text(), "a list of strings"), []),
        }
    )
    got, errors = _read(spec, {"mass": -1, "wheel": {"radius": "x", "width": 1}, "colour": 2})
    assert got is None
    assert errors == [
        "f.toml: t.colour: unknown field; expected mass, name, tags, wheel",
        "f.toml: t.name: expected a string",
        "f.toml: t.mass: expected a number > 0 kg, got -1",
        "f.toml: t.wheel.width: unknown field; expected radius",
        "f.toml: t.wheel.radius: expected a number in m",
    ]
    got, errors = _read(spec, {"name": "car", "mass": 1500, "wheel": {"radius": 0.3}})
    assert errors == [] and got == {"name": "car", "mass": 1500.0, "wheel": {"radius": 0.3},
                                    "tags": []}  # fmt: skip


def test_a_misspelt_field_is_reported_once_with_the_nearest_name() -> None:
    spec = Table({"duration": Field(Number()), "seeds": optional(Integer())})
    _, errors = _read(spec, {"duraton": 14.0, "seed": 1})
    assert errors == [
        "f.toml: t.duraton: unknown field; did you mean duration? expected duration, seeds",
        "f.toml: t.seed: unknown field; did you mean seeds? expected duration, seeds",
    ]  # not "t.duration: expected a number" besides


def test_a_partial_table_keeps_what_is_right_and_a_free_table_checks_its_values() -> None:
    spec = Table({"a": Field(Number()), "b": optional(Number(), 2.0)}, partial=True)
    assert _read(spec, {"a": "x"}) == ({"b": 2.0}, ["f.toml: t.a: expected a number"])
    shares = Table(rest=Number(min=0.0))
    assert _read(shares, {"1-2": 1.2, "2-3": 0.5}) == ({"1-2": 1.2, "2-3": 0.5}, [])
    assert _read(shares, {"1-2": -1})[1] == ["f.toml: t.1-2: expected a number >= 0, got -1"]


def test_a_cross_check_runs_once_the_fields_are_right() -> None:
    calls = []

    def ordered(t: dict[str, Any], where: str, errs: Errors) -> None:
        calls.append(t)
        if not t["lo"] < t["hi"]:
            errs.add(where, "expected lo < hi")

    spec = Table({"lo": Field(Number()), "hi": Field(Number())}, check=ordered)
    assert _read(spec, {"lo": 2, "hi": 1}) == (None, ["f.toml: t: expected lo < hi"])
    assert _read(spec, {"lo": "x", "hi": 1})[1] == ["f.toml: t.lo: expected a number"]
    assert len(calls) == 1  # not with a wrong field: it would judge a default
    assert _read(spec, {"lo": 1, "hi": 2}) == ({"lo": 1.0, "hi": 2.0}, [])


def test_a_missing_field_can_be_named_on_its_table() -> None:
    spec = Table({"value": Field(Number(), missing="sensor.offset needs value (rpm)")})
    assert _read(spec, {}, "fault[0]")[1] == ["f.toml: fault[0]: sensor.offset needs value (rpm)"]


def test_errors_are_raised_together_and_each_line_once_where_asked() -> None:
    errs = Errors("f.toml", unique=True)
    errs.raise_any()  # nothing to raise
    for _ in range(3):
        errs.add("a", "expected a number")
    errs.add("b", "expected a string")
    with errs.section():
        raise InputError("other.toml", "c", "no such file")
    with pytest.raises(InputErrors) as info:
        errs.raise_any()
    assert str(info.value).splitlines() == [
        "f.toml: a: expected a number",
        "f.toml: b: expected a string",
        "other.toml: c: no such file",
    ]


def test_check_keys_returns_the_unknown_ones() -> None:
    errs = Errors("f.toml")
    assert check_keys({"matrix": {}, "other": 1}, ("matrix",), "", errs) == ["other"]
    assert [str(e) for e in errs.items] == ["f.toml: other: unknown field; expected matrix"]


def test_network_fields_by_kind_raise_their_first_error_naming_a_missing_field() -> None:
    fields = {"name": Field("name"), "c": Field("positive", doc="N·m/rad"),
              "d": Field("nonneg", False, 0.0)}  # fmt: skip
    assert check_fields("n.toml", "spring 'k'", {"name": "k", "c": 2}, fields) == {
        "name": "k",
        "c": 2.0,
        "d": 0.0,
    }
    with pytest.raises(InputError, match=r"^n.toml: spring 'k': missing field 'c' \(N·m/rad\)$"):
        check_fields("n.toml", "spring 'k'", {"name": "k"}, fields)
    with pytest.raises(InputError, match=r"spring 'k'.c: expected a value > 0, got 0$"):
        check_fields("n.toml", "spring 'k'", {"name": "k", "c": 0, "d": -1}, fields)
