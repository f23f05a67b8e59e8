"""``gbtest init DIR``: a starter project to edit, copied from the data gbtest ships (the
wheel's copy, or the checkout's): the example scenarios and sweeps, the fault catalogue and the
reference data (parameter sets, topologies, circuits, the DBC, scoring limits, golden traces),
with a README.md that says what to run. From DIR, ``./reference`` and ``./faults`` are the ones
gbtest reads (``gbtest/paths.py``), so an edited parameter is the one a run uses."""

from __future__ import annotations

import shutil
from pathlib import Path

from gbtest.errors import InputError
from gbtest.paths import DATA_FOLDERS, shipped

# what is no project data: caches, editor and run leftovers, hidden files
IGNORED = shutil.ignore_patterns("__pycache__", ".*", "*.tmp", "*.pyc", "*~")

README = """\
# gbtest project

A starter project made by `gbtest init`: edit anything here. Run gbtest from this folder,
so that it reads this folder's `reference/` and `faults/`.

| folder | what it holds |
|---|---|
| `scenarios/` | scenario files: one manoeuvre, its inputs and what is expected |
| `sweeps/` | sweep files: a scenario run over axes of parameters, faults or seeds |
| `faults/` | the fault catalogue that scenarios' `[[fault]]` entries name |
| `reference/` | parameters, topologies, circuits, the DBC, scoring limits, golden traces |

```bash
gbtest list                                      # the scenarios and the fault catalogue
gbtest check scenarios/                          # validate them without running
gbtest run scenarios/stall_test.toml             # one scenario (a few seconds)
gbtest run scenarios/ -j 2                       # the whole suite; reports in reports/<run-id>/
gbtest run sweeps/fill_pressure_E.toml           # a sweep
gbtest run scenarios/ --against reference/golden # regression against the golden traces
gbtest reference build                           # new golden traces after a parameter change
```

Each command's `--help` says more and ends with an example.
"""


def init_project(folder: Path, force: bool = False) -> list[Path]:
    """Copy the starter project into ``folder`` (made if missing); the top-level entries
    written. A folder with anything in it is refused unless ``force``: then the starter's
    files replace those of the same names and the rest is left as it was."""
    if folder.exists() and not folder.is_dir():
        raise InputError(folder, "", "not a folder")
    if folder.is_dir() and any(folder.iterdir()) and not force:
        raise InputError(folder, "", "folder is not empty (--force writes into it)")
    sources = {name: shipped(name) for name in DATA_FOLDERS}
    missing = [name for name, src in sources.items() if not src.is_dir()]
    if missing:
        raise InputError(folder, "", f"gbtest's installation lacks its {', '.join(missing)}")
    written = []
    try:
        folder.mkdir(parents=True, exist_ok=True)
        for name, src in sources.items():
            shutil.copytree(src, folder / name, ignore=IGNORED, dirs_exist_ok=True)
            written.append(folder / name)
        (folder / "README.md").write_text(README)
        written.append(folder / "README.md")
    except OSError as exc:
        raise InputError(folder, "", f"cannot write the project: {exc.strerror or exc}") from None
    return written
