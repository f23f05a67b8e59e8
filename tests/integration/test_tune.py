"""``gbtest tune`` from the paper's Fig. 15 poor parameter (E's fast fill held 120 ms) over
three oil temperatures: it must find a fast-fill time that brings every condition's peak jerk
and E's pressure peak under their limits without breaking the inertia phase's."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from support import ROOT

from gbtest.scoring.shift_limits import shift_limits

SWEEP = ROOT / "sweeps" / "tune_fig15_e_fill.toml"
FAST_S = "calibration.fill.E.fast_s"
P_E_LIMIT_BAR = 8.0  # the [[expect.limit]] of sweeps/calibration/fig15_upshift_1_2.toml


@pytest.fixture(scope="module")
def tuned(
    tmp_path_factory: pytest.TempPathFactory,
) -> tuple[subprocess.CompletedProcess[str], dict]:
    out = tmp_path_factory.mktemp("tune")
    done = subprocess.run(
        [sys.executable, "-m", "gbtest", "tune", str(SWEEP), "--param", FAST_S, "--shift", "1-2",
         "--bounds", f"{FAST_S}=0.02:0.14", "--grid", "4", "--out", str(out),
         # on a LocalCluster: its runs go where gbtest identify's go with -j (Batches)
         "--cluster", "local", "--workers", "2"],
        capture_output=True, text=True, cwd=out, timeout=900,
    )  # fmt: skip
    return done, json.loads((out / "tune.json").read_text())


def test_the_poor_parameter_fails_and_the_optimum_passes_at_every_temperature(
    tuned: tuple[subprocess.CompletedProcess[str], dict],
) -> None:
    done, res = tuned
    assert done.returncode == 0, done.stdout + done.stderr
    assert res["start"]["x"][FAST_S] == pytest.approx(0.12)
    assert not res["start"]["feasible"]
    best = res["best"]
    assert best["feasible"] and best["x"][FAST_S] < 0.08
    up_part = {lim.kpi: lim for lim in shift_limits()["up_part"]}
    conditions = best["conditions"]
    assert len(conditions) == 3  # 20, 50 and 80 °C
    for c in conditions:
        assert c["objective"] < up_part["peak_jerk"].hi, c
        assert up_part["slip_s"].lo <= c["slip_s"] <= up_part["slip_s"].hi, c
        assert c["oncoming_peak_bar"] is not None and not c["violations"], c
    # each condition gained: the start's jerk was several times the limit
    for a, b in zip(res["start"]["conditions"], conditions, strict=True):
        assert b["objective"] < 0.5 * a["objective"], (a, b)


def test_the_trade_off_curve_and_the_optimum_file(
    tuned: tuple[subprocess.CompletedProcess[str], dict],
) -> None:
    done, res = tuned
    xs = [c["x"][FAST_S] for c in res["trade_off"]]
    assert xs == sorted(xs) and len(xs) == 4
    assert any(c["feasible"] for c in res["trade_off"])
    assert any(not c["feasible"] for c in res["trade_off"])
    assert "trade-off (scan)" in done.stdout and "optimum: calibration.fill.E.fast_s" in done.stdout


def test_a_bad_request_is_one_line(tmp_path: Path) -> None:
    for args, says in (
        (["--param", FAST_S, "--objective", "jerkiness"], "expected a shift KPI"),
        (["--param", FAST_S, "--bounds", f"{FAST_S}=a:b"], "expected PATH=LO:HI"),
        (["--param", "calibration.fill.E.nothing"], "expected a numeric field"),
    ):
        done = subprocess.run(
            [sys.executable, "-m", "gbtest", "tune", str(SWEEP), *args],
            capture_output=True, text=True, cwd=tmp_path, timeout=300,
        )  # fmt: skip
        assert done.returncode == 2 and says in done.stderr, (args, done.stderr)
        assert len(done.stderr.strip().splitlines()) == 1
