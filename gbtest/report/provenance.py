"""What a run's reports say about the run itself: when and where it ran, the command line,
and the versions of gbtest (and its git commit, from a checkout) and of the libraries whose
numbers it depends on; in summary.json's ``run`` and report.html's header."""

from __future__ import annotations

import datetime
import platform
import socket
import subprocess
import sys
from importlib import metadata
from pathlib import Path

from gbtest import __version__
from gbtest.schema import Json

LIBRARIES = ("numpy", "scipy", "numba", "python-can", "cantools", "asammdf", "typer")
CHECKOUT = Path(__file__).resolve().parents[2]  # where gbtest runs from, in a checkout


def git_commit(where: Path = CHECKOUT) -> str | None:
    """The checkout's commit (``+dirty`` with local changes), or None outside one."""
    try:
        head = subprocess.run(["git", "-C", str(where), "rev-parse", "--short=12", "HEAD"],
                              capture_output=True, text=True, timeout=5)  # fmt: skip
        if head.returncode != 0:
            return None
        dirty = subprocess.run(["git", "-C", str(where), "status", "--porcelain", "-uno"],
                               capture_output=True, text=True, timeout=5)  # fmt: skip
    except (OSError, subprocess.TimeoutExpired):
        return None
    return head.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")


def _version(dist: str) -> str | None:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return None


def run_metadata() -> Json:
    return {
        "started": datetime.datetime.now().astimezone().isoformat(timespec="seconds"),
        "command": " ".join(["gbtest", *sys.argv[1:]]),
        "gbtest": __version__,
        "git_commit": git_commit(),
        "host": socket.gethostname(),
        "python": platform.python_version(),
        "platform": platform.platform(terse=True),
        "libraries": {lib: _version(lib) for lib in LIBRARIES},
    }
