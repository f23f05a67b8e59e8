"""The virtual EGS's frames on the bus of a closed loop are what cantools encodes of its
commands: each cycle's actuator frames (the actuator table's signals, the rest 0),
EGS_STATUS and EGS_TORQUE_REQ, byte for byte with the alive counter and CRC, through a
garage shift, upshifts, torque interventions and the emergency program."""

from __future__ import annotations

import cantools
import pytest
from cantools_ref import cantools_payload
from support import REFERENCE

from gbtest.can.dbc import gear_code
from gbtest.egs.controller import Commands
from gbtest.faults.parse import make_fault
from gbtest.run.closed_loop import ClosedLoop, LoopOptions
from gbtest.signals import Table

CIRCUIT = REFERENCE / "hydraulics" / "zf5hp24.toml"
INPUTS = {
    "selector": Table([0.0, 0.5, 0.5], [2.0, 2.0, 3.0]),  # N, then D at 0.5 s
    "pedal": Table([0.0, 1.2, 1.2], [0.0, 0.0, 0.6]),
}


def _signals(loop: ClosedLoop, cmd: Commands) -> dict[str, dict[str, float]]:
    """The EGS's frames' signal values for these commands, as the actuator table and the
    DBC's frames name them."""
    states = dict(zip(loop.cal.solenoids, cmd.mv, strict=True))
    frames = loop.actuators.encode(loop.codec, cmd.currents, states, cmd.lockup)
    frames["EGS_STATUS"] = {
        "GearActual": gear_code(cmd.gear_actual), "GearTarget": gear_code(cmd.gear_target),
        "ShiftPhase": cmd.phase, "EmergencyProgram": int(cmd.emergency), "FaultCode": cmd.fault,
    }  # fmt: skip
    frames["EGS_TORQUE_REQ"] = {"TorqueRequestActive": int(cmd.torque_request),
                                "TorqueLimit": min(cmd.torque_limit, 1023.5)}  # fmt: skip
    return frames


@pytest.mark.parametrize("faults", [[], [make_fault("electrical.open_circuit", "EDS5", 4.0)]])
def test_the_egs_sends_what_cantools_encodes_of_its_commands(faults: list) -> None:  # type: ignore[type-arg]
    loop = ClosedLoop(CIRCUIT, INPUTS, LoopOptions(faults=faults))
    egs = loop.egs
    assert egs is not None
    commands: list[tuple[float, int, Commands]] = []
    cycle = egs.cycle

    def recorded(now: float) -> Commands:
        counter = egs.counter
        cmd = cycle(now)
        commands.append((now, counter, cmd))
        return cmd

    egs.cycle = recorded  # type: ignore[method-assign]
    loop.run(6.0)
    db = cantools.database.load_file(str(loop.actuators.dbc), strict=True)
    ours = {fr.frame_id for fr in loop.codec.sent_by("EGS")}
    sent: dict[float, list[tuple[int, bytes]]] = {}
    for msg in loop.recorder.messages:  # what the harness read of the bus
        if msg.arbitration_id in ours:
            sent.setdefault(msg.timestamp, []).append((msg.arbitration_id, bytes(msg.data)))
    assert len(commands) == 600 and len(sent) == 600
    seen_emergency = seen_limit = False
    for now, counter, cmd in commands:
        want = []
        for name, values in _signals(loop, cmd).items():
            fr = loop.codec.frame(name)
            msg = db.get_message_by_name(name)
            payload = cantools_payload(msg, fr.data_ids, fr.limits, values, counter)
            want.append((fr.frame_id, payload))
        assert sent[now] == want, now
        seen_emergency |= cmd.emergency
        seen_limit |= cmd.torque_request
    assert seen_limit  # a torque intervention was on the bus
    assert seen_emergency == bool(faults)  # the open load's emergency program too
