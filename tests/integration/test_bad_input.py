"""The classes of bad input that once got through `gbtest check` (and then died in `run`, or
ran as if nothing were wrong): each is refused by check with exit 2 and one line naming the
file, the field and what was expected."""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from documents import SCENARIOS, closed_loop, dumps
from support import ROOT
from typer.testing import CliRunner

from gbtest.cli import app
from gbtest.session.suite import RunRequest, prepare

Doc = dict[str, Any]


def _set(path: tuple[object, ...], value: object) -> Callable[[Doc], None]:
    def edit(doc: Doc) -> None:
        node: Any = doc
        for k in path[:-1]:
            node = node[k]
        node[path[-1]] = value

    return edit


def _window(doc: Doc) -> None:
    doc["fault"][0].update(start=2.0, end=1.0)


CASES: list[tuple[str, str, Callable[[Doc], None], str, str]] = [
    # (id, seed, edit, field, what the line says)
    ("pedal-table-nan", "closed_loop", _set(("inputs", "pedal", "values", 2), math.nan),
     "inputs.pedal.values", "expected a list of finite numbers"),
    ("pedal-time-inf", "closed_loop", _set(("inputs", "pedal", "times", 2), math.inf),
     "inputs.pedal.times", "expected a list of finite numbers"),
    ("pedal-nan", "closed_loop", _set(("inputs", "pedal"), math.nan),
     "inputs.pedal", "expected a finite number, got nan"),
    ("pedal-range", "closed_loop", _set(("inputs", "pedal"), 1.5),
     "inputs.pedal", "expected values in [0, 1], the signal reaches 1.5"),
    ("brake-range", "rolling", _set(("inputs", "brake"), 2.0),
     "inputs.brake", "expected values in [0, 1], the signal reaches 2"),
    ("eds-nan", "open_loop", _set(("inputs", "i/EDS3"), math.nan),
     "inputs.i/EDS3", "expected a finite number"),
    ("eds-negative", "open_loop", _set(("inputs", "i/EDS3"), -0.5),
     "inputs.i/EDS3", "expected values in [0, inf]"),
    ("selector-time-nan", "closed_loop", _set(("inputs", "selector", 1, 0), math.nan),
     "inputs.selector", "at finite times in s"),
    ("duration-not-whole-ms", "open_loop", _set(("scenario", "duration"), 2.5005),
     "scenario.duration", "expected a whole number of ms, got 2.5005 s"),
    ("step-cycle", "closed_loop", _set(("plant", "step"), 3e-3),
     "plant.step", "expected a step that divides the 1 ms between trace samples"),
    ("duration-memory", "closed_loop", _set(("scenario", "duration"), 1e9),
     "scenario.duration", "1e+09 s is 1e+12 samples at 1 ms, about 6.52e+05 GiB of trace; "
     "expected at most 4 GiB"),
    ("limit-signal", "closed_loop", _set(("expect", "limit", 0, "signal"), "p/Q"),
     "expect.limit[0].signal", "unknown signal 'p/Q'; did you mean"),
    ("event-element", "closed_loop", _set(("expect", "event", 0, "element"), "Q"),
     "expect.event[0].element", "unknown element 'Q'; expected one of A, B"),
    ("gear-not-in-gearbox", "closed_loop", _set(("expect", "gear_sequence"), ["N", "7"]),
     "expect.gear_sequence[1]", "7: the gearbox has R, N, 1, 2, 3, 4, 5"),
    ("calibration-negative-time", "closed_loop",
     _set(("calibration", "watchdog", "timeout_s"), -1.0),
     "calibration.watchdog.timeout_s", "expected a time >= 0 s, got -1"),
    ("calibration-infinite-time", "closed_loop",
     _set(("calibration", "watchdog", "timeout_s"), math.inf),
     "calibration.watchdog.timeout_s", "expected a time >= 0 s, got inf"),
    ("calibration-pedal-order", "closed_loop",
     _set(("calibration", "shift_map", "pedal_pct"), [0.0, 50.0, 25.0, 75.0, 100.0]),
     "calibration.shift_map.pedal_pct", "expected pedal positions that increase"),
    ("calibration-list-types", "closed_loop",
     _set(("calibration", "shift_map", "pedal_pct"), ["a", "b", "c", "d", "e"]),
     "calibration.shift_map.pedal_pct", "expected at least two pedal positions"),
    ("calibration-gear-ratio", "closed_loop",
     _set(("calibration", "gears"), {"2": {"ratio": 0.0}}),
     "calibration.gears.2.ratio", "expected a finite ratio > 0, got 0"),
    ("vehicle-mass", "closed_loop", _set(("vehicle", "mass"), 1.8e9),
     "vehicle.mass", "expected 100 to 60000 kg"),  # it once reached the CAN codec as NaN
    ("empty-signal-sum", "open_loop", _set(("inputs", "i/EDS2"), []),
     "inputs.i/EDS2", "a non-empty list of them"),  # it once gave a ValueError in the run
    ("fault-window", "closed_loop", _window, "fault[0].end", "expected a time after start"),
    # a name no file system holds: it once raised OSError (File name too long)
    ("circuit-name-too-long", "open_loop", _set(("scenario", "circuit"), "c" * 600),
     "scenario.circuit", "no circuit file 'ccc"),
]  # fmt: skip


