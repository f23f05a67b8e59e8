"""``gbtest egs``: gbtest's virtual EGS served on a CAN bus in real time, for a
``gbtest run --controller hardware`` in another process or on a bench."""

from __future__ import annotations

import contextlib
from dataclasses import dataclass
from pathlib import Path

from gbtest.can.actuators import Actuators, load_actuators
from gbtest.can.bus import BusSpec, Port, open_port
from gbtest.can.dbc import Codec
from gbtest.egs.calibration import Calibration, check_controller, load_calibration
from gbtest.egs.node import serve
from gbtest.errors import InputError
from gbtest.hydraulics.circuit import load_circuit
from gbtest.paths import reference_file
from gbtest.scenario.model import DEFAULT_CIRCUIT
from gbtest.session.options import bus_choice


@dataclass
class EgsNode:
    """The virtual EGS on an open bus, not yet serving."""

    spec: BusSpec
    port: Port
    codec: Codec
    cal: Calibration
    actuators: Actuators

    def serve(self, duration: float | None = None) -> None:
        """Answer on the bus, paced to the wall clock, for ``duration`` s or until Ctrl-C."""
        with contextlib.suppress(KeyboardInterrupt):
            serve(self.port, self.codec, self.cal, self.actuators, duration)


def open_node(
    bus: str | None, bitrate: int | None, config: Path | None, circuit_file: Path | None = None
) -> EgsNode:
    """Open the bus of ``--bus`` or ``--config`` (one of them is needed) for the EGS of a
    circuit (default the reference's): its DBC, its actuator signal table and its
    calibration."""
    spec = bus_choice(bus, bitrate, config)
    if spec is None:
        raise InputError("", "--bus", "expected --bus INTERFACE:CHANNEL or --config FILE")
    circuit = load_circuit(circuit_file or reference_file(DEFAULT_CIRCUIT))
    actuators = load_actuators(circuit.actuators)
    codec = Codec(actuators.dbc)
    cal = load_calibration(circuit.calibration)
    check_controller(cal, actuators, [e.name for e in circuit.eds])
    return EgsNode(spec, open_port(spec), codec, cal, actuators)
