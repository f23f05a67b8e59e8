"""The trace: every signal of a run by name (``p/A``, ``w/IN``, ...), sampled at the instants
``t``, and its file formats, one file per scenario: NPZ (numpy's, what gbtest reads back
fastest) and MF4 (ASAM MDF 4, for the measurement tools: ``gbtest.trace_mf4``)."""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np

from gbtest.paths import safe_name, temporary_beside
from gbtest.trace_mf4 import load_mf4

Trace = dict[str, np.ndarray]


def trace_path(out: Path, name: str) -> Path:
    return out / "traces" / f"{safe_name(name)}.npz"


def save_trace(path: Path, trace: Trace, level: int = 1) -> Path:
    """A trace as NPZ (numpy's format, read by ``np.load``); signal names keep their slashes
    as double underscores. Deflate at level 1: a third of the raw size at a tenth of the time
    of numpy's default level."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = temporary_beside(path)
    with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=level) as z:
        for key, v in trace.items():
            with z.open(key.replace("/", "__") + ".npy", "w", force_zip64=True) as f:
                np.lib.format.write_array(f, np.asanyarray(v), allow_pickle=False)
    tmp.replace(path)
    return path


# a trace's formats by the name --trace-format takes
TRACE_FORMATS: dict[str, tuple[str, ...]] = {"npz": ("npz",), "mf4": ("mf4",),
                                             "both": ("npz", "mf4")}  # fmt: skip


def load_trace(path: Path) -> Trace:
    """A trace from its NPZ or MF4 file (by the suffix)."""
    if path.suffix.lower() == ".mf4":
        return load_mf4(path)
    with np.load(path) as z:
        return {k.replace("__", "/"): z[k] for k in z.files}
