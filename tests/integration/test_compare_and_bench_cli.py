"""`gbtest compare` and `gbtest bench plant` output; a bad circuit through the CLI keeps the other
scenarios."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest
from support import REFERENCE, ROOT
from typer.testing import CliRunner

from gbtest.cli import app

GOOD = (REFERENCE / "hydraulics" / "zf5hp24.toml").read_text()


def _edit(old: str, new: str) -> str:
    assert old in GOOD, old
    return GOOD.replace(old, new, 1)


def test_bad_circuit_through_the_cli_keeps_other_scenarios(tmp_path: Path) -> None:
    ref = tmp_path / "reference"
    shutil.copytree(REFERENCE, ref)
    (ref / "hydraulics" / "zf5hp24.toml").write_text(
        _edit('supply = "pilot"\nout = "eds1"', 'supply = "pilot2"\nout = "eds1"')
    )
    shutil.copy(ROOT / "scenarios" / "paper_n12.toml", tmp_path / "a.toml")
    shutil.copy(ROOT / "scenarios" / "stall_test.toml", tmp_path / "b.toml")
    args = ["run", str(tmp_path / "a.toml"), str(tmp_path / "b.toml"), "--out", str(tmp_path / "r")]
    res = CliRunner().invoke(app, args, env={"GBTEST_REFERENCE": str(ref)})
    assert res.exit_code == 2
    assert "node 'pilot2' has no volume" in res.stderr and "Traceback" not in res.output
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert {s["name"]: s["verdict"] for s in summary["scenarios"]}["stall_test"] == "pass"


def test_compare_locates_the_load_effect_in_the_reference_only(tmp_path: Path) -> None:
    res = CliRunner().invoke(
        app, ["compare", "acausal", "causal", "--json", "--out", str(tmp_path)]
    )
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    pa = data["signals"]["p/A"]
    assert set(pa) >= {"rms", "max", "t_max", "window", "tube_ok"}
    # the paper's dip: p_A sags while E fills, and that window holds the largest deviation
    dips = [s for s in data["load_effect"]["acausal"] if s["signal"] == "p/A"]
    (dip,) = [s for s in dips if s["filling"] == "E"]
    assert dip["window"][0] <= pa["t_max"] <= dip["window"][1]
    assert dip["depth"] > 5e4 and dip["window"][0] <= dip["t_min"] <= dip["window"][1]
    # A's garage fill pulls the line down at idle; both labelled with who fills
    line = {s["filling"]: s["depth"] for s in data["load_effect"]["acausal"]
            if s["signal"] == "p/line"}  # fmt: skip
    assert line["A"] > 1.5e5 and line["E"] > 5e4
    assert data["load_effect"]["causal"] == []  # its line holds whatever flows
    assert {p.name for p in tmp_path.iterdir()} >= {"acausal.npz", "causal.npz", "pA_pE.svg"}
    svg = (tmp_path / "pA_pE.svg").read_text()
    assert svg.count("<polyline") >= 4 and "p_A acausal" in svg and "E fills" in svg


def test_compare_refuses_an_unknown_model() -> None:
    res = CliRunner().invoke(app, ["compare", "acausal", "quantum"])
    assert res.exit_code == 2 and "'quantum' is no plant model" in res.stderr


def test_bench_plant_json_keys() -> None:
    res = CliRunner().invoke(app, ["bench", "plant", "--json", "--repeats", "1"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    for key in ("causal_rtf", "acausal_rtf", "acausal_steps", "acausal_rhs_evals",
                "acausal_jac_evals", "acausal_lsoda_rtf", "acausal_radau_rtf",
                "acausal_radau_steps", "acausal_python_rtf", "acausal_first_run_s"):  # fmt: skip
        assert key in data and np.isfinite(data[key]) and data[key] > 0


def test_bench_loop_profiles_each_part_of_a_cycle() -> None:
    res = CliRunner().invoke(app, ["bench", "loop", "--json", "--repeats", "1", "--profile"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    assert data["closed_loop_rtf"] > 0 and data["frames_per_s"] > 0
    parts = ("plant", "io_send", "io_receive", "egs_receive", "controller", "egs_send", "bus")
    for part in parts:  # each part's timer was reached: every one took time
        assert data[f"profile_{part}_us"] > 0.0, part
    own = sum(data[f"profile_{part}_us"] for part in (*parts, "loop"))
    assert own == pytest.approx(data["profile_total_us"])
    cpus = os.sched_getaffinity(0)
    # on one CPU, the last this process may use (none to choose from on one CPU)
    assert data["cpu"] == (max(cpus) if len(cpus) > 1 else None)
    assert os.sched_getaffinity(0) == cpus  # and let go after


def test_a_bench_refuses_a_cpu_it_may_not_use() -> None:
    res = CliRunner().invoke(app, ["bench", "plant", "--cpu", "4096"])
    assert res.exit_code == 2
    assert "--cpu: expected one of the CPUs this process may use" in res.stderr
    assert "got 4096" in res.stderr and "Traceback" not in res.output
    res = CliRunner().invoke(app, ["bench", "loop", "--cpu", "-5"])
    assert res.exit_code == 2, res.output
    assert "--cpu: expected a CPU number or -1 (none), got -5" in res.stderr
