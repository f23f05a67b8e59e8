"""Run folders after the run: rebuilding report.html, opening the rerun recordings."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

from gbtest.errors import InputError
from gbtest.paths import is_file, safe_name
from gbtest.report.html import build_html


def rebuild_report(run_dir: Path) -> Path:
    """report.html of a run again, from its summary.json and stored traces."""
    if not is_file(run_dir / "summary.json"):
        raise InputError(str(run_dir), "", "no summary.json: not a gbtest run folder")
    return build_html(run_dir)


def open_recordings(run_dir: Path, scenario: str | None = None) -> list[Path]:
    """Start the rerun viewer on the run's recordings (one scenario's, or all); which."""
    files = sorted((run_dir / "rerun").glob("*.rrd"))
    if scenario is not None:
        files = [f for f in files if f.stem == safe_name(scenario)]
    if not files:
        what = f"for {scenario!r} " if scenario else ""
        raise InputError(str(run_dir), "", f"no rerun recording {what}(run with --rerun)")
    viewer = shutil.which("rerun")
    if viewer is None:
        raise InputError(str(run_dir), "", "the rerun viewer is not installed (rerun-sdk)")
    subprocess.Popen([viewer, *map(str, files)])
    return files
