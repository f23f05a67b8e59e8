"""The controller in another process, over python-can's serial interface on a socat
pseudo-terminal pair (this machine has no vcan): `gbtest egs` on one end, `gbtest run
--controller hardware` on the other, in real time."""

from __future__ import annotations

import json
import re
import select
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import can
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


def _serving(egs: subprocess.Popen[bytes], timeout_s: float = 120.0) -> None:
    """Wait for the EGS's first line (it serves from then on)."""
    assert egs.stderr is not None
    ready, _, _ = select.select([egs.stderr], [], [], timeout_s)
    line = egs.stderr.readline().decode() if ready else ""
    assert line.startswith("virtual EGS on"), line


def _harness(port: Path, out: Path) -> subprocess.Popen[str]:
    """`gbtest run` of a 40 s closed-loop scenario against whatever answers on ``port``."""
    return subprocess.Popen(
        [*GBTEST, "run", "--controller", "hardware", "--bus", f"serial:{port}",
         str(ROOT / "scenarios" / "part_load_upshifts.toml"), "--out", str(out)],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip


def _ended_with_exit_3(run: subprocess.Popen[str], stdout: str, stderr: str, says: str) -> str:
    """The run ended with exit 3 and one error line that says ``says``, no traceback: that
    line."""
    assert run.returncode == 3, stdout + stderr
    assert "Traceback" not in stdout + stderr, stderr
    errors = [ln for ln in stderr.splitlines() if ln.startswith("gbtest: error:")]
    assert len(errors) == 1 and says in errors[0], stderr
    return errors[0]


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
    _serving(egs)
    out = tmp_path / "r"
    run = _harness(a, out)
    # a few seconds into the scenario, however long the two took to start on a busy machine
    deadline = time.monotonic() + 120.0
    while not (out / "summary.json").is_file() and time.monotonic() < deadline:
        time.sleep(0.1)
    time.sleep(4.0)
    egs.kill()
    egs.wait(5)
    stdout, stderr = run.communicate(timeout=30)
    _ended_with_exit_3(run, stdout, stderr, "the controller stopped answering")
    entry = json.loads((out / "summary.json").read_text())["scenarios"][0]
    assert entry["verdict"] == "error" and "trace" in entry
    assert (out / entry["trace"]).is_file()  # what was recorded before the EGS died stays
    frames = list(can.BLFReader(str(out / entry["can_log"]["blf"])))  # ... and its CAN log
    assert {m.channel for m in frames} == {0} and any(m.is_rx for m in frames)
    assert len(list(can.ASCReader(str(out / entry["can_log"]["asc"])))) == len(frames)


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


# `gbtest egs` whose serial port stops being read after STOP_S (below python-can, so its
# answers keep coming): the bytes the harness sends pile up in the pseudo-terminal
DEAF_EGS = """
import sys, time
from can.interfaces.serial import serial_can
STOP_S = float(sys.argv[1])
t0 = time.perf_counter()
recv = serial_can.SerialBus._recv_internal
def deaf(self, timeout):
    if time.perf_counter() - t0 < STOP_S:
        return recv(self, timeout)
    time.sleep(0.05)
    return None, False
serial_can.SerialBus._recv_internal = deaf
from gbtest.cli import app
app(sys.argv[2:])
"""


def test_a_node_that_stops_reading_ends_the_run_with_exit_3(pty_pair, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    """A node that answers but no longer drains its port fills the pseudo-terminal: the
    harness's sends must not block the loop (they hung it for good), and frames that cannot
    be sent for twice the watchdog timeout end the run (exit 3) within a second or so,
    keeping the partial trace and saying how many frames did not go out."""
    a, b = pty_pair
    egs = subprocess.Popen(
        [sys.executable, "-c", DEAF_EGS, "4.0", "egs", "--bus", f"serial:{b}", "--duration", "60"],
        cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
    )  # fmt: skip
    out = tmp_path / "r"
    run = _harness(a, out)
    try:
        time.sleep(4.0)
        deaf = time.perf_counter()
        try:
            stdout, stderr = run.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            run.kill()
            pytest.fail("the harness hung on a node that stopped reading")
        ended_after = time.perf_counter() - deaf
    finally:
        egs.kill()
        egs.wait(5)
    line = _ended_with_exit_3(run, stdout, stderr, "could not be sent")
    # from the first frame that could not go out (the buffers between, two pseudo-terminals
    # and socat's, take a few seconds to fill) to the watchdog's verdict
    found = re.search(r"could not be sent for (\d+) ms", line)
    assert found is not None and float(found.group(1)) < 1e3 * (2 * 0.10 + 1.0), line
    assert ended_after < 20.0, ended_after
    entry = json.loads((out / "summary.json").read_text())["scenarios"][0]
    assert entry["verdict"] == "error" and (out / entry["trace"]).is_file()


def test_bytes_the_reader_cannot_parse_are_an_infrastructure_error(
    pty_pair, tmp_path: Path
) -> None:  # type: ignore[no-untyped-def]
    """A serial frame with DLC 200 kills python-can's receive: said so, exit 3, no
    traceback, not mistaken for a silent controller."""
    a, b = pty_pair
    out = tmp_path / "r"
    run = _harness(a, out)
    # python-can's serial framing: 0xAA, timestamp (4), DLC, id (4), data, 0xBB; written
    # until the harness ends (it may open its port after the first ones)
    garbage = bytes([0xAA, 0, 0, 0, 0, 200, 0x10, 0x02, 0, 0]) + bytes(8) + b"\xbb"
    with open(b, "wb", buffering=0) as node:
        for _ in range(150):
            if run.poll() is not None:
                break
            node.write(garbage)
            time.sleep(0.2)
        stdout, stderr = run.communicate(timeout=30)
    line = _ended_with_exit_3(run, stdout, stderr, "the receive thread stopped")
    assert "DLC" in line, line
