"""The actuator signal table (``reference/egs/actuators.toml``): which DBC signal carries each
EDS current and each shift-solenoid (MV) state of a circuit, which diagnosis flags report its
output stage, and where the lock-up mode goes. The one table both sides read: the virtual EGS
writes its actuator frames with it, the HIL I/O unit reads them into the plant's inputs (and
sets the flags) with it.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path

from gbtest.can.dbc import Codec, load_codec
from gbtest.errors import InputError
from gbtest.paths import beside_or_reference, is_file, shown
from gbtest.schema import Errors, Field, Number, Table, Text, optional, read_toml

DIAG_FRAME = "GBX_DIAG"  # the DBC frame of the output stages' diagnosis flags
KINDS = {"eds": "i/", "mv": "mv/"}  # actuator kind -> the prefix of its plant input


@dataclass(frozen=True)
class Wire:
    """One actuator on the bus: its plant input is ``value(signal) / per_unit``."""

    actuator: str  # the EDS or MV name in the circuit
    kind: str  # "eds" (a current, A) or "mv" (a state, 0/1)
    frame: str
    signal: str
    per_unit: float  # signal units per A (EDS) or per state (MV)
    open_load: str  # its open-load flag in the diagnosis frame
    short: str  # its short-circuit flag there

    @property
    def plant_input(self) -> str:
        return KINDS[self.kind] + self.actuator


@dataclass
class Actuators:
    file: str
    dbc: Path
    wires: list[Wire]
    lockup: tuple[str, str] | None = None  # (frame, signal) of the lock-up mode
    by_signal: dict[tuple[str, str], Wire] = field(default_factory=dict)
    frames: list[str] = field(default_factory=list)  # the actuator frames, in table order
    flags: set[str] = field(default_factory=set)  # the diagnosis flags of the output stages

    def __post_init__(self) -> None:
        # derived once: encode and decode run every controller cycle
        self.by_signal = {(w.frame, w.signal): w for w in self.wires}
        named = [w.frame for w in self.wires] + ([self.lockup[0]] if self.lockup else [])
        self.frames = list(dict.fromkeys(named))
        self.flags = {f for w in self.wires for f in (w.open_load, w.short)}

    def names(self, kind: str) -> list[str]:
        return [w.actuator for w in self.wires if w.kind == kind]

    def wire(self, actuator: str) -> Wire:
        return next(w for w in self.wires if w.actuator == actuator)

    def encode(
        self,
        codec: Codec,
        currents: Mapping[str, float],
        states: Mapping[str, int],
        lockup: int,
    ) -> dict[str, dict[str, float]]:
        """The actuator frames' signal values for these commands (EDS currents in A, MV
        states); a signal no actuator is mapped to is sent as 0."""
        frames = {name: codec.zeros(name) for name in self.frames}
        for w in self.wires:
            value = currents.get(w.actuator, 0.0) if w.kind == "eds" else states[w.actuator]
            frames[w.frame][w.signal] = w.per_unit * value
        if self.lockup:
            frames[self.lockup[0]][self.lockup[1]] = lockup
        return frames

    def decode(self, frame: str, signals: Mapping[str, float]) -> Iterator[tuple[str, float]]:
        """The plant inputs one received actuator frame carries, in the frame's order."""
        for name, value in signals.items():
            w = self.by_signal.get((frame, name))
            if w is not None:
                yield w.plant_input, value if w.per_unit == 1.0 else value / w.per_unit


WIRE = Table(
    {
        "frame": Field(Text("a frame of the DBC")),
        "signal": Field(Text("a signal of that frame")),
        "per_unit": optional(
            Number("a scale", above=0.0, what="signal units per A (EDS) or per state (MV)"), 1.0
        ),
        "open_load": Field(Text(f"its open-load flag in {DIAG_FRAME}")),
        "short": Field(Text(f"its short-circuit flag in {DIAG_FRAME}")),
    },
    what="{ frame, signal, per_unit, open_load, short }",
)
ACTUATORS = Table(
    {
        "actuators": Field(Table({"dbc": Field(Text("the DBC file the signals are in"))})),
        "eds": Field(Table(rest=WIRE, what="a table of EDS names")),
        "mv": optional(Table(rest=WIRE, what="a table of MV names"), {}),
        "lockup": optional(
            Table({"frame": Field(Text()), "signal": Field(Text())}, what="{ frame, signal }")
        ),
    },
    unknown="unknown table",
)


@cache
def load_actuators(path: str | Path) -> Actuators:
    """Read the table and check every frame, signal and flag it names against its DBC."""
    path = Path(path)
    file = str(shown(path))
    if not is_file(path):
        raise InputError(file, "", "no such actuator signal table")
    errs = Errors(file)
    data = ACTUATORS.read(read_toml(path, None), "", errs)
    errs.raise_any()
    assert data is not None
    dbc = beside_or_reference(path, data["actuators"]["dbc"])
    if not is_file(dbc):
        raise InputError(file, "actuators.dbc", f"no DBC file {data['actuators']['dbc']!r}")
    codec = load_codec(dbc)
    wires = [Wire(name, kind, **w) for kind in KINDS for name, w in data[kind].items()]
    diag = codec.by_name.get(DIAG_FRAME)
    seen: dict[tuple[str, str], str] = {}
    for w in wires:
        where = f"{w.kind}.{w.actuator}"
        _signal(codec, w.frame, w.signal, where, errs)
        if (w.frame, w.signal) in seen:
            errs.add(f"{where}.signal", f"{w.signal} already carries {seen[w.frame, w.signal]}")
        seen[w.frame, w.signal] = w.actuator
        for key in ("open_load", "short"):
            flag = getattr(w, key)
            if diag is None or flag not in diag.signals:
                errs.add(f"{where}.{key}", f"expected a signal of {DIAG_FRAME} in {codec.file}")
    lockup = data.get("lockup")
    if lockup is not None:
        _signal(codec, lockup["frame"], lockup["signal"], "lockup", errs)
    errs.raise_any()
    return Actuators(file, dbc, wires, (lockup["frame"], lockup["signal"]) if lockup else None)


def _signal(codec: Codec, frame: str, signal: str, where: str, errs: Errors) -> None:
    fr = codec.by_name.get(frame)
    if fr is None:
        errs.add(f"{where}.frame", f"expected a frame of {codec.file}, not {frame!r}")
    elif signal not in fr.signals:
        errs.add(f"{where}.signal", f"expected a signal of {frame} in {codec.file}, not {signal!r}")


def check_circuit(act: Actuators, eds: list[str], mvs: list[str], circuit: str) -> None:
    """Every EDS and MV of the circuit on the bus, and nothing the circuit lacks."""
    errs = Errors(act.file)
    for kind, names in (("eds", eds), ("mv", mvs)):
        mapped = act.names(kind)
        for name in names:
            if name not in mapped:
                errs.add(kind, f"expected an entry for {name} of {circuit}")
        for name in mapped:
            if name not in names:
                errs.add(f"{kind}.{name}", f"expected an {kind.upper()} of {circuit}")
    errs.raise_any()
