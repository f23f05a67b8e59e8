"""Run ids: a stable id of a run from its inputs (the scenario document, the seed, the plant
model and controller, the gbtest version, the reference parameters, the fault catalogue and
gbtest's source). Same inputs, same id."""

from __future__ import annotations

import hashlib
import json
import tomllib
from functools import cache
from pathlib import Path

import gbtest
from gbtest import __version__
from gbtest.memo import hash_files
from gbtest.paths import faults_dir, reference_dir


def run_id(doc_sha256: str, seed: int, model: str, controller: str) -> str:
    """The id of a run of the scenario document with this SHA-256."""
    key = f"{doc_sha256}|{seed}|{model}|{controller}|{__version__}|{inputs_hash()}"
    return hashlib.sha256(key.encode()).hexdigest()[:16]


def parameter_hash() -> str:
    """SHA-256 over every parameter file under reference/ (golden traces left out)."""
    return _parameter_hash(str(reference_dir()))


def inputs_hash() -> str:
    """SHA-256 over what a run depends on besides its scenario: the reference parameters,
    the fault catalogue (its defaults) and gbtest's own source (a changed model or
    controller is another run)."""
    return _inputs_hash(str(reference_dir()), str(faults_dir()), str(Path(gbtest.__file__).parent))


@cache
def _inputs_hash(reference: str, faults: str, package: str) -> str:
    h = hashlib.sha256(_parameter_hash(reference).encode())
    for folder, pattern in ((faults, "*.toml"), (package, "*.py")):
        root = Path(folder)
        hash_files(h, sorted(root.rglob(pattern)), root)
    return str(h.hexdigest())


@cache
def _parameter_hash(folder: str) -> str:
    root = Path(folder)
    files = [p for p in sorted(root.rglob("*"))
             if p.is_file() and "golden" not in p.relative_to(root).parts]  # fmt: skip
    return str(hash_files(hashlib.sha256(), files, root, _content).hexdigest())


def _content(path: Path) -> bytes:
    """What a parameter file says: a TOML file's values (its comments and layout are no
    parameters: a reworded source note must not make every golden trace stale), any other
    file's bytes."""
    if path.suffix != ".toml":
        return path.read_bytes()
    try:
        data = tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError):
        return path.read_bytes()  # a broken file is refused where it is read
    return json.dumps(data, sort_keys=True, default=str).encode()
