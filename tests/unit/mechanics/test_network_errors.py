"""Bad network files are refused with one line naming the file, the element and the reason."""

from __future__ import annotations

from pathlib import Path

import pytest
from support import REFERENCE
from typer.testing import CliRunner

from gbtest.cli import app

GOOD = (REFERENCE / "gearbox" / "zf5hp24.toml").read_text()


def _edit(old: str, new: str) -> str:
    assert old in GOOD, old
    return GOOD.replace(old, new, 1)


CASES = {
    "unknown_type": (GOOD + '\n[[flywheel]]\nname = "FW"\n', ["flywheel", "unknown element type"]),
    "unconnected_shaft": (
        GOOD + '\n[[shaft]]\nname = "spare"\nJ = 0.01\n',
        ["shaft 'spare'", "not connected"],
    ),
    "planetary_ratio_below_1": (
        _edit("ratio = 3.125", "ratio = 0.8"),
        ["planetary 'P2'.ratio", "expected a finite ratio > 1"],
    ),
    "planetary_ratio_equal_1": (
        _edit("ratio = 3.125", "ratio = 1.0"),
        ["planetary 'P2'.ratio", "expected a finite ratio > 1"],
    ),
    # it once reached the mode systems: "gear 'R': leaves the output undetermined"
    "planetary_ratio_infinite": (
        _edit("ratio = 3.125", "ratio = inf"),
        ["planetary 'P2'.ratio", "got inf"],
    ),
    # it once printed a ratio table
    "inertia_nan": (_edit("J = 0.030", "J = nan"), ["shaft 'IN'.J", "got nan"]),
    "inertia_infinite": (_edit("J = 0.030", "J = inf"), ["shaft 'IN'.J", "got inf"]),
    # it once gave a TypeError
    "include_not_an_array": (
        'include = "box.toml"\n' + GOOD,
        ["include: expected an array of tables [[include]]"],
    ),
    "shift_element_not_a_name": (
        _edit('1 = { elements = ["A", "FF"] }', '1 = { elements = [["A"], "FF"] }'),
        ["gearbox.gears.1.elements", "unknown shift element ['A']"],
    ),
    "gear_ratio_zero": (
        GOOD + '\n[[shaft]]\nname = "z"\nJ = 0.01\n\n[[gear]]\nname = "G0"\na = "OUT"\n'
        'b = "z"\nratio = 0.0\n',
        ["gear 'G0'.ratio", "other than 0"],
    ),
    "gear_with_zero_dof": (
        _edit('3 = { elements = ["A", "D"] }', '3 = { elements = ["A", "D", "B"] }'),
        ["gear '3'", "locks the gearbox", "0 degrees of freedom"],
    ),
    "gear_with_two_dof": (
        _edit('2 = { elements = ["A", "E"] }', '2 = { elements = ["A"] }'),
        ["gear '2'", "2 degrees of freedom"],
    ),
    "unknown_shaft": (_edit('b = "S1"', 'b = "S9"'), ["clutch 'C'.b", "unknown shaft 'S9'"]),
    "missing_field": (
        _edit("fn_max = 16000.0\n", ""),
        ["brake 'D'", "missing field 'fn_max'"],
    ),
    "wrong_type": (_edit("J = 0.008", 'J = "light"'), ["shaft 's'.J", "expected a number"]),
    "negative_inertia": (_edit("J = 0.008", "J = -0.008"), ["shaft 's'.J", ">= 0"]),
    "unknown_shift_element": (
        _edit('5 = { elements = ["B", "D"] }', '5 = { elements = ["B", "G"] }'),
        ["gearbox.gears.5.elements", "unknown shift element 'G'"],
    ),
    "unknown_field": (_edit('name = "P3"', 'name = "P3"\nteeth = 72'), ["planetary 'P3'.teeth"]),
    "duplicate_name": (_edit('name = "E"', 'name = "D"'), ["brake 'D'", "duplicate name"]),
    "bad_signal": (
        _edit('{ type = "input", name = "f/D" }', '{ type = "square" }'),
        ["brake 'D'.f_normalized.type", "unknown signal type 'square'"],
    ),
    "not_toml": ("[[shaft]\nname = 1\n", ["not valid TOML"]),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_network_file_gives_one_line(case: str, tmp_path: Path) -> None:
    text, expected = CASES[case]
    path = tmp_path / f"{case}.toml"
    path.write_text(text)
    res = CliRunner().invoke(app, ["gearbox", str(path)])
    assert res.exit_code == 2, res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert "Traceback" not in res.output
    assert lines[0].startswith(f"gbtest: error: {path}"), lines[0]
    for piece in expected:
        assert piece in lines[0], (piece, lines[0])


def test_missing_file(tmp_path: Path) -> None:
    res = CliRunner().invoke(app, ["gearbox", str(tmp_path / "nope.toml")])
    assert res.exit_code == 2
    assert "no such network file" in res.stderr


def test_included_file_errors_name_the_included_file(tmp_path: Path) -> None:
    (tmp_path / "box.toml").write_text(_edit("ratio = 3.125", "ratio = 0.5"))
    (tmp_path / "car.toml").write_text('[[include]]\nfile = "box.toml"\n')
    res = CliRunner().invoke(app, ["gearbox", str(tmp_path / "car.toml")])
    assert res.exit_code == 2
    assert "box.toml: planetary 'P2'" in res.stderr


@pytest.mark.parametrize(
    "old,new",
    [("[0.10, 1.88, 146.6]", "[0.10, 1.88, 0.0]"), ("[0.10, 1.88, 146.6]", "[]")],
    ids=["capacity-zero", "empty-row"],
)
def test_a_bad_converter_row_names_the_converter(tmp_path: Path, old: str, new: str) -> None:
    """They once raised ZeroDivisionError and IndexError."""
    text = (REFERENCE / "powertrain" / "e39_540i.toml").read_text()
    assert old in text
    text = text.replace(old, new, 1).replace('file = "', f'file = "{REFERENCE / "powertrain"}/')
    path = tmp_path / "car.toml"
    path.write_text(text)
    res = CliRunner().invoke(app, ["gearbox", str(path)])
    (line,) = res.stderr.splitlines()
    assert res.exit_code == 2 and ".characteristic: expected rows" in line, res.stderr
