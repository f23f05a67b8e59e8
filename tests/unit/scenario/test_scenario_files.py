"""Scenario files as a new user writes them wrong: one line per error naming the file, the
field path and what was expected; all errors of a file together; no traceback."""

from __future__ import annotations

from pathlib import Path

import pytest
from support import ROOT
from typer.testing import CliRunner

from gbtest.cli import app
from gbtest.scenario.load import load_scenarios

BASE = (ROOT / "scenarios" / "faults" / "can_engine_timeout.toml").read_text()
OPEN_LOOP = (ROOT / "scenarios" / "paper_n12.toml").read_text()
LOAD = (ROOT / "scenarios" / "paper_n12_load_effect.toml").read_text()
LOAD_E = 'filling = "E"\nsignal = "p/A"\nmin_depth_bar = 0.5\n'


def _load(text: str) -> str:
    assert LOAD_E in LOAD
    return LOAD.replace(LOAD_E, text)


FAULT = '[[fault]]\nfault = "can.timeout"\ntarget = "ENG_1"\nstart = 8.0\n'


def _fault(text: str) -> str:
    return BASE.replace(FAULT, text)


MALFORMED: dict[str, tuple[str, str]] = {
    "fault_name_typo": (
        _fault('[[fault]]\nfault = "can.timout"\ntarget = "ENG_1"\n'),
        "fault[0].fault: unknown fault 'can.timout'",
    ),
    "fault_without_class": (
        _fault('[[fault]]\nfault = "timeout"\ntarget = "ENG_1"\n'),
        "did you mean can.timeout",
    ),
    "fault_target_unknown": (
        _fault('[[fault]]\nfault = "can.timeout"\ntarget = "ENG1"\n'),
        "fault[0].target: can.timeout acts on a frame: one of ENG_1",
    ),
    "fault_start_after_run": (
        _fault('[[fault]]\nfault = "can.timeout"\ntarget = "ENG_1"\nstart = 20.0\n'),
        "fault[0].start: expected a time in [0, 14) s",
    ),
    "fault_end_before_start": (
        _fault('[[fault]]\nfault = "can.timeout"\ntarget = "ENG_1"\nstart = 8.0\nend = 7.0\n'),
        "fault[0].end: expected a time after start (8 s)",
    ),
    "fault_missing_parameter": (
        _fault('[[fault]]\nfault = "sensor.offset"\ntarget = "TurbineSpeed"\n'),
        "fault[0]: sensor.offset needs value (rpm or °C",
    ),
    "fault_parameter_out_of_range": (
        _fault('[[fault]]\nfault = "can.frame_loss"\ntarget = "ENG_1"\nprobability = 20\n'),
        "fault[0].probability: expected fraction in [0, 1]",
    ),
    "fault_parameter_of_another_fault": (
        _fault('[[fault]]\nfault = "can.timeout"\ntarget = "ENG_1"\nprobability = 0.2\n'),
        "fault[0].probability: unknown field for can.timeout",
    ),
    "fault_time_as_string": (
        _fault('[[fault]]\nfault = "can.timeout"\ntarget = "ENG_1"\nstart = "8 s"\n'),
        "fault[0].start: expected a time in s",
    ),
    "sensor_fault_in_open_loop": (
        OPEN_LOOP + '\n[[fault]]\nfault = "sensor.freeze"\ntarget = "OutputSpeed"\n',
        "fault[0]: sensor.freeze acts on what a controller reads",
    ),
    "bar_limit_on_a_speed": (
        BASE + '\n[[expect.limit]]\nsignal = "w/engine"\nmax_bar = 3.0\n',
        "expect.limit[0].max_bar: bar is for pressures",
    ),
    "limit_in_si_and_bar": (
        BASE + '\n[[expect.limit]]\nsignal = "p/A"\nmax = 3e5\nmax_bar = 3.0\n',
        "expect.limit[0].max_bar: give max (SI) or max_bar, not both",
    ),
    "selector_word": (
        BASE.replace('[0.5, "D"]', '[0.5, "Drive"]'),
        "inputs.selector: lever position 'Drive': expected P, R, N, D or M1, M2, ...",
    ),
    "gear_numbers_not_names": (
        BASE.replace("[expect]\n", "[expect]\ngear_sequence = [1, 2]\n"),
        'expect.gear_sequence: expected a list of gears ["N", "1", "2"]',
    ),
    "emergency_true": (
        BASE.replace(
            "emergency = { after = 8.1, within = 0.03, fault_code = 1 }", "emergency = true"
        ),
        "expect.emergency: expected false or { after = s, within = s }",
    ),
    "emergency_without_within": (
        BASE.replace(", within = 0.03", ""),
        "expect.emergency.within: expected a time in s",
    ),
    "shift_without_max": (
        BASE + '\n[[expect.shift]]\nfrom = "1"\nto = "2"\n',
        "expect.shift[0].max_s: expected a time in s",
    ),
    "shift_gear_word": (
        BASE + '\n[[expect.shift]]\nfrom = "first"\nto = "2"\nmax_s = 1.0\n',
        "expect.shift[0].from: expected a gear",
    ),
    "oil_temperature_in_kelvin": (
        BASE + "\n[initial]\noil_temp_c = 353.0\n",
        "initial.oil_temp_c: expected -40 to 150 °C",
    ),
    "initial_speed_without_gear": (
        BASE + "\n[initial]\nspeed_kmh = 80.0\n",
        'initial.gear: expected the gear the run starts in, e.g. "4"',
    ),
    "initial_speed_in_mph": (
        BASE + '\n[initial]\nspeed_mph = 50.0\ngear = "4"\n',
        "initial.speed_mph: unknown field",
    ),
    "initial_gear_unknown": (
        BASE.replace('[[0.0, "N"], [0.5, "D"]]', '"D"') + '\n[initial]\ngear = "6"\n',
        "initial.gear: expected one of R, N, 1, 2, 3, 4, 5",
    ),
    "initial_gear_with_the_lever_in_n": (
        BASE + '\n[initial]\nspeed_kmh = 80.0\ngear = "4"\n',
        "initial.gear: gear 4 needs the selector in D at t = 0",
    ),
    "initial_gear_at_a_standstill_for_the_virtual_egs": (
        BASE.replace('[[0.0, "N"], [0.5, "D"]]', '"D"') + '\n[initial]\ngear = "2"\n',
        "initial.speed_kmh: the virtual EGS takes a gear at power-on only rolling, above 150",
    ),
    "initial_reverse_for_the_virtual_egs": (
        BASE.replace('[[0.0, "N"], [0.5, "D"]]', '"R"')
        + '\n[initial]\nspeed_kmh = 5.0\ngear = "R"\n',
        "initial.gear: the virtual EGS's speed sensors have no direction",
    ),
    "vehicle_mass_infinite": (
        BASE + "\n[vehicle]\nmass = inf\n",
        "vehicle.mass: expected 100 to 60000 kg, got inf",
    ),
    "initial_speed_over_revs_the_engine": (
        BASE.replace('[[0.0, "N"], [0.5, "D"]]', '"D"')
        + "\n[initial]\nspeed_kmh = 150.0\ngear = 1\n",
        "initial.speed_kmh: 150 km/h in gear 1 turns the engine at 12676 rpm, above the 6500 rpm",
    ),
    "vehicle_weight_not_mass": (
        BASE + "\n[vehicle]\nweight = 2300.0\n",
        "vehicle.weight: unknown field",
    ),
    "vehicle_negative_mass": (
        BASE + "\n[vehicle]\nmass = -2300.0\n",
        "vehicle.mass: expected 100 to 60000 kg, got -2300",
    ),
    "calibration_typo": (
        BASE + "\n[calibration.fill.E]\nfast_bars = 6.0\n",
        "calibration.fill.E.fast_bars: no such calibration value to override",
    ),
    "calibration_wrong_type": (
        BASE + '\n[calibration.fill.E]\nfast_bar = "6"\n',
        "calibration.fill.E.fast_bar: expected a number",
    ),
    "sweep_missing_entry": (
        BASE + '\n[sweep]\n"fault[3].start" = [1.0, 2.0]\n',
        "sweep.fault[3].start: no entry [3] in the scenario",
    ),
    "sweep_zero_step": (
        BASE + '\n[sweep]\n"fault[0].start" = { from = 1.0, to = 2.0, step = 0.0 }\n',
        "sweep.fault[0].start: expected step > 0 and to >= from",
    ),
    "negative_seed": (
        BASE.replace("duration = 14.0", "duration = 14.0\nseed = -1"),
        "scenario.seed: expected an integer >= 0",
    ),
    "model_capitalised": (
        BASE.replace('model = "causal"', 'model = "Causal"'),
        "scenario.model: expected one of",
    ),
    "duration_with_unit": (
        BASE.replace("duration = 14.0", 'duration = "14 s"'),
        "scenario.duration: expected a number",
    ),
    "toml_syntax": (
        BASE.replace('name = "can_engine_timeout"', "name = can_engine_timeout"),
        "not valid TOML",
    ),
    "load_effect_not_a_pressure": (
        _load('filling = "E"\nsignal = "w/engine"\nmin_depth_bar = 0.5\n'),
        "expect.load_effect[1].signal: w/engine: expected a pressure, p/...",
    ),
    "load_effect_depth_twice": (
        _load('filling = "E"\nsignal = "p/A"\nmin_depth_bar = 0.5\nmin_depth = 5e4\n'),
        "expect.load_effect[1]: give min_depth (Pa) or min_depth_bar, one of them",
    ),
    "load_effect_unknown_cylinder": (
        _load('filling = "G"\nsignal = "p/A"\nmin_depth_bar = 0.5\n'),
        "expect.load_effect[1].filling: unknown cylinder 'G'",
    ),
    "load_effect_without_hydraulics": (
        (ROOT / "scenarios" / "stall_test.toml").read_text()
        + '\n[[expect.load_effect]]\nfilling = "E"\nsignal = "p/A"\nmin_depth_bar = 0.5\n',
        "expect.load_effect[0]: the drivetrain model has no hydraulics",
    ),
    "overlapping_faults": (
        BASE + '\n[[fault]]\nfault = "can.timeout"\ntarget = "ENG_1"\nstart = 9.0\n',
        "fault[1]: overlaps fault[0] (can.timeout on ENG_1)",
    ),
}


