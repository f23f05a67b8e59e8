"""The controller in another process, over python-can's serial interface on a socat
pseudo-terminal pair (this machine has no vcan): `gbtest egs` on one end, `gbtest run
--controller hardware` on the other, in real time."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
from support import ROOT

pytestmark = pytest.mark.skipif(shutil.which("socat") is None, reason="socat is not installed")
GBTEST = [sys.executable, "-m", "gbtest.cli"]


@pytest.fixture
def pty_pair(tmp_path: Path):  # type: ignore[no-untyped-def]
    a, b = tmp_path / "A", tmp_path / "B"
    proc = subprocess.Popen(
        ["socat", f"pty,raw,echo=0,link={a}", f"pty,raw,echo=0,link={b}"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    for _ in range(100):
        if a.exists() and b.exists():
            break
        time.sleep(0.02)
    yield a, b
    proc.terminate()
    proc.wait(5)


def _egs(end: Path, seconds: float) -> subprocess.Popen[bytes]:
    return subprocess.Popen(
        [*GBTEST, "egs", "--bus", f"serial:{end}", "--duration", str(seconds)],
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )


def _against_egs(
    pty_pair: tuple[Path, Path],
    scenario: Path,
    out: Path,
    egs_s: float,
    head_start_s: float = 0.0,
) -> dict[str, Any]:
    """Run the scenario against `gbtest egs` on the other end; its summary entry (exit 0)."""
    a, b = pty_pair
    egs = _egs(b, egs_s)
    try:
        time.sleep(head_start_s)
        res = subprocess.run(
            [*GBTEST, "run", "--controller", "hardware", "--bus", f"serial:{a}", str(scenario),
             "--out", str(out)],
            cwd=ROOT, capture_output=True, text=True, timeout=60,
        )  # fmt: skip
    finally:
        egs.kill()
        egs.wait(5)
    assert res.returncode == 0, res.stdout + res.stderr
    entry: dict[str, Any] = json.loads((out / "summary.json").read_text())["scenarios"][0]
    return entry


def test_paper_scenario_against_an_egs_in_another_process(pty_pair, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    scenario = ROOT / "scenarios" / "paper_n12_closed_loop.toml"
    entry = _against_egs(pty_pair, scenario, tmp_path / "r", egs_s=12.0)
    assert entry["gear_sequence"] == ["N", "1", "2"]


def test_killing_the_egs_ends_the_run_with_exit_3_and_keeps_the_report(
    pty_pair, tmp_path: Path
) -> None:  # type: ignore[no-untyped-def]
    a, b = pty_pair
    egs = _egs(b, 30.0)
    out = tmp_path / "r"
    run = subprocess.Popen(
        [*GBTEST, "run", "--controller", "hardware", "--bus", f"serial:{a}",
         str(ROOT / "scenarios" / "part_load_upshifts.toml"), "--out", str(out)],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    time.sleep(6.0)
    egs.kill()
    egs.wait(5)
    stdout, stderr = run.communicate(timeout=30)
    assert run.returncode == 3, stdout + stderr
    errors = [ln for ln in stderr.splitlines() if ln.startswith("gbtest: error:")]
    assert len(errors) == 1 and "the controller stopped answering" in errors[0]
    assert "Traceback" not in stdout + stderr
    entry = json.loads((out / "summary.json").read_text())["scenarios"][0]
    assert entry["verdict"] == "error" and "trace" in entry
    assert (out / entry["trace"]).is_file()  # what was recorded before the EGS died stays


def test_a_rolling_start_against_an_egs_in_another_process(pty_pair, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    """The harness shows the other node the rolling state first and settles the plant under
    its answer; that EGS takes 5th at power-on (it has run, without frames, before)."""
    scenario = tmp_path / "rolling.toml"
    scenario.write_text(
        '[scenario]\nname = "rolling"\nmodel = "causal"\ncontroller = "virtual"\n'
        'duration = 3.0\n\n[initial]\nspeed_kmh = 100.0\ngear = "5"\n\n'
        '[inputs]\nselector = "D"\npedal = 0.2\n\n[expect]\ngear_sequence = ["5"]\n'
        "no_tie_up = true\n"
    )
    # powered up before the harness starts sending
    entry = _against_egs(pty_pair, scenario, tmp_path / "r", egs_s=10.0, head_start_s=0.5)
    assert entry["gear_sequence"] == ["5"]