@pytest.mark.parametrize("seed,edit,field,says", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_check_refuses_it_in_one_line(
    tmp_path: Path, seed: str, edit: Callable[[Doc], None], field: str, says: str
) -> None:
    doc = SCENARIOS[seed]()
    edit(doc)
    file = tmp_path / "s.toml"
    file.write_text(dumps(doc))
    res = CliRunner().invoke(app, ["check", str(file)])
    assert res.exit_code == 2, res.stdout + res.stderr
    lines = res.stderr.splitlines()
    assert len(lines) == 1 and "Traceback" not in res.stderr, res.stderr
    assert lines[0].startswith(f"gbtest: error: {file}: {field}: "), lines[0]
    assert says in lines[0], lines[0]


def test_a_limit_on_an_unknown_signal_names_the_close_ones_not_all(tmp_path: Path) -> None:
    doc = closed_loop()
    doc["expect"]["limit"][0]["signal"] = "p/AA"
    file = tmp_path / "s.toml"
    file.write_text(dumps(doc))
    line = CliRunner().invoke(app, ["check", str(file)]).stderr.strip()
    reason = line.split("expect.limit[0].signal: ", 1)[1]
    assert reason.startswith("unknown signal 'p/AA'; did you mean p/A") and len(reason) < 200, line
    assert "w/engine" not in line  # the trace's 87 names are not listed


def test_quoted_input_is_clipped(tmp_path: Path) -> None:
    doc = closed_loop()
    doc["inputs"]["selector"] = "N" * 100_000
    file = tmp_path / "s.toml"
    file.write_text(dumps(doc))
    res = CliRunner().invoke(app, ["check", str(file)])
    (line,) = res.stderr.splitlines()
    assert res.exit_code == 2 and len(line) < 400 and " ... " in line, line[:500]
    assert line.endswith("(the manual gate: that gear)")  # what was expected survives


def test_a_long_scenario_name_still_makes_its_files(tmp_path: Path) -> None:
    doc = SCENARIOS["open_loop"]()
    doc["scenario"]["name"] = "n" * 600
    file = tmp_path / "s.toml"
    file.write_text(dumps(doc))
    res = CliRunner().invoke(app, ["run", str(file), "--out", str(tmp_path / "r")])
    assert res.exit_code == 0, res.stderr[-500:]
    traces = sorted((tmp_path / "r" / "traces").iterdir())
    assert [t.suffix for t in traces] == [".mf4", ".npz"]  # the two formats of --trace-format
    assert all(len(t.name) < 140 for t in traces)


@pytest.mark.parametrize(
    "args,says",
    [
        (["scenarios/paper_n12.toml", "--controller", "hardware", "--bus", "virtual:x"],
         "--controller hardware: applies to none of the selected scenarios (paper_n12)"),
        (["scenarios/paper_n12.toml", "--realtime"], "--realtime: applies to none"),
        (["scenarios/launch_1_2_by_hand.toml", "--model", "acausal"],
         "--model acausal: applies to none"),
        (["scenarios/paper_n12_closed_loop.toml", "--bus", "virtual:x"],
         "--bus: applies to none of the selected scenarios (paper_n12_closed_loop): none runs "
         "against a hardware controller"),
    ],
)  # fmt: skip
def test_an_option_no_selected_scenario_honours_is_refused(
    tmp_path: Path, args: list[str], says: str
) -> None:
    """It once ran the open-loop scenario without any controller and exited 0."""
    args = [str(ROOT / a) if a.startswith("scenarios/") else a for a in args]
    res = CliRunner().invoke(app, ["run", *args, "--out", str(tmp_path / "r")])
    assert res.exit_code == 2, res.stdout + res.stderr
    (line,) = res.stderr.splitlines()
    assert says in line, line
    assert not (tmp_path / "r").exists()  # refused before anything is written


def test_an_option_some_selected_scenarios_honour_runs_them(tmp_path: Path) -> None:
    """--model acausal over a folder with drivetrain scenarios: the plant ones take it."""
    folder = tmp_path / "mixed"
    folder.mkdir()
    for name in ("paper_n12.toml", "launch_1_2_by_hand.toml"):
        (folder / name).write_text((ROOT / "scenarios" / name).read_text())
    res = CliRunner().invoke(app, ["check", str(folder)])
    assert res.exit_code == 0, res.stderr
    suite = prepare(RunRequest([str(folder)], model="acausal", out=tmp_path / "r"))
    suite.executor.close()
    assert len(suite.picks) == 2


def test_a_path_no_file_system_holds_is_no_such_file() -> None:
    res = CliRunner().invoke(app, ["check", "x" * 600])
    (line,) = res.stderr.splitlines()
    assert res.exit_code == 2 and "no such scenario file or folder" in line, res.stderr


def test_a_neutral_gear_is_n_whatever_the_shift_table_calls_it(tmp_path: Path) -> None:
    """A run names its neutral gear N (gear_name); the check must take N, not the table's
    name, and refuse the table's name, which no run reports."""
    net = (ROOT / "reference" / "gearbox" / "zf5hp24.toml").read_text()
    net = net.replace(
        'N = { elements = ["F"], neutral = true }', 'P = { elements = ["F"], neutral = true }'
    )
    (tmp_path / "box.toml").write_text(net)
    car = (ROOT / "reference" / "powertrain" / "e39_540i.toml").read_text()
    (tmp_path / "car.toml").write_text(
        car.replace('file = "../gearbox/zf5hp24.toml"', 'file = "box.toml"')
    )
    text = (ROOT / "scenarios" / "launch_1_2_by_hand.toml").read_text()
    assert 'network = "powertrain/e39_540i.toml"' in text
    text = text.replace(
        'network = "powertrain/e39_540i.toml"', f'network = "{tmp_path / "car.toml"}"'
    )
    for gears, code in (('["N", "1"]', 0), ('["P", "1"]', 2)):
        file = tmp_path / "s.toml"
        file.write_text(re.sub(r"gear_sequence = \[[^]]*\]", f"gear_sequence = {gears}", text))
        res = CliRunner().invoke(app, ["check", str(file)])
        assert res.exit_code == code, (gears, res.stderr)


def test_a_limit_on_a_signal_of_the_chosen_model_is_taken(tmp_path: Path) -> None:
    """--model acausal: the limits are checked against the acausal trace's signals (it has
    V/pump, the causal one has not)."""
    doc = SCENARIOS["open_loop"]()
    doc["expect"]["limit"] = [{"signal": "V/pump", "max": 1.0}]
    file = tmp_path / "s.toml"
    file.write_text(dumps(doc))
    res = CliRunner().invoke(app, ["check", str(file)])
    assert res.exit_code == 2 and "unknown signal 'V/pump'" in res.stderr, res.stderr
    suite = prepare(RunRequest([str(file)], model="acausal", out=tmp_path / "r"))
    suite.executor.close()
    assert not suite.loaded.bad, suite.loaded.bad


def test_an_out_no_file_system_holds_is_one_line(tmp_path: Path) -> None:
    res = CliRunner().invoke(app, ["run", str(ROOT / "scenarios" / "paper_n12.toml"),
                                   "--out", str(tmp_path / ("a" * 300))])  # fmt: skip
    (line,) = res.stderr.splitlines()
    assert res.exit_code == 2 and "File name too long" in line, res.stderr
