"""The virtual EGS's frames, compiled once for the order its values are in (the I/O unit's
way, ``gbtest.run.io_unit``): a cycle builds no dict of signals, neither to send nor to
read.

- ``Outgoing``: its actuator frames (EDS currents, MV states and the lock-up mode where the
  actuator table puts them, every other signal 0), ``EGS_STATUS`` and ``EGS_TORQUE_REQ``,
  packed from its ``Commands``: the same payloads as ``Actuators.encode`` and
  ``Codec.encode`` make of them (a closed-loop test holds them to what cantools encodes).
- ``Incoming``: each frame it reads, by frame id: its length, CRC and E2E receiver, and
  the signals it takes, unpacked in the order the node reads them.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, cast

from gbtest.can.actuators import DIAG_FRAME, Actuators
from gbtest.can.dbc import Codec, E2EReceiver, gear_code
from gbtest.can.kept import Kept
from gbtest.can.layout import Layout, PackFn, UnpackFn, define
from gbtest.egs.controller import Commands

STATUS = ("GearActual", "GearTarget", "ShiftPhase", "EmergencyProgram", "FaultCode")
TORQUE_REQ = ("TorqueRequestActive", "TorqueLimit")
TORQUE_LIMIT_MAX = 1023.5  # N·m, the top of EGS_TORQUE_REQ.TorqueLimit: "no limit"
# The signals the node takes of each frame it reads, in the order it reads them.
TAKEN = {
    "ENG_1": ("EngineSpeed", "EngineTorqueActual", "DriverDemandTorque", "PedalPosition"),
    "CHASSIS_1": ("VehicleSpeed", "BrakePressed", "WheelSpeedFront", "WheelSpeedRear"),
    "GBX_SENSORS": ("TurbineSpeed", "OutputSpeed", "OilTemperature", "SelectorLever",
                    "ManualGear"),
}  # fmt: skip


# An actuator frame's signal values, in frame order, from the commands' EDS currents, MV
# states and lock-up mode.
ValuesFn = Callable[[Mapping[str, float], Sequence[int], int], tuple[float, ...]]


Packer = Callable[[tuple[float, ...]], bytes]  # a payload of the values and the counter (last)


def _kept(pack: PackFn, layout: Layout) -> Packer:
    """The frame's payloads, packed once per values and counter where the values can key
    them: compiled fields, no IEEE float signal (-0.0 and 0.0 are one key, two payloads)."""
    packer: Packer = lambda key: pack(key[:-1], int(key[-1]))  # noqa: E731
    keyable = layout.compiled and not any(b.is_float for b in layout.fields.values())
    return Kept(packer).__getitem__ if keyable else packer


@dataclass(frozen=True)
class _ActuatorFrame:
    frame_id: int
    pack: Packer
    values: ValuesFn


def _values_fn(name: str, signals: Sequence[str], actuators: Actuators,
               solenoids: Sequence[str]) -> ValuesFn:  # fmt: skip
    """One expression per signal, written out: an EDS's current or an MV's state times its
    signal units, the lock-up mode, or 0 (``Actuators.encode``'s values, as floats)."""
    env: dict[str, Any] = {}
    exprs = []
    wires = {w.signal: w for w in actuators.wires if w.frame == name}
    for i, sig in enumerate(signals):
        w = wires.get(sig)
        if w is not None:
            env[f"_u{i}"] = w.per_unit  # its own object: the product to the bit
            src = (f"currents.get({w.actuator!r}, 0.0)" if w.kind == "eds"
                   else f"mv[{list(solenoids).index(w.actuator)}]")  # fmt: skip
            exprs.append(f"float(_u{i} * {src})")
        elif actuators.lockup == (name, sig):
            exprs.append("float(lockup)")
        else:
            exprs.append("0.0")
    tail = "".join(f"{e}, " for e in exprs)  # a tuple of one, of none too
    body = [f"return ({tail})"]
    return cast(ValuesFn, define("values", "currents, mv, lockup", body,
                                 f"<gbtest.egs.frames {name}.values>", env))  # fmt: skip


class Outgoing:
    """What the EGS sends each cycle, in the order it has always sent it."""

    def __init__(self, codec: Codec, actuators: Actuators, solenoids: Sequence[str]) -> None:
        self.solenoids = len(solenoids)
        self.frames: list[_ActuatorFrame] = []
        for name in actuators.frames:
            fr = codec.frame(name)
            values = _values_fn(name, fr.layout.names, actuators, solenoids)
            pack = _kept(fr.layout.pack, fr.layout)
            self.frames.append(_ActuatorFrame(fr.frame_id, pack, values))
        status, torque = codec.frame("EGS_STATUS"), codec.frame("EGS_TORQUE_REQ")
        # EGS_STATUS changes with a shift's phase, EGS_TORQUE_REQ with a reduction
        self.status_id = status.frame_id
        self.status = _kept(status.layout.packer(STATUS), status.layout)
        self.torque_id = torque.frame_id
        self.torque = _kept(torque.layout.packer(TORQUE_REQ), torque.layout)
        self._codes: dict[str, float] = {}  # gear -> its EGS_STATUS code

    def _code(self, gear: str) -> float:
        code = self._codes.get(gear)
        if code is None:
            code = self._codes[gear] = float(gear_code(gear))
        return code

    def payloads(self, cmd: Commands, counter: int) -> list[tuple[int, bytes]]:
        """(frame id, payload) of each frame for these commands, with this alive counter."""
        mv, currents = cmd.mv, cmd.currents
        if len(mv) != self.solenoids:
            raise ValueError(f"expected {self.solenoids} MV states, got {len(mv)}")
        out = []
        lockup = cmd.lockup
        for fr in self.frames:
            out.append((fr.frame_id, fr.pack((*fr.values(currents, mv, lockup), counter))))
        status = (self._code(cmd.gear_actual), self._code(cmd.gear_target), float(cmd.phase),
                  float(cmd.emergency), float(cmd.fault), counter)  # fmt: skip
        out.append((self.status_id, self.status(status)))
        torque = (float(cmd.torque_request), float(min(cmd.torque_limit, TORQUE_LIMIT_MAX)))
        out.append((self.torque_id, self.torque((*torque, counter))))
        return out


Take = Callable[[tuple[float, ...]], None]  # what the node does with a frame's values


@dataclass(frozen=True)
class Received:
    """One frame the EGS reads."""

    name: str
    length: int
    crc: Callable[[bytes | bytearray], int]
    e2e: E2EReceiver
    unpack: UnpackFn | None  # of the signals it takes (None: only its arrival counts)
    take: Take | None


def incoming(
    codec: Codec, actuators: Actuators, receivers: dict[str, E2EReceiver],
    takes: dict[str, Take],
) -> dict[int, Received]:  # fmt: skip
    """The frames of the DBC the EGS reads (all but its own), by frame id; ``takes`` has
    what it does with those of ``TAKEN`` and with the diagnosis frame (its flags, in frame
    order)."""
    out = {}
    for name, fr in codec.by_name.items():
        if name.startswith("EGS_"):
            continue
        lay = fr.layout
        order: Sequence[str] = TAKEN.get(name, ())
        if name == DIAG_FRAME:
            order = [s for s in lay.names if s in actuators.flags]
        unpack = lay.unpacker(order) if order else None
        take = takes.get(name) if order else None
        out[fr.frame_id] = Received(name, fr.length, lay.crc, receivers[name], unpack, take)
    return out
