"""A bench or vehicle recording as identification reads it: the instants, the signals it has
under gbtest's names, and the inputs that drove the gearbox, to drive the plant with again.

A recording is a trace in gbtest's formats (NPZ or MF4: a run's signals by their names,
the actuator commands and the driver's inputs among them), as a bench's logger writes it
with gbtest's channel names, or a CAN log (BLF, ASC) decoded with the DBC (``can_log``). Only
what the recording has is there: a recording of a car has no clutch pressures, and
identification then cannot use them.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gbtest.errors import InputError
from gbtest.hydraulics.circuit import Circuit
from gbtest.identify.can_log import decode
from gbtest.identify.settings import can_table
from gbtest.paths import is_file, shown
from gbtest.signals import Signal, Table
from gbtest.trace import Trace, load_trace

TRACE_SUFFIXES = (".npz", ".mf4")
CAN_SUFFIXES = (".blf", ".asc")
DRIVER_PREFIX = "in/"  # a trace records the driver's inputs as in/pedal, in/selector, ...


@dataclass
class Recording:
    """Signals sampled at the instants ``t`` (s), by gbtest's names and in SI units."""

    file: str  # as messages show it
    t: np.ndarray
    signals: dict[str, np.ndarray]

    def has(self, name: str) -> bool:
        return name in self.signals

    def window(self, t0: float, t1: float) -> Recording:
        """The part from t0 to t1 (s), both included."""
        keep = (self.t >= t0 - 1e-12) & (self.t <= t1 + 1e-12)
        return Recording(self.file, self.t[keep], {k: v[keep] for k, v in self.signals.items()})


def load_recording(path: Path, circuit: Circuit) -> Recording:
    """The recording at ``path``, by its suffix: a trace, or a CAN log decoded with the DBC
    and actuator table of the gearbox ``circuit`` drives (``can_log``)."""
    file = str(shown(path))
    if not is_file(path):
        raise InputError(file, "", "no such recording")
    suffix = path.suffix.lower()
    if suffix in TRACE_SUFFIXES:
        try:
            trace = load_trace(path)
        except (OSError, ValueError, KeyError) as exc:
            raise InputError(
                file, "", f"not a readable {suffix[1:].upper()} trace: {exc}"
            ) from None
        return from_trace(trace, file)
    if suffix in CAN_SUFFIXES:
        t, signals = decode(path, file, circuit, can_table())
        return Recording(file, t, signals)
    raise InputError(
        file,
        "",
        f"expected a recording: a trace ({', '.join(TRACE_SUFFIXES)}) or a CAN log "
        f"({', '.join(CAN_SUFFIXES)})",
    )


def from_trace(trace: Trace, file: str) -> Recording:
    if "t" not in trace or len(trace["t"]) < 2:
        raise InputError(file, "t", "expected a trace with its instants 't' (two or more)")
    t = np.asarray(trace["t"], dtype=float)
    falls = np.flatnonzero(~(np.diff(t) > 0.0))  # a NaN neither rises nor falls: refused too
    if falls.size:
        i = int(falls[0]) + 1
        raise InputError(file, "t", f"expected instants that rise; row {i} has {t[i]:g} s "
                                    f"after {t[i - 1]:g} s")  # fmt: skip
    return Recording(file, t, {k: np.asarray(v, dtype=float) for k, v in trace.items() if k != "t"})


def replayed_inputs(
    rec: Recording, names: set[str], step_s: float, hold: bool = True
) -> dict[str, Signal]:
    """The plant inputs among ``names`` that the recording has, as signals that reproduce
    them: a trace's row at t holds what the plant was given over the step before it (the
    causal plant samples its inputs where a step starts), so each value goes back to the
    instant one step earlier, and is held (sample and hold, no interpolation between two
    commands). ``hold`` False, for the acausal reference (every corner of an input is a time
    event of its solver): a line through the middles of those steps, with a point only where
    its slope changes, so that a ramp sampled every step is one segment."""
    out: dict[str, Signal] = {}
    # on the plant's own grid, computed as it computes its instants (h·k): a time a rounding
    # off would sample the step before
    starts = step_s * (np.round(rec.t / step_s) - 1.0)
    for name in sorted(names):
        key = name if rec.has(name) else DRIVER_PREFIX + name
        if not rec.has(key):
            continue
        v = rec.signals[key]
        out[name] = held(starts, v) if hold else corners(starts + 0.5 * step_s, v)
    return out


def corners(t: np.ndarray, v: np.ndarray) -> Table:
    """Linear interpolation through (t, v), with only the points where the slope changes."""
    slope = np.diff(v) / np.diff(t)
    bend = np.flatnonzero(~np.isclose(np.diff(slope), 0.0, rtol=1e-9, atol=1e-12)) + 1
    keep = np.unique(np.concatenate(([0], bend, [len(t) - 1])))
    return Table([float(x) for x in t[keep]], [float(x) for x in v[keep]])


def held(t: np.ndarray, v: np.ndarray) -> Table:
    """A table that holds each value from its instant to the next, with points only where the
    value changes."""
    change = np.flatnonzero(np.diff(v) != 0.0) + 1
    times, values = [float(t[0])], [float(v[0])]
    for i in change:
        times += [float(t[i]), float(t[i])]
        values += [float(v[i - 1]), float(v[i])]
    times.append(float(t[-1]))
    values.append(float(v[-1]))
    return Table(times, values)
