"""A CAN log (BLF, ASC) as a recording: the frames decoded with the gearbox's DBC into
gbtest's signals (``[can]`` of reference/identify.toml; the actuator commands by the
circuit's actuator table, as the I/O unit reads them).

The log's first frame is the recording's t = 0 (a closed loop sends its first frames at its
t = 0). The commands and the driver's inputs hold from their frame to the next, on the
plant's 1 ms grid, as the plant took them; an output is compared only at the instants its
frames were on the bus (every 10 ms): between two frames the recording does not know it, and
its samples there are NaN.
"""

from __future__ import annotations

import math
import struct
from pathlib import Path

import can
import numpy as np

from gbtest.can.actuators import load_actuators
from gbtest.can.dbc import Codec
from gbtest.errors import InputError
from gbtest.hydraulics.circuit import Circuit
from gbtest.mechanics.engine import Engine
from gbtest.mechanics.loader import load_network
from gbtest.run.io_unit import PedalFilter

STEP_S = 1e-3  # the grid the recording is laid on: the plant's step
READERS = {".blf": can.BLFReader, ".asc": can.ASCReader}


def decode(
    path: Path, file: str, circuit: Circuit, table: dict[str, dict[str, object]]
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """The log at ``path`` through ``table`` (frame.signal -> {signal, scale, input}): the
    recording's instants and its signals."""
    codec = Codec(load_actuators(circuit.actuators).dbc)
    wiring = load_actuators(circuit.actuators)
    wanted: dict[tuple[str, str], tuple[str, float, bool]] = {}
    gates: dict[tuple[str, str], tuple[str, float]] = {}  # held only while a flag is set
    for key, spec in table.items():
        frame, _, sig = key.partition(".")
        scale, otherwise = spec["scale"], spec.get("otherwise", 0.0)
        assert isinstance(scale, int | float) and isinstance(otherwise, int | float)
        wanted[(frame, sig)] = (str(spec["signal"]), float(scale), bool(spec.get("input")))
        if "when" in spec:
            gates[(frame, sig)] = (str(spec["when"]), float(otherwise))
    for w in wiring.wires:
        wanted[(w.frame, w.signal)] = (w.plant_input, 1.0 / w.per_unit, True)
    try:
        frames = [m for m in READERS[path.suffix.lower()](str(path)) if not m.is_error_frame]
    except (OSError, ValueError, EOFError, struct.error) as exc:
        raise InputError(file, "", f"not a readable CAN log: {exc}") from None
    if not frames:
        raise InputError(file, "", "a CAN log without frames")
    t0 = float(frames[0].timestamp)

    # each frame on the plant's grid: a log keeps its times to some µs (BLF and ASC each to
    # their own), and a frame a rounding put after its instant would hold over the wrong step
    def instant(ts: float) -> float:
        return STEP_S * round((float(ts) - t0) / STEP_S)

    seen: dict[str, list[tuple[float, float]]] = {}
    for msg in frames:
        got = codec.decode(msg.arbitration_id, bytes(msg.data))
        if got is None or not got.crc_ok:
            continue
        for sig, value in got.signals.items():
            hit = wanted.get((got.name, sig))
            if hit is None:
                continue
            v = value * hit[1]
            gate = gates.get((got.name, sig))
            if gate is not None and got.signals.get(gate[0], 0.0) <= 0.5:
                v = gate[1]
            seen.setdefault(hit[0], []).append((instant(msg.timestamp), v))
    if "in/pedal" in seen:
        seen["in/pedal"] = _engine_pedal(seen["in/pedal"], circuit)
    if not seen:
        raise InputError(file, "", "no frame of the gearbox's DBC in the log")
    end = max(pts[-1][0] for pts in seen.values())
    n = math.floor(end / STEP_S + 1e-9)
    t = STEP_S * np.arange(1, n + 1)
    inputs = {name for name, _, is_input in wanted.values() if is_input}
    signals: dict[str, np.ndarray] = {}
    for name, pts in seen.items():
        times = np.array([p[0] for p in pts])
        values = np.array([p[1] for p in pts])
        if name in inputs:
            # what the plant took over the step before each row: the newest frame by then
            k = np.searchsorted(times, t - STEP_S + 1e-9, side="right") - 1
            signals[name] = np.where(k >= 0, values[np.clip(k, 0, None)], values[0])
        else:
            row = np.round(times / STEP_S).astype(int) - 1  # a frame at t_k: the row at t_k
            out = np.full(n, np.nan)
            ok = (row >= 0) & (row < n)
            out[row[ok]] = values[ok]
            signals[name] = out
    return t, signals


def _engine_pedal(points: list[tuple[float, float]], circuit: Circuit) -> list[tuple[float, float]]:
    """The driver's pedal on the bus as the engine makes its torque from it: through the
    engine controller's driveability filter, once per frame, as the I/O unit does."""
    engine = next(ld for ld in load_network(circuit.mechanics).loads if isinstance(ld, Engine))
    pedal = PedalFilter(engine.tip_in_s, engine.tip_out_s)
    return [(t, pedal.update(t, v)) for t, v in points]
