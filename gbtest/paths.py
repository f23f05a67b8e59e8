"""Where the project's data folders are: ``reference/``, ``faults/``, ``scenarios/``,
``reports/``.

The reference data (parameter sets, topologies, circuits, the DBC) is looked up, in order, in
``$GBTEST_REFERENCE``, in ``./reference`` (a checkout, or a project ``gbtest init`` made), beside
the package (a checkout's editable install) and last in the copy an installed wheel carries
(``gbtest/_data/reference``, put there by setup.py from the checkout's one copy). The fault
catalogue likewise: ``$GBTEST_FAULTS``, or ``./faults``, the checkout's, the wheel's.
"""

from __future__ import annotations

import hashlib
import os
import re
from importlib import resources
from pathlib import Path

from gbtest.errors import InputError

_PACKAGE_ROOT = Path(__file__).resolve().parent.parent  # the checkout, where there is one
DATA_FOLDERS = ("reference", "faults", "scenarios", "sweeps")  # what a wheel carries


def packaged(folder: str) -> Path:
    """The copy of a data folder (one of ``DATA_FOLDERS``) that an installed wheel carries;
    a path that is no folder where gbtest was not installed from a wheel."""
    return Path(str(resources.files("gbtest").joinpath("_data", folder)))


def shipped(folder: str) -> Path:
    """The data folder as gbtest ships it, whatever the working directory holds: the wheel's
    copy, else the checkout's (an editable install)."""
    wheel = packaged(folder)
    return wheel if wheel.is_dir() else _PACKAGE_ROOT / folder


def _data_folders(folder: str) -> list[Path]:
    """Where a data folder is looked for when no variable names it: the working directory,
    the checkout, the wheel's copy."""
    return [Path.cwd() / folder, _PACKAGE_ROOT / folder, packaged(folder)]


def reference_dir() -> Path:
    env = os.environ.get("GBTEST_REFERENCE")
    candidates = [Path(env)] if env else []
    for c in candidates + _data_folders("reference"):
        if (c / "gearbox").is_dir():
            return c
    raise InputError(
        "reference/",
        "",
        "reference data not found; set GBTEST_REFERENCE, or run where `gbtest init DIR` made one",
    )


def faults_dir() -> Path:
    """``$GBTEST_FAULTS``, else ``./faults``, the checkout's or the wheel's."""
    env = os.environ.get("GBTEST_FAULTS")
    for c in [Path(env)] if env else _data_folders("faults"):
        if c.is_dir():
            return c
    raise InputError("faults/", "", "fault catalogue not found; set GBTEST_FAULTS")


def reference_file(*parts: str) -> Path:
    return reference_dir().joinpath(*parts)


def is_file(path: str | Path) -> bool:
    """Whether a path the user gave names a file: a name no file system can hold (longer than
    its limit) names none, instead of raising as ``Path.is_file`` does."""
    try:
        return Path(path).is_file()
    except OSError:
        return False


def is_dir(path: str | Path) -> bool:
    """As ``is_file``, for a folder."""
    try:
        return Path(path).is_dir()
    except OSError:
        return False


def beside_or_reference(file: str | Path, rel: str) -> Path:
    """A data file that another one names: beside that file if it is there (a gearbox
    description kept together in its own folder), else in ``reference/``."""
    here = Path(file).parent / rel
    return here if is_file(here) else reference_dir() / rel


def default_gearbox() -> Path:
    return shown(reference_file("gearbox", "zf5hp24.toml"))


def shown(path: Path) -> Path:
    """The path relative to the working directory where it lies below it (for messages)."""
    try:
        return path.resolve().relative_to(Path.cwd().resolve())
    except ValueError:
        return path


MAX_NAME = 120  # characters of a file name made from a scenario's name (file systems: 255 bytes)


def safe_name(name: str) -> str:
    """A name as a file name: anything but letters, digits, _ . - becomes _; a long one is
    cut and told apart by a hash of the whole (a sweep variant's name grows with its axes)."""
    safe = re.sub(r"[^A-Za-z0-9_.-]+", "_", name)
    if len(safe) <= MAX_NAME:
        return safe
    digest = hashlib.sha256(name.encode()).hexdigest()[:12]
    return f"{safe[: MAX_NAME - 13]}-{digest}"


def temporary_beside(path: Path) -> Path:
    """A name beside ``path`` for writing it whole before it replaces the old one; the pid
    in it keeps two writers (two runs, two workers) off each other's half-written files."""
    return path.with_name(f".{path.name}.{os.getpid()}.tmp")


def write_atomic(path: Path, text: str) -> None:
    """``path`` written whole or not at all: a reader (or a kill) never sees half of it."""
    tmp = temporary_beside(path)
    tmp.write_text(text)
    tmp.replace(path)