def _check(*paths: Path) -> tuple[int, str, str]:
    res = CliRunner().invoke(app, ["check", *map(str, paths)])
    return res.exit_code, res.stdout, res.stderr


@pytest.mark.parametrize("case", sorted(MALFORMED))
def test_malformed_scenario_gives_one_clear_line(case: str, tmp_path: Path) -> None:
    text, message = MALFORMED[case]
    path = tmp_path / f"{case}.toml"
    path.write_text(text)
    code, out, err = _check(path)
    assert code == 2, out
    errors = [ln for ln in err.splitlines() if ln.startswith("gbtest: error:")]
    assert len(errors) == 1, err
    assert f"{case}.toml" in errors[0] and message in errors[0], errors[0]
    assert "Traceback" not in out + err


def test_all_errors_of_a_file_are_reported_together(tmp_path: Path) -> None:
    text = BASE.replace('model = "causal"', 'model = "causal"\ncolour = "red"')
    text = text.replace('target = "ENG_1"', 'target = "ENG1"').replace(", within = 0.03", "")
    path = tmp_path / "three.toml"
    path.write_text(text + "\n[initial]\noil_temp_c = 353.0\n")
    code, _, err = _check(path)
    lines = [ln for ln in err.splitlines() if ln.startswith("gbtest: error:")]
    assert code == 2 and len(lines) == 4, err
    for field in ("scenario.colour", "fault[0].target", "expect.emergency.within", "oil_temp_c"):
        assert any(field in ln for ln in lines), (field, lines)


