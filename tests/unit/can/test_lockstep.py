"""The in-process lock-step bus: python-can's BusABC, each message handed on without a copy,
and what rides on it (the port, the CAN log's recording, the fault bus) as on python-can's
virtual bus."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import can
import numpy as np
import pytest
from support import REFERENCE

from gbtest.can.bus import BusUnavailable, Port, open_bus, open_port, parse_bus
from gbtest.can.dbc import Codec
from gbtest.can.faultbus import FaultBus
from gbtest.can.lockstep import LockStepBus
from gbtest.can.record import RecordingPort, write_logs
from gbtest.faults.parse import make_fault
from gbtest.run.closed_loop import ClosedLoop
from gbtest.signals import Constant

CODEC = Codec(REFERENCE / "gearbox.dbc")


def frame(frame_id: int = 0x100, t: float = 0.0, rx: bool = True) -> can.Message:
    return can.Message(arbitration_id=frame_id, data=bytes(8), is_extended_id=False,
                       timestamp=t, is_rx=rx)  # fmt: skip


def test_a_message_reaches_every_other_bus_on_its_channel_as_it_is() -> None:
    a, b, c = (LockStepBus("unit-ls") for _ in range(3))
    other = LockStepBus("unit-ls-other")
    try:
        msg = frame(t=1.25)
        a.send(msg)
        got_b, got_c = b.recv(0.0), c.recv(0.0)
        assert got_b is msg and got_c is msg  # not copied: the same message
        assert got_b is not None and got_b.timestamp == 1.25  # the sender's time
        assert a.recv(0.0) is None and other.recv(0.0) is None  # not itself, not elsewhere
        for k in range(5):  # in the order sent
            a.send(frame(0x100 + k))
        assert [m.arbitration_id for m in iter(lambda: b.recv(0.0), None)] == list(
            range(0x100, 0x105)
        )
    finally:
        for bus in (a, b, c, other):
            bus.shutdown()


def test_own_messages_filters_and_a_receive_that_waits() -> None:
    own = LockStepBus("unit-ls2", receive_own_messages=True)
    picky = LockStepBus("unit-ls2", can_filters=[{"can_id": 0x200, "can_mask": 0x7F0}])
    try:
        own.send(frame(0x100))
        own.send(frame(0x201))
        assert [m.arbitration_id for m in iter(lambda: own.recv(0.0), None)] == [0x100, 0x201]
        got = picky.recv(0.0)  # python-can's filters: 0x100 passes by, 0x201 matches
        assert got is not None and got.arbitration_id == 0x201 and picky.recv(0.0) is None
        t0 = time.perf_counter()
        assert own.recv(0.05) is None and time.perf_counter() - t0 >= 0.04  # waited
        later = threading.Timer(0.05, lambda: picky.send(frame(0x300)))
        later.start()
        got = own.recv(2.0)  # woken by the send from another thread
        later.join()
        assert got is not None and got.arbitration_id == 0x300
    finally:
        own.shutdown()
        picky.shutdown()
    with pytest.raises(can.CanOperationError, match="closed bus"):
        own.send(frame())


def test_the_profile_opens_it_and_the_port_polls_it_in_place() -> None:
    spec = parse_bus("lockstep:unit-ls3")
    assert spec.lock_step
    bus = open_bus(spec)
    assert isinstance(bus, LockStepBus)
    bus.shutdown()
    a, b = open_port(spec), open_port(spec)
    try:
        assert not a.threaded and a.send(frame())
        got = b.poll()
        assert got is not None and got.arbitration_id == 0x100 and b.poll() is None
    finally:
        a.shutdown()
        b.shutdown()


def test_a_drain_reads_what_polls_until_none_read() -> None:
    """The loop takes each cycle's frames in one call: the lock-step bus's queue in order,
    through the port, the recorder and the fault bus alike; with filters as recv passes them."""
    sender, port = LockStepBus("unit-ls5"), Port(LockStepBus("unit-ls5"), False)
    picky = LockStepBus("unit-ls5", can_filters=[{"can_id": 0x200, "can_mask": 0x7F0}])
    rec = RecordingPort(port)
    faults = FaultBus(rec, CODEC, [], lambda f: np.random.default_rng(0))
    try:
        sent = [frame(i) for i in (0x100, 0x201, 0x110, 0x20F)]
        for m in sent[:2]:
            sender.send(m)
        assert faults.drain() == sent[:2] and faults.drain() == []
        for m in sent[2:]:
            sender.send(m)
        assert rec.drain() == sent[2:]
        assert rec.messages == sent  # each recorded once, as received
        assert [m.arbitration_id for m in picky.drain()] == [0x201, 0x20F]
    finally:
        for bus in (sender, port, picky):
            bus.shutdown()


def test_a_cycle_s_frames_go_out_in_one_call_as_sends_one_by_one() -> None:
    """``send_all``: on the lock-step bus one call queues them all in order at every other
    bus; through the port, the recorder and the fault bus it is each one's send (the fault
    bus's faults frame by frame); a closed bus takes none and fails as a send does."""
    port, node = Port(LockStepBus("unit-ls6"), False), LockStepBus("unit-ls6")
    rec = RecordingPort(port)
    crc = make_fault("can.wrong_crc", "CHASSIS_1", 0.0, 1.0, 0)
    faults = FaultBus(rec, CODEC, [crc], lambda f: np.random.default_rng(0))
    try:
        sent = [frame(i, 0.0, rx=False) for i in (0x100, 0x110, 0x120)]
        assert list(rec.send_all(sent)) == sent
        got = node.drain()
        assert got == sent and all(g is m for g, m in zip(got, sent, strict=True))
        assert rec.messages == sent and not any(m.is_rx for m in rec.messages)
        assert [m.arbitration_id for m in faults.send_all(sent)] == [0x100, 0x110, 0x120]
        got = node.drain()
        assert got[1] is not sent[1] and got[1].data[0] == 0xFF  # CHASSIS_1's CRC inverted
        assert got[0] is sent[0] and got[2] is sent[2]
        port.bus.shutdown()
        with pytest.raises(BusUnavailable, match="cannot send"):
            port.send_all(sent)
        assert node.drain() == []
    finally:
        node.shutdown()
        port.shutdown()


