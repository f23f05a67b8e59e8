"""The wheel carries the checkout's data folders (reference/, faults/, scenarios/, sweeps/) as
package data in ``gbtest/_data/<folder>/``: one copy, at the top of the checkout, mapped into
the package when it is built (``gbtest/paths.py`` looks there last). Everything else about the
package is in pyproject.toml."""

from pathlib import Path

from setuptools import find_namespace_packages, setup

DATA = ("reference", "faults", "scenarios", "sweeps")
FILES = ["*.toml", "*.dbc", "*.npz", "*.json"]  # the data, no editor or run leftovers


def data_packages() -> dict[str, str]:
    """Each data folder and folder below it as a package of ``gbtest._data``."""
    out = {}
    for top in DATA:
        folders = [Path(top), *sorted(p for p in Path(top).rglob("*") if p.is_dir())]
        for d in folders:
            if not any(part.startswith((".", "__")) for part in d.parts):
                out["gbtest._data." + ".".join(d.parts)] = d.as_posix()
    return out


DATA_PACKAGES = data_packages()

setup(
    # namespace packages too (gbtest/egs has no __init__.py), as pyproject's find did
    packages=find_namespace_packages(include=["gbtest", "gbtest.*"], exclude=["*__pycache__"])
    + list(DATA_PACKAGES),
    package_dir=DATA_PACKAGES,
    package_data=dict.fromkeys(DATA_PACKAGES, FILES),
)
