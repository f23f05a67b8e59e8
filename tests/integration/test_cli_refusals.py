"""Bad input that once gave tracebacks: circuit cross-references, unknown inputs, empty limit
windows, plant options, gear names, compare's arguments."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from support import REFERENCE, ROOT
from typer.testing import CliRunner

from gbtest.cli import app
from gbtest.errors import InputError
from gbtest.mechanics.loader import load_network
from gbtest.scenario.load import load_scenario

PAPER_FILE = ROOT / "scenarios" / "paper_n12.toml"


def _write_scenario(tmp_path: Path, text: str, name: str = "s.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    "old,new,message",
    [
        ('element = "A"\n', 'element = "AA"\n', "cylinder 'A'.element: no friction element 'AA'"),
        ('shaft = "engine"\nout = "line"', 'shaft = "crank"\nout = "line"', "no shaft 'crank'"),
        ('centrifugal = { shaft = "IN"', 'centrifugal = { shaft = "INX"', "no shaft 'INX'"),
        ('supply = "line"\nout = "pilot"', 'supply = "tank"\nout = "pilot"',
         "only an orifice may draw on or drain to the tank"),
    ],
)  # fmt: skip
def test_circuit_cross_reference_errors_name_the_circuit(
    tmp_path: Path, old: str, new: str, message: str
) -> None:
    ref = tmp_path / "reference"
    shutil.copytree(REFERENCE, ref)
    circ = ref / "hydraulics" / "zf5hp24.toml"
    text = circ.read_text()
    assert old in text
    circ.write_text(text.replace(old, new, 1))
    args = ["run", str(PAPER_FILE), "--out", str(tmp_path / "r")]
    res = CliRunner().invoke(app, args, env={"GBTEST_REFERENCE": str(ref)})
    assert res.exit_code == 2, res.output
    assert "zf5hp24.toml" in res.stderr and message in res.stderr, res.stderr
    assert "Traceback" not in res.output


@pytest.mark.parametrize(
    "file,old,new,field",
    [
        ("paper_n12.toml", '"i/EDS3" = 0.0', '"i/EDS9" = 0.0', "inputs.i/EDS9"),
        ("stall_test.toml", "brake = 1.0", 'brake = 1.0\n"f/AA" = 1.0', "inputs.f/AA"),
    ],
)
def test_unknown_inputs_are_refused_naming_the_file(
    tmp_path: Path, file: str, old: str, new: str, field: str
) -> None:
    text = (ROOT / "scenarios" / file).read_text()
    assert old in text
    path = _write_scenario(tmp_path, text.replace(old, new, 1))
    with pytest.raises(InputError, match=f"{path}: {field}: unknown input"):
        load_scenario(path)


def test_limits_fail_on_empty_windows_and_nan(tmp_path: Path) -> None:
    from gbtest.scoring.expectations import check_expectations

    sc = load_scenario(ROOT / "scenarios" / "stall_test.toml")
    net = load_network(sc.network)
    t = np.linspace(0.0, 3.0, 301)
    trace = {"t": t, "w/engine": np.full_like(t, 230.0), "v/vehicle": np.zeros_like(t)}
    assert check_expectations(sc, trace, ["1"], [], net) == []
    trace["v/vehicle"][150] = np.nan
    assert any("not a number" in f for f in check_expectations(sc, trace, ["1"], [], net))
    trace["v/vehicle"][150] = 0.0
    trace["t"] = t * 0.5  # the run ends at 1.5 s: the engine window [2.5, 3] s is empty
    assert any("no samples" in f for f in check_expectations(sc, trace, ["1"], [], net))


def test_run_on_the_acausal_model_with_plant_options(tmp_path: Path) -> None:
    text = PAPER_FILE.read_text().replace('model = "causal"', 'model = "acausal"')
    text = text.replace("[inputs]", '[plant]\nmethod = "LSODA"\nstep = 0.001\n\n[inputs]')
    path = _write_scenario(tmp_path, text, "acausal.toml")
    res = CliRunner().invoke(app, ["run", str(path), "--out", str(tmp_path / "r")])
    assert res.exit_code == 0, res.output
    entry = json.loads((tmp_path / "r" / "summary.json").read_text())["scenarios"][0]
    assert entry["model"] == "acausal" and entry["gear_sequence"] == ["N", "1", "2"]


def test_gear_names_are_checked(tmp_path: Path) -> None:
    text = (REFERENCE / "gearbox" / "zf5hp24.toml").read_text()
    path = tmp_path / "g.toml"
    path.write_text(text.replace('5 = { elements = ["B", "D"] }', 'M5 = { elements = ["B", "D"] }'))
    res = CliRunner().invoke(app, ["gearbox", str(path)])
    assert res.exit_code == 2 and "gearbox.gears.M5: a gear is named R, a number" in res.stderr


def test_compare_refuses_a_folder_and_bad_tolerances() -> None:
    res = CliRunner().invoke(app, ["compare", "acausal", "causal", str(ROOT / "scenarios")])
    assert res.exit_code == 2 and "is a folder" in res.stderr
    res = CliRunner().invoke(app, ["compare", "acausal", "causal", "--time-tol", "0"])
    assert res.exit_code == 2 and "--time-tol: expected a time > 0 s" in res.stderr


def test_nothing_to_do_is_an_error_not_a_pass(tmp_path: Path) -> None:
    """A CI job pointed at an empty folder, or a -k that selects nothing, must not go green."""
    empty = tmp_path / "empty"
    empty.mkdir()
    for args in (["check", str(empty)], ["run", str(empty), "--out", str(tmp_path / "r1")]):
        res = CliRunner().invoke(app, args)
        assert res.exit_code == 2, (args, res.output)
        assert res.stderr.strip() == f"gbtest: error: no scenario files in {empty}", res.stderr
    out = tmp_path / "r2"
    res = CliRunner().invoke(app, ["run", str(ROOT / "scenarios"), "-k", "no-such-name",
                                   "--out", str(out)])  # fmt: skip
    assert res.exit_code == 2, res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "-k 'no-such-name': selects none of the" in lines[0], lines
    assert not out.exists()  # refused before anything is written


def test_the_can_log_format_is_chosen_and_checked(tmp_path: Path) -> None:
    scen = str(ROOT / "scenarios" / "garage_n_d.toml")
    res = CliRunner().invoke(app, ["run", scen, "--can-log", "mdf4", "--out", str(tmp_path / "x")])
    assert res.exit_code == 2 and "--can-log: expected blf, asc, mf4, both or all" in res.stderr
    assert not (tmp_path / "x").exists()
    out = tmp_path / "r"
    res = CliRunner().invoke(app, ["run", scen, "--can-log", "asc", "--out", str(out)])
    assert res.exit_code == 0, res.output
    entry = json.loads((out / "summary.json").read_text())["scenarios"][0]
    assert list(entry["can_log"]) == ["asc"] and not list((out / "can").glob("*.blf"))


def test_two_scenarios_of_one_name_are_refused_in_one_run(tmp_path: Path) -> None:
    for folder in ("a", "b"):
        (tmp_path / folder).mkdir()
        shutil.copy(ROOT / "scenarios" / "garage_n_d.toml", tmp_path / folder / "g.toml")
    out = tmp_path / "r"
    res = CliRunner().invoke(app, ["run", str(tmp_path / "a"), str(tmp_path / "b"),
                                   "--out", str(out)])  # fmt: skip
    assert res.exit_code == 2, res.output
    (line,) = res.stderr.strip().splitlines()
    assert (
        f"{tmp_path / 'b' / 'g.toml'}: scenario.name: 'garage_n_d' is also the name of a "
        f"scenario in {tmp_path / 'a' / 'g.toml'}" in line
    )
    assert not out.exists()
