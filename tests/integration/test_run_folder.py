"""The run folder at the edges: a folder gbtest cannot write into is refused before anything
runs (exit 2, one line); a second run into a folder another run holds is refused naming it;
a disk that fills during the run ends it (exit 3) keeping the reports of what finished."""

from __future__ import annotations

import errno
import json
import os
import shutil
import sys
from pathlib import Path

import pytest
from support import ROOT
from typer.testing import CliRunner

from gbtest.cli import app
from gbtest.paths import temporary_beside
from gbtest.session import variant
from gbtest.session.run_folder import FolderLock

FAST = ROOT / "scenarios" / "paper_n12.toml"  # 5 s on the causal plant, open loop


def _run(out: Path, *extra: str) -> tuple[int, str]:
    res = CliRunner().invoke(app, ["run", *extra, "--out", str(out)])
    return res.exit_code, res.stderr


def _one_line(stderr: str) -> str:
    lines = stderr.splitlines()
    assert len(lines) == 1 and "Traceback" not in stderr, stderr
    return lines[0]


def test_an_out_that_is_a_file_is_refused_before_anything_runs(tmp_path: Path) -> None:
    out = tmp_path / "r"
    out.write_text("not a folder")
    code, err = _run(out, str(FAST))
    assert code == 2 and "is a file, expected a folder" in _one_line(err)
    assert out.read_text() == "not a folder"


def test_a_traces_entry_that_is_a_file_is_refused(tmp_path: Path) -> None:
    out = tmp_path / "r"
    out.mkdir()
    (out / "traces").write_text("")
    code, err = _run(out, str(FAST))
    assert code == 2 and "traces is a file" in _one_line(err)
    assert sorted(p.name for p in out.iterdir()) == ["traces"]  # nothing written


@pytest.mark.skipif(sys.platform != "linux", reason="uses /proc, which no one may write into")
def test_a_folder_that_cannot_be_written_is_refused(tmp_path: Path) -> None:
    # root writes into a folder whatever its mode; /proc refuses everyone
    code, err = _run(Path("/proc/gbtest-run"), str(FAST))
    assert code == 2 and "cannot write into /proc" in _one_line(err)


def test_a_second_run_into_a_held_folder_is_refused_naming_the_holder(tmp_path: Path) -> None:
    out = tmp_path / "r"
    out.mkdir()
    held = FolderLock(out).acquire()  # as another run holds it while it writes
    try:
        code, err = _run(out, str(FAST))
        line = _one_line(err)
    finally:
        held.release()
    assert code == 2 and "another gbtest run (pid" in line and "is writing into it" in line
    assert not (out / "summary.json").exists()
    code, _ = _run(out, str(FAST))  # released, as when the holder ends or dies
    assert code == 0


def test_temporary_files_are_the_writers_own(tmp_path: Path) -> None:
    name = temporary_beside(tmp_path / "summary.json").name
    assert name.startswith(".summary.json.") and str(os.getpid()) in name


def test_a_disk_that_fills_during_the_run_ends_it_keeping_what_finished(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    folder = tmp_path / "scenarios"
    folder.mkdir()
    for name in ("a_first", "b_second", "c_third"):
        text = FAST.read_text().replace('name = "paper_n12"', f'name = "{name}"', 1)
        (folder / f"{name}.toml").write_text(text)
    real = variant.save_trace

    def fills_up(path: Path, trace: dict) -> Path:  # type: ignore[type-arg]
        if "b_second" in path.name:
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        return real(path, trace)

    monkeypatch.setattr(variant, "save_trace", fills_up)
    out = tmp_path / "r"
    code, err = _run(out, str(folder))
    assert code == 3, err
    line = next(ln for ln in err.splitlines() if ln.startswith("gbtest: error:"))
    assert "No space left on device" in line and "Traceback" not in err
    entries = {e["name"]: e for e in json.loads((out / "summary.json").read_text())["scenarios"]}
    assert entries["a_first"]["verdict"] == "pass"
    assert (out / entries["a_first"]["trace"]).is_file()  # what finished stays
    assert entries["b_second"]["verdict"] == "error"
    assert "c_third" not in entries  # nothing runs after the disk is full
    shutil.rmtree(out)
