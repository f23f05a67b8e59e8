"""Running sweeps: the same results on every executor, resuming a killed sweep, and the
heat map of E's fast-fill calibration sweep."""

from __future__ import annotations

import itertools
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
from support import ROOT
from typer.testing import CliRunner

from gbtest.cli import app
from gbtest.report.heatmap import heatmap_data

pytest.importorskip("distributed")

MANOEUVRES = ROOT / "sweeps" / "manoeuvres"
# seeded faults (frame jitter, sensor noise): the random draws must not depend on where a
# variant runs
MATRIX = f"""
[matrix]
name = "executors"
scenarios = ["{MANOEUVRES / "garage_n_d.toml"}", "{MANOEUVRES / "launch_1_2.toml"}"]

[matrix.parameters]
"initial.oil_temp_c" = [-10.0, 80.0]

[[matrix.fault]]
fault = "none"

[[matrix.fault]]
fault = "can.delay"
target = "GBX_SENSORS"
delay_ms = 10.0
jitter_ms = 20.0
start = 1.0

[[matrix.fault]]
fault = "sensor.noise"
target = "TurbineSpeed"
sigma = 40.0
start = 1.0
"""


def _results(out: Path) -> list[tuple[Any, ...]]:
    entries = json.loads((out / "summary.json").read_text())["scenarios"]
    return [
        (
            e["name"],
            e["id"],
            e["verdict"],
            e["gear_sequence"],
            e["emergency"],
            e["shifts"],
            e["events"],
            e["trace_sha256"],
        )
        for e in entries
    ]


def _nominal(name: str) -> str:
    fault = name.split("fault=")[1].split(",")[0]
    return name.replace(f"fault={fault}", "fault=none")


def _workers(out: Path) -> set[str]:
    return {e["run"]["worker"] for e in json.loads((out / "summary.json").read_text())["scenarios"]}


def test_in_process_processes_and_clusters_give_identical_results(tmp_path: Path) -> None:
    from distributed import LocalCluster

    sweep = tmp_path / "m.toml"
    sweep.write_text(MATRIX)
    runs = {
        "serial": [],
        "processes": ["-j", "2"],
        "local-cluster": ["--cluster", "local", "--workers", "2"],
    }
    with LocalCluster(
        n_workers=1, threads_per_worker=1, host="127.0.0.1", dashboard_address=":0"
    ) as remote:
        # a scheduler given by address: its workers ship the traces back
        runs["tcp-cluster"] = ["--cluster", remote.scheduler_address]
        for label, how in runs.items():
            res = CliRunner().invoke(app, ["run", str(sweep), *how, "--out", str(tmp_path / label)])
            assert res.exit_code in (0, 1), res.output
    reference = _results(tmp_path / "serial")
    assert len(reference) == 12
    # each seeded fault changes the launch (the garage shift reads no sensor frame): the
    # comparison below is not between equal traces
    for name, digest in ((r[0], r[-1]) for r in reference if "fault=none" not in r[0]):
        nominal = next(r[-1] for r in reference if r[0] == _nominal(name))
        assert digest != nominal or name.startswith("garage"), name
    for label in runs:
        assert _results(tmp_path / label) == reference, label
    assert len(_workers(tmp_path / "serial")) == 1
    assert len(_workers(tmp_path / "processes")) == 2  # really two workers...
    assert len(_workers(tmp_path / "local-cluster")) == 2
    shipped = tmp_path / "tcp-cluster"  # ...and the shipped files landed in the run folder
    for e in json.loads((shipped / "summary.json").read_text())["scenarios"]:
        assert (shipped / e["trace"]).is_file()
        assert all((shipped / log).is_file() for log in e["can_log"].values())


def test_a_killed_sweep_resumes_with_only_the_missing_variants(tmp_path: Path) -> None:
    sweep = tmp_path / "m.toml"
    sweep.write_text(MATRIX)
    out = tmp_path / "r"
    proc = subprocess.Popen(
        [sys.executable, "-m", "gbtest.cli", "run", str(sweep), "--out", str(out)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        cwd=ROOT,
    )
    journal = out / "results.jsonl"
    deadline = time.monotonic() + 120.0
    while time.monotonic() < deadline and proc.poll() is None:
        if journal.is_file() and len(journal.read_text().splitlines()) >= 4:
            break
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)  # no chance to tidy up: only the journal has the rest
    proc.wait()
    finished = {json.loads(ln)["entry"]["id"] for ln in journal.read_text().splitlines()}
    assert 4 <= len(finished) < 12
    res = CliRunner().invoke(app, ["run", str(sweep), "--out", str(out), "--resume"])
    assert res.exit_code in (0, 1), res.output
    missing = 12 - len(finished)
    assert f"resuming: {len(finished)} kept, {missing} to run" in res.stderr
    ran = [ln for ln in res.stderr.splitlines() if ln.startswith("[")]
    assert len(ran) == missing and all(f"/{missing}]" in ln for ln in ran)
    assert not any(rid in ln for ln in ran for rid in finished)  # none of the finished again
    entries = json.loads((out / "summary.json").read_text())["scenarios"]
    assert len(entries) == 12 and len({e["id"] for e in entries}) == 12
    assert [e["name"] for e in entries] == [r[0] for r in _results(out)]


def test_the_fast_fill_sweep_shows_es_peak_growing_with_the_pressure(tmp_path: Path) -> None:
    out = tmp_path / "r"
    sweep = ROOT / "sweeps" / "fill_pressure_E.toml"
    res = CliRunner().invoke(
        app, ["run", str(sweep), "-k", "fast_s=0.12,", "-j", "2", "--out", str(out)]
    )
    assert res.exit_code in (0, 1), res.output
    doc = json.loads((out / "summary.json").read_text())
    layout = doc["sweeps"]["fill_pressure_E"]
    peak = next(h for h in layout["heatmaps"] if h["value"] == "1-2.oncoming_peak_bar.E")
    data = heatmap_data(doc["scenarios"], "fill_pressure_E", layout, peak)
    assert data.rows == [0.10, 0.12, 0.14] and data.col_axes == ["calibration.fill.E.fast_bar"]
    assert [c[0] for c in data.cols] == [6.0 + 0.5 * k for k in range(13)]
    row = data.cells[data.rows.index(0.12)]
    assert all(isinstance(v, float) for v in row)
    assert all(b > a for a, b in itertools.pairwise(row)), row  # strictly growing
    assert row[-1] - row[0] > 5.0  # bar: from the nominal peak to the Fig. 15 overshoot
    assert all(v is ... for r in (0.10, 0.14) for v in data.cells[data.rows.index(r)])  # not run
    # the limit of 8 bar divides the sweep: low pressures pass, high ones fail
    verdicts = [e["verdict"] for e in doc["scenarios"]]
    assert verdicts[0] == "pass" and verdicts[-1] == "fail"
    page = (out / "report.html").read_text()
    assert page.count('<svg class="heatmap"') == 3
    assert "fill_pressure_E: 1-2.oncoming_peak_bar.E, bar by calibration.fill.E.fast_s" in page
    # the scenario's 8 bar limit on p/E as a contour around the cells beyond it
    assert "limit p/E: max 8 bar in [4.2, 4.75] s — the cells beyond it outlined" in page
    assert page.count('class="contour"') >= 1
    assert f">{row[-1]:.3g}</text>" in page
