"""Workers die with their parent: a `gbtest run -j 2` (or on a LocalCluster) killed with
SIGKILL leaves no worker process behind (they once lived on, blocked writing to a dead pipe)."""

from __future__ import annotations

import importlib.util
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from support import ROOT

pytestmark = pytest.mark.skipif(sys.platform != "linux", reason="reads /proc")
SLOW = ROOT / "scenarios" / "part_load_upshifts.toml"  # 40 s closed loop: a few s of work


def _children(pid: int) -> list[int]:
    """The live children of pid (zombies are dead)."""
    out = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid and fields[0] != "Z":
            out.append(int(entry.name))
    return out


def _alive(pid: int) -> bool:
    try:
        return (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.parametrize(
    "how",
    [
        ["-j", "2"],
        pytest.param(
            ["--cluster", "local", "--workers", "2"],
            marks=pytest.mark.skipif(
                importlib.util.find_spec("distributed") is None, reason="no Dask distributed"
            ),
        ),
    ],
    ids=["processes", "local-cluster"],
)
def test_killing_the_parent_leaves_no_worker(tmp_path: Path, how: list[str]) -> None:
    folder = tmp_path / "scenarios"
    folder.mkdir()
    for k in range(4):
        text = SLOW.read_text().replace('name = "part_load_upshifts"', f'name = "slow_{k}"', 1)
        (folder / f"slow_{k}.toml").write_text(text)
    out = tmp_path / "r"
    parent = subprocess.Popen(
        [sys.executable, "-m", "gbtest.cli", "run", str(folder), *how, "--out", str(out)],
        cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
    )  # fmt: skip
    try:
        workers: list[int] = []
        journal = out / "results.jsonl"
        deadline = time.monotonic() + 60.0
        # mid-run, as a bench's watchdog or an OOM killer would strike: a result is in
        while time.monotonic() < deadline and parent.poll() is None:
            time.sleep(0.2)
            workers = _children(parent.pid)
            if len(workers) >= 2 and journal.is_file() and journal.read_text().strip():
                break
        assert len(workers) >= 2, f"no workers started: {workers}"
        os.kill(parent.pid, signal.SIGKILL)
        parent.wait(10)
        time.sleep(5.0)
        left = [w for w in workers if _alive(w)]
        assert not left, f"orphaned workers: {left}"
    finally:
        for w in _children(parent.pid) + [w for w in workers if _alive(w)]:
            os.kill(w, signal.SIGKILL)
