"""Sweep files ([matrix]): variants, their ids, one-line errors, and picking one variant."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from support import ROOT
from typer.testing import CliRunner

from gbtest.cli import app
from gbtest.session.matrix import load_variants

MANOEUVRES = ROOT / "sweeps" / "manoeuvres"
GOOD = f"""
[matrix]
name = "small"
scenarios = ["{MANOEUVRES / "garage_n_d.toml"}", "{MANOEUVRES / "garage_n_r.toml"}"]
seeds = [0, 1]

[matrix.parameters]
"initial.oil_temp_c" = [20.0, 80.0]

[[matrix.fault]]
fault = "none"

[[matrix.fault]]
label = "loss"
fault = "can.frame_loss"
target = "GBX_SENSORS"
probability = 0.2
start = 1.0
"""


def _write(tmp_path: Path, text: str, name: str = "m.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_a_matrix_crosses_its_axes_into_named_variants_with_stable_ids(tmp_path: Path) -> None:
    variants, info = load_variants(_write(tmp_path, GOOD))
    assert info is not None and info.matrix
    assert len(variants) == 2 * 2 * 2 * 2  # scenarios x faults x temperatures x seeds
    assert info.axes == {
        "scenario": ["garage_n_d", "garage_n_r"],
        "fault": ["none", "loss"],
        "initial.oil_temp_c": [20.0, 80.0],
        "seed": [0, 1],
    }
    sc = variants[-1].scenario
    assert sc.name == "garage_n_r[fault=loss,oil_temp_c=80.0,seed=1]"
    assert sc.variant == {
        "scenario": "garage_n_r",
        "fault": "loss",
        "initial.oil_temp_c": 80.0,
        "seed": 1,
    }
    assert sc.oil_temp_c == 80.0 and sc.seed == 1
    assert [f.spec.key for f in sc.faults] == ["can.frame_loss"]
    assert variants[0].scenario.faults == [] and variants[0].sweep == "small"
    ids = [v.scenario.run_id() for v in variants]
    assert len(set(ids)) == len(ids)
    again, _ = load_variants(_write(tmp_path, GOOD))
    assert [v.scenario.run_id() for v in again] == ids  # same inputs, same ids
    # another value of one parameter changes the ids of the variants that have it, only
    other, _ = load_variants(_write(tmp_path, GOOD.replace("[20.0, 80.0]", "[20.0, 90.0]")))
    same = [a == b for a, b in zip(ids, (v.scenario.run_id() for v in other), strict=True)]
    assert same == [v.scenario.oil_temp_c == 20.0 for v in variants]


def test_a_count_spaces_an_axis_evenly_with_both_ends(tmp_path: Path) -> None:
    """{ from, to, count }: a grid's axis of count values, the ends exact (a step of 0.1
    from 0.6 would drift), integers kept for integer ends."""
    text = _field(GOOD, "[20.0, 80.0]", "{ from = -20.0, to = 115.0, count = 10 }")
    text = _field(text, "seeds = [0, 1]", "seeds = { from = 0, to = 6, count = 4 }")
    variants, info = load_variants(_write(tmp_path, text))
    assert info is not None
    temps = info.axes["initial.oil_temp_c"]
    assert temps == [-20.0 + 15.0 * k for k in range(10)] and temps[-1] == 115.0
    assert info.axes["seed"] == [0, 2, 4, 6] and all(type(s) is int for s in info.axes["seed"])
    assert len(variants) == 2 * 2 * 10 * 4
    assert {v.scenario.oil_temp_c for v in variants} == set(temps)


def test_a_fault_with_expectations_replaces_the_manoeuvres(tmp_path: Path) -> None:
    text = GOOD.replace(
        "probability = 0.2\nstart = 1.0",
        "probability = 0.2\nstart = 1.0\nexpect = { emergency = false }",
    )
    variants, _ = load_variants(_write(tmp_path, text))
    nominal, faulted = variants[0].scenario.expect, variants[-1].scenario.expect
    assert nominal.gear_sequence == ["N", "1"] and faulted.gear_sequence is None
    assert faulted.emergency is not None and faulted.emergency.never


def _field(text: str, old: str, new: str) -> str:
    assert old in text, old
    return text.replace(old, new)


BAD = {
    "unknown_key": (
        _field(GOOD, "seeds = ", "seed = "),
        "matrix.seed: unknown field; did you mean seeds?",
    ),
    "parameter_typo": (
        _field(GOOD, '"initial.oil_temp_c"', '"initial.oil_tmp"'),
        'matrix.parameters."initial.oil_tmp": unknown field; did you mean oil_temp_c?',
    ),
    "parameter_value": (
        _field(GOOD, '"initial.oil_temp_c" = [20.0, 80.0]', '"initial.oil_temp_c" = [20.0, 300.0]'),
        'matrix.parameters."initial.oil_temp_c": expected -40 to 150 °C',
    ),
    "calibration_value": (
        _field(
            GOOD, '"initial.oil_temp_c" = [20.0, 80.0]', '"calibration.fill.E.fast_bar" = ["x"]'
        ),
        'matrix.parameters."calibration.fill.E.fast_bar": expected a number',
    ),
    "reserved_parameter": (
        _field(GOOD, '"initial.oil_temp_c"', '"fault[0].start"'),
        'matrix.parameters."fault[0].start": the matrix has its own axes for this field',
    ),
    "fault_target": (
        _field(GOOD, 'target = "GBX_SENSORS"', 'target = "GBX_SENSOR"'),
        "matrix.fault[1].target",
    ),
    "fault_window": (_field(GOOD, "start = 1.0", "start = 9.0"), "matrix.fault[1]"),
    "fault_name": (_field(GOOD, '"can.frame_loss"', '"can.frameloss"'), "matrix.fault[1].fault"),
    "fault_expect": (
        _field(GOOD, "start = 1.0", 'start = 1.0\nexpect = { gears = ["N"] }'),
        "matrix.fault[1].expect.gears: unknown field",
    ),
    "duplicate_label": (_field(GOOD, 'label = "loss"', 'label = "none"'), "matrix.fault[1].label"),
    "same_fault_twice": (
        GOOD + '\n[[matrix.fault]]\nlabel = "loss2"\nfault = "can.frame_loss"\n'
        'target = "GBX_SENSORS"\nprobability = 0.2\nstart = 1.0\n',
        "matrix.fault[2]: the same fault and expectations as an earlier entry",
    ),
    "no_scenario": (
        _field(GOOD, 'garage_n_r.toml"]', 'garage_n_x.toml"]'),
        "matrix.scenarios[1]: no scenario file",
    ),
    "seeds": (
        _field(GOOD, "seeds = [0, 1]", "seeds = [-1]"),
        "matrix.seeds: expected integers >= 0",
    ),
    "count_one": (
        _field(GOOD, "[20.0, 80.0]", "{ from = 20.0, to = 80.0, count = 1 }"),
        'matrix.parameters."initial.oil_temp_c": expected count = an integer >= 2, got 1',
    ),
    "count_fraction": (
        _field(GOOD, "[20.0, 80.0]", "{ from = 20.0, to = 80.0, count = 2.5 }"),
        'matrix.parameters."initial.oil_temp_c": expected count = an integer >= 2, got 2.5',
    ),
    "count_and_step": (
        _field(GOOD, "[20.0, 80.0]", "{ from = 20.0, to = 80.0, count = 3, step = 30.0 }"),
        'matrix.parameters."initial.oil_temp_c": expected a list, { from = a, to = b, step = s }',
    ),
    "count_backwards": (
        _field(GOOD, "[20.0, 80.0]", "{ from = 80.0, to = 20.0, count = 3 }"),
        'matrix.parameters."initial.oil_temp_c": expected to > from',
    ),
    "heatmap_value": (
        GOOD + '[[matrix.heatmap]]\nvalue = "1-2.peak_jerks"\nrows = "fault"\n',
        "matrix.heatmap[0].value: expected verdict, emergency, wall_s or a shift KPI",
    ),
    "heatmap_element": (
        GOOD + '[[matrix.heatmap]]\nvalue = "1-2.oncoming_peak_bar"\nrows = "fault"\n',
        "matrix.heatmap[0].value: oncoming_peak_bar is per element",
    ),
    "heatmap_rows": (
        GOOD + '[[matrix.heatmap]]\nvalue = "verdict"\nrows = "oil"\n',
        "matrix.heatmap[0].rows: expected an axis: scenario, fault, initial.oil_temp_c, seed",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_a_bad_sweep_file_gives_one_line_naming_the_field(case: str, tmp_path: Path) -> None:
    text, message = BAD[case]
    path = _write(tmp_path, text, f"{case}.toml")
    res = CliRunner().invoke(app, ["run", str(path), "--out", str(tmp_path / "r")])
    assert res.exit_code == 2, res.output
    errors = [ln for ln in res.stderr.splitlines() if ln.startswith("gbtest: error:")]
    # 16 variants share the mistake: it is reported once
    assert len(errors) == 1, res.stderr
    assert f"{case}.toml: " in errors[0] and message in errors[0], errors[0]
    assert "Traceback" not in res.output
    res = CliRunner().invoke(app, ["check", str(path)])
    assert res.exit_code == 2 and message in res.stderr


def test_one_variant_reruns_by_its_printed_id(tmp_path: Path) -> None:
    path = _write(tmp_path, GOOD.replace("seeds = [0, 1]\n", ""))
    out = tmp_path / "r"
    res = CliRunner().invoke(
        app, ["run", str(path), "-k", "garage_n_d[fault=loss", "--out", str(out)]
    )
    assert res.exit_code == 0, res.output
    lines = [ln for ln in res.stderr.splitlines() if ln.startswith("[")]
    assert len(lines) == 2 and all(" id " in ln for ln in lines)
    first = json.loads((out / "summary.json").read_text())["scenarios"][0]
    assert f"id {first['id']}" in lines[0] or f"id {first['id']}" in lines[1]
    again = tmp_path / "again"
    res = CliRunner().invoke(
        app, ["run", str(path), "--variant", first["id"][:8], "--out", str(again)]
    )
    assert res.exit_code == 0, res.output
    entries = json.loads((again / "summary.json").read_text())["scenarios"]
    assert [(e["name"], e["id"]) for e in entries] == [(first["name"], first["id"])]
    assert entries[0]["trace_sha256"] == first["trace_sha256"]  # the same run, bit for bit
    assert (
        CliRunner()
        .invoke(app, ["run", str(path), "-k", first["id"], "--out", str(tmp_path / "k")])
        .exit_code
        == 0
    )
    res = CliRunner().invoke(app, ["run", str(path), "--variant", "ffffffff"])
    assert res.exit_code == 2 and "--variant: no variant with id ffffffff" in res.stderr


def test_hardware_runs_are_not_distributed(tmp_path: Path) -> None:
    path = _write(tmp_path, GOOD)
    for how in (["-j", "2"], ["--cluster", "local"]):
        res = CliRunner().invoke(
            app,
            [
                "run",
                str(path),
                "--controller",
                "hardware",
                "--bus",
                "virtual:x",
                *how,
                "--out",
                str(tmp_path / "r"),
            ],
        )
        assert res.exit_code == 2, res.output
        assert "hardware and real-time runs are serial" in res.stderr
        assert len(res.stderr.strip().splitlines()) == 1 and "Traceback" not in res.output
    assert not (tmp_path / "r").exists()  # refused before anything ran


def test_a_cluster_that_cannot_be_had_is_one_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import socket
    import sys

    from gbtest.session import executors

    path = _write(tmp_path, GOOD)
    args = ["run", str(path), "-k", "garage_n_d[fault=none,oil_temp_c=20.0,seed=0]"]
    with socket.socket() as s:  # a loopback port nothing listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    monkeypatch.setattr(executors, "CONNECT_TIMEOUT_S", 1.0)
    res = CliRunner().invoke(app, [*args, "--cluster", f"tcp://127.0.0.1:{port}"])
    assert res.exit_code == 3, res.output
    assert f"--cluster tcp://127.0.0.1:{port}: no Dask scheduler answers" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
    res = CliRunner().invoke(app, [*args, "--cluster", "127.0.0.1"])
    assert res.exit_code == 2 and "expected tcp://HOST:PORT or local" in res.stderr
    monkeypatch.setitem(sys.modules, "distributed", None)  # as if the extra were missing
    res = CliRunner().invoke(app, [*args, "--cluster", "local"])
    assert res.exit_code == 2
    assert res.stderr.strip() == (
        'gbtest: error: --cluster: needs Dask\'s distributed scheduler: pip install -e ".[cluster]"'
    )


def test_seed_on_the_command_line_and_a_seed_axis_are_refused(tmp_path: Path) -> None:
    path = _write(tmp_path, GOOD)
    res = CliRunner().invoke(app, ["run", str(path), "--seed", "3", "--out", str(tmp_path / "o")])
    assert res.exit_code == 2
    assert "--seed: the sweep small has a seed axis of its own" in res.stderr
    assert not (tmp_path / "o").exists()


def test_check_reports_the_heat_map_errors_with_the_variants(tmp_path: Path) -> None:
    text = _field(GOOD, '"initial.oil_temp_c"', '"initial.oil_tmp"')
    text += '[[matrix.heatmap]]\nvalue = "1-2.peak_jerks"\nrows = "oil"\n'
    res = CliRunner().invoke(app, ["check", str(_write(tmp_path, text))])
    assert res.exit_code == 2
    errors = [ln for ln in res.stderr.splitlines() if ln.startswith("gbtest: error:")]
    fields = ['matrix.parameters."initial.oil_tmp"', "matrix.heatmap[0].value",
              "matrix.heatmap[0].rows"]  # fmt: skip
    assert len(errors) == 3 and all(any(f in e for e in errors) for f in fields), errors
