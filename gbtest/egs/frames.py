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

from collections.abc import Callable, Sequence
from dataclasses import dataclass

from gbtest.can.actuators import DIAG_FRAME, Actuators
from gbtest.can.dbc import Codec, E2EReceiver, gear_code
from gbtest.can.layout import PackFn, UnpackFn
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


@dataclass(frozen=True)
class _ActuatorFrame:
    """One actuator frame: where each command goes among its signals (frame order)."""

    frame_id: int
    pack: PackFn
    size: int  # its data signals
    eds: tuple[tuple[int, str, float], ...]  # (position, EDS, signal units per A)
    mv: tuple[tuple[int, int, float], ...]  # (position, index in Commands.mv, per state)
    lockup: int | None  # position of the lock-up mode


class Outgoing:
    """What the EGS sends each cycle, in the order it has always sent it."""

    def __init__(self, codec: Codec, actuators: Actuators, solenoids: Sequence[str]) -> None:
        self.solenoids = len(solenoids)
        self.frames: list[_ActuatorFrame] = []
        for name in actuators.frames:
            fr = codec.frame(name)
            pos = {s: i for i, s in enumerate(fr.layout.names)}
            eds = tuple((pos[w.signal], w.actuator, w.per_unit) for w in actuators.wires
                        if w.frame == name and w.kind == "eds")  # fmt: skip
            mv = tuple((pos[w.signal], list(solenoids).index(w.actuator), w.per_unit)
                       for w in actuators.wires if w.frame == name and w.kind == "mv")  # fmt: skip
            lockup = actuators.lockup
            at = pos[lockup[1]] if lockup is not None and lockup[0] == name else None
            self.frames.append(_ActuatorFrame(fr.frame_id, fr.layout.pack, len(pos), eds, mv, at))
        status, torque = codec.frame("EGS_STATUS"), codec.frame("EGS_TORQUE_REQ")
        self.status_id, self.status = status.frame_id, status.layout.packer(STATUS)
        self.torque_id, self.torque = torque.frame_id, torque.layout.packer(TORQUE_REQ)

    def payloads(self, cmd: Commands, counter: int) -> list[tuple[int, bytes]]:
        """(frame id, payload) of each frame for these commands, with this alive counter."""
        mv, currents = cmd.mv, cmd.currents
        if len(mv) != self.solenoids:
            raise ValueError(f"expected {self.solenoids} MV states, got {len(mv)}")
        out = []
        for fr in self.frames:
            v = [0.0] * fr.size
            for i, name, per_unit in fr.eds:
                v[i] = float(per_unit * currents.get(name, 0.0))
            for i, j, per_unit in fr.mv:
                v[i] = float(per_unit * mv[j])
            if fr.lockup is not None:
                v[fr.lockup] = float(cmd.lockup)
            out.append((fr.frame_id, fr.pack(v, counter)))
        status = (float(gear_code(cmd.gear_actual)), float(gear_code(cmd.gear_target)),
                  float(cmd.phase), float(cmd.emergency), float(cmd.fault))  # fmt: skip
        out.append((self.status_id, self.status(status, counter)))
        torque = (float(cmd.torque_request), float(min(cmd.torque_limit, TORQUE_LIMIT_MAX)))
        out.append((self.torque_id, self.torque(torque, counter)))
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
