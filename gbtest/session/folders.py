"""Run folders after the run: rebuilding report.html, opening the rerun recordings."""

from __future__ import annotations

from pathlib import Path

from gbtest.errors import InputError
from gbtest.paths import is_file, safe_name
from gbtest.report.html import build_html
from gbtest.session import viewer
from gbtest.session.viewer import Viewer


def rebuild_report(run_dir: Path) -> Path:
    """report.html of a run again, from its summary.json and stored traces."""
    if not is_file(run_dir / "summary.json"):
        raise InputError(str(run_dir), "", "no summary.json: not a gbtest run folder")
    return build_html(run_dir)


def recordings(run_dir: Path, scenario: str | None = None) -> list[Path]:
    """The run's rerun recordings (one scenario's, or all)."""
    files = sorted((run_dir / "rerun").glob("*.rrd"))
    if scenario is not None:
        files = [f for f in files if f.stem == safe_name(scenario)]
    if not files:
        what = f"for {scenario!r} " if scenario else ""
        raise InputError(str(run_dir), "", f"no rerun recording {what}(run with --rerun)")
    return files


def open_recordings(
    run_dir: Path, scenario: str | None = None, web: bool = False, web_port: int | None = None
) -> tuple[list[Path], Viewer]:
    """The rerun viewer on the run's recordings: a native window (which must open), or
    rerun's web viewer served here (``web``; the caller waits and stops it)."""
    files = recordings(run_dir, scenario)
    return files, viewer.start("web" if web else "viewer", files, web_port)
