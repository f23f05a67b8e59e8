"""A trace as an ASAM MDF 4 measurement file (MF4), the format INCA, CANape and asammdf open:
one channel group on the trace's time base, each channel named as the signal (``p/A``,
``w/turbine``), with its SI unit and a comment; the run's metadata in the file header.

Written and read with asammdf (which python-can imports anyway, for its own MF4 logs).
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Mapping
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
from asammdf import MDF, Signal

from gbtest.paths import temporary_beside
from gbtest.units import signal_unit

Trace = dict[str, np.ndarray]

# what a signal family is, for its channel comment
KINDS = {"p/": "pressure", "w/": "speed", "x/": "piston travel", "tau/": "torque carried",
         "T/": "torque", "a/": "acceleration", "v/": "speed", "mode/": "friction mode "
         "(-1 backward, 0 stuck, 1 forward, 2 free)", "gear/": "gear", "in/": "input",
         "egs/": "EGS status", "i/": "solenoid current", "mv/": "shift solenoid command",
         "pos/": "shift valve position", "sensor/": "sensor reading", "driver/": "driver",
         "V/": "cumulative oil volume"}  # fmt: skip


def _comment(name: str) -> str:
    kind = next((k for p, k in KINDS.items() if name.startswith(p)), "signal")
    return f"gbtest {kind}: {name}"


def save_mf4(path: Path, trace: Mapping[str, np.ndarray], metadata: Mapping[str, object]) -> Path:
    """The trace as MF4 (version 4.10): its signals on the time base ``t`` (s)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    t = np.asarray(trace["t"], dtype=float)
    signals = [
        Signal(
            np.asarray(v, dtype=float),
            t,
            name=name,
            unit=signal_unit(name),
            comment=_comment(name),
        )
        for name, v in trace.items()
        if name != "t" and np.ndim(v) == 1 and len(v) == len(t)
    ]
    mdf = MDF(version="4.10")
    mdf.header.comment = json.dumps(dict(metadata), default=str)
    mdf.header.author = "gbtest"
    mdf.header.subject = str(metadata.get("scenario", ""))
    if signals:
        mdf.append(signals, comment="gbtest trace", common_timebase=True)
    tmp = temporary_beside(path).with_suffix(".mf4")  # asammdf would add the suffix
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # asammdf's notes on compression choices
        written = Path(mdf.save(tmp, overwrite=True, compression=2))  # transposed deflate
    mdf.close()
    written.replace(path)
    return path


def load_mf4(path: Path) -> Trace:
    """A trace back from an MF4 gbtest wrote (or any with one time base per channel group)."""
    out: Trace = {}
    with MDF(path) as mdf:
        # every channel but each group's master (its time, index 0)
        wanted = [
            (name, group, index)
            for name, places in mdf.channels_db.items()
            for group, index in places
            if index != mdf.masters_db.get(group)
        ]
        for sig in mdf.select(wanted):
            out.setdefault("t", np.asarray(sig.timestamps, dtype=float))
            out[sig.name] = np.asarray(sig.samples, dtype=float)
    return out


def mf4_metadata(path: Path) -> dict[str, object]:
    """The run's metadata from the file header."""
    with MDF(path) as mdf:
        comment = mdf.header.comment
    try:  # asammdf keeps a header comment as MDF's XML: the text in its <TX>
        text = ElementTree.fromstring(comment).findtext("TX") or ""
        found = json.loads(text)
    except (ElementTree.ParseError, TypeError, ValueError):
        return {}
    return found if isinstance(found, dict) else {}