class _FailsSecond(can.BusABC):
    """A bus that takes one frame, then is gone (a port closed under the loop)."""

    def __init__(self) -> None:
        super().__init__(channel="fails-second")
        self.sent: list[can.Message] = []

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if self.sent:
            raise can.CanOperationError("writing to closed port")
        self.sent.append(msg)

    def _recv_internal(self, timeout: float | None) -> tuple[None, bool]:
        return None, False


def test_a_bus_that_fails_in_the_middle_of_a_cycle_keeps_what_went_out_in_the_log() -> None:
    bus = _FailsSecond()
    rec = RecordingPort(Port(bus, False))
    assert not rec.batched
    sent = [frame(i, 0.0, rx=False) for i in (0x100, 0x110, 0x120)]
    with pytest.raises(BusUnavailable, match="cannot send"):
        rec.send_all(sent)
    assert bus.sent == sent[:1] and rec.messages == sent[:1]  # on the bus, so in the log
    bus.shutdown()


def test_recording_and_faults_never_change_a_message_another_node_holds() -> None:
    """Sender and receivers share a message: the recorder copies a frame whose direction it
    has to mark, the fault bus makes a new message for a delayed or corrupted frame."""
    harness, node = Port(LockStepBus("unit-ls4"), False), LockStepBus("unit-ls4")
    rec = RecordingPort(harness)
    delay = make_fault("can.delay", "ENG_1", 0.0, 1.0, 0, delay_ms=5.0, jitter_ms=0.0)
    crc = make_fault("can.wrong_crc", "CHASSIS_1", 0.0, 1.0, 1)
    faults = FaultBus(rec, CODEC, [delay, crc], lambda f: np.random.default_rng(0))
    try:
        eng, chassis, plain = frame(0x100, 0.0, rx=False), frame(0x110, 0.0), frame(0x120, 0.0)
        snapshot = [(m.timestamp, bytes(m.data), m.is_rx) for m in (eng, chassis, plain)]
        for m in (eng, chassis, plain):
            assert faults.send(m)
        faults.send(frame(0x120, 0.01, rx=False))  # releases the delayed ENG_1
        got = list(iter(lambda: node.recv(0.0), None))
        assert [m.arbitration_id for m in got] == [0x110, 0x120, 0x100, 0x120]
        assert got[1] is plain  # passed as it is
        assert got[0] is not chassis and got[0].data[0] == 0xFF  # its CRC inverted, a new one
        assert got[2] is not eng and got[2].timestamp == pytest.approx(0.005)
        assert [(m.timestamp, bytes(m.data), m.is_rx) for m in (eng, chassis, plain)] == snapshot
        # the log: every frame as sent, each marked sent by the harness
        assert [m.arbitration_id for m in rec.messages] == [0x110, 0x120, 0x100, 0x120]
        assert not any(m.is_rx for m in rec.messages)
        assert rec.messages[3] is got[3]  # made with is_rx=False: recorded without a copy
        node.send(reply := frame(0x200, 0.01))
        assert rec.poll() is reply and rec.messages[-1] is reply and reply.is_rx
    finally:
        faults.shutdown()
        node.shutdown()


def test_the_lock_step_loop_records_every_frame_on_one_channel_at_absolute_times(
    tmp_path: Path,
) -> None:
    """A closed loop on the lock-step bus: the recorded log holds each cycle's frames both
    ways, and the BLF written from it one channel at absolute times, as python-can reads
    it back."""
    loop = ClosedLoop(REFERENCE / "hydraulics" / "zf5hp24.toml",
                      {"pedal": Constant(0.2), "selector": Constant(3.0)})  # fmt: skip
    assert isinstance(loop.port.bus, LockStepBus)
    loop.run(0.2)
    names = [CODEC.by_id[m.arbitration_id].name for m in loop.recorder.messages]
    cycles = 20
    assert names.count("ENG_1") == cycles and names.count("EGS_ACT_1") == cycles
    assert names.count("HEALTH_ECM") == 2 and len(names) == cycles * 8 + 2 * 2
    assert all(m.is_rx == n.startswith("EGS_")
               for m, n in zip(loop.recorder.messages, names, strict=True))  # fmt: skip
    start = time.time()
    path = write_logs(tmp_path / "loop", loop.recorder.messages, start)["blf"]
    back = list(can.BLFReader(str(path)))
    assert len(back) == len(names) and {m.channel for m in back} == {0}
    assert start - 1e-3 < back[0].timestamp and back[-1].timestamp < start + 0.2
    assert [bytes(m.data) for m in back] == [
        bytes(m.data) for m in sorted(loop.recorder.messages, key=lambda m: m.timestamp)
    ]