def test_bad_files_do_not_stop_the_good_ones(tmp_path: Path) -> None:
    (tmp_path / "a_bad.toml").write_text(MALFORMED["fault_name_typo"][0])
    (tmp_path / "b_bad.toml").write_text(MALFORMED["toml_syntax"][0])
    (tmp_path / "c_good.toml").write_text((ROOT / "scenarios" / "stall_test.toml").read_text())
    res = CliRunner().invoke(app, ["run", str(tmp_path), "--out", str(tmp_path / "r")])
    assert res.exit_code == 2
    assert "stall_test" in res.stdout and "pass" in res.stdout
    assert "Traceback" not in res.stdout + res.stderr


def test_sweep_expands_into_named_variants(tmp_path: Path) -> None:
    path = tmp_path / "sweep.toml"
    sweep = '\n[sweep]\n"fault[0].start" = { from = 4.0, to = 8.0, step = 2.0 }\n'
    sweep += '"initial.oil_temp_c" = [20.0, 90.0]\n'
    path.write_text(BASE.replace("after = 8.1,", "after = 4.1,") + sweep)
    variants = load_scenarios(path)
    assert len(variants) == 6
    names = [v.name for v in variants]
    assert names[0] == "can_engine_timeout[start=4.0,oil_temp_c=20.0]"
    assert len(set(names)) == 6
    assert [v.faults[0].start for v in variants] == [4.0, 4.0, 6.0, 6.0, 8.0, 8.0]
    assert [v.oil_temp_c for v in variants] == [20.0, 90.0] * 3
    assert variants[2].variant == {"fault[0].start": 6.0, "initial.oil_temp_c": 20.0}


def test_a_hardware_scenario_without_a_bus_is_refused_in_one_line(tmp_path: Path) -> None:
    path = tmp_path / "hw.toml"
    path.write_text(BASE.replace('controller = "virtual"', 'controller = "hardware"'))
    res = CliRunner().invoke(app, ["run", str(path), "--out", str(tmp_path / "r")])
    assert res.exit_code == 2
    assert "hw.toml: --bus: a hardware controller needs --bus INTERFACE:CHANNEL" in res.stderr
    res = CliRunner().invoke(app, ["run", str(path), "-j", "2", "--bus", "virtual:x"])
    assert res.exit_code == 2 and "hardware and real-time runs are serial" in res.stderr


def test_the_manual_gate_reaches_only_the_controller(tmp_path: Path) -> None:
    from gbtest.scenario.load import load_scenario
    from gbtest.scenario.model import MANUAL_GEAR

    sc = load_scenario(ROOT / "scenarios" / "manual_gate.toml")
    lever, gear = sc.inputs["selector"], sc.inputs[MANUAL_GEAR]
    assert [lever.value(t) for t in (5.0, 12.0, 17.0, 21.0)] == [3.0] * 4  # the valve body: D
    assert [gear.value(t) for t in (5.0, 12.0, 17.0, 21.0)] == [0.0, 3.0, 2.0, 0.0]
    path = tmp_path / "open.toml"
    path.write_text(OPEN_LOOP.replace('selector = [[0.0, "N"], [1.0, "D"]]',
                                      'selector = [[0.0, "N"], [1.0, "M2"]]'))  # fmt: skip
    code, _, err = _check(path)
    assert code == 2 and "inputs.selector: M2: the manual gate needs controller" in err
