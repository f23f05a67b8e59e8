"""Run ids and the parameter hash: what they depend on, and what they do not."""

from __future__ import annotations

import shutil
from pathlib import Path

from support import REFERENCE

from gbtest.scenario.ids import _parameter_hash


def _copy(tmp_path: Path, name: str) -> Path:
    dest = tmp_path / name
    shutil.copytree(REFERENCE, dest, ignore=shutil.ignore_patterns("golden"))
    return dest


def test_parameter_hash_ignores_comments_but_not_values(tmp_path: Path) -> None:
    base = _copy(tmp_path, "base")
    reworded = _copy(tmp_path, "reworded")
    changed = _copy(tmp_path, "changed")
    circuit = "hydraulics/zf5hp24.toml"
    text = (base / circuit).read_text()
    (reworded / circuit).write_text("# a reworded source note\n" + text.replace("\n\n", "\n", 3))
    assert "p0 = 4.0e5" in text
    (changed / circuit).write_text(text.replace("p0 = 4.0e5", "p0 = 4.1e5", 1))
    assert _parameter_hash(str(reworded)) == _parameter_hash(str(base))
    assert _parameter_hash(str(changed)) != _parameter_hash(str(base))


def test_parameter_hash_covers_the_dbc_bytes(tmp_path: Path) -> None:
    base = _copy(tmp_path, "base")
    edited = _copy(tmp_path, "edited")
    (edited / "gearbox.dbc").write_text((base / "gearbox.dbc").read_text() + "\n")
    assert _parameter_hash(str(edited)) != _parameter_hash(str(base))
