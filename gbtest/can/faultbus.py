"""A bus wrapper that injects CAN faults into the frames it sends: loss, timeout, a frozen
alive counter, a wrong CRC, a wrong length, delay and jitter. It wraps any port (virtual,
socketcan, serial, ...), keyed on the frame and the message's timestamp (simulated time), so
the same fault acts the same way in lock-step and in real time."""

from __future__ import annotations

import heapq
import itertools
from collections.abc import Callable, Sequence

import can
import numpy as np

from gbtest.can.bus import BusPort
from gbtest.can.dbc import Codec, profile2_crc
from gbtest.faults.catalogue import FaultInstance


class FaultBus:
    """Same interface as the port it wraps (send, poll, shutdown, threaded)."""

    def __init__(
        self,
        inner: BusPort,
        codec: Codec,
        faults: list[FaultInstance],
        rngs: Callable[[FaultInstance], np.random.Generator],
    ) -> None:
        self.inner, self.codec = inner, codec
        self.by_id: dict[int, list[FaultInstance]] = {}
        for f in faults:
            self.by_id.setdefault(codec.frame(f.target).frame_id, []).append(f)
        self.rngs = rngs  # fault -> numpy Generator
        self.frozen: dict[int, int] = {}  # fault index -> the counter it froze at
        self._pending: list[tuple[float, int, can.Message]] = []
        self._seq = itertools.count()
        self.dropped: list[tuple[float, int]] = []  # (timestamp, frame id) of each lost frame
        self.delayed = 0

    @property
    def threaded(self) -> bool:
        return self.inner.threaded

    def send(self, msg: can.Message) -> bool:
        """True: sent, lost by the fault or held back for its delay (what the fault does
        is the frame's fate, not the bus's); False: the bus did not take it."""
        now = msg.timestamp
        self._release(now)
        delay = 0.0
        for f in self.by_id.get(msg.arbitration_id, ()):
            if not f.active(now):
                continue
            name = f.spec.name
            if name == "timeout" or (
                name == "frame_loss" and self.rngs(f).random() < f.params["probability"]
            ):
                self.dropped.append((now, msg.arbitration_id))
                return True
            if name == "delay":
                jitter = f.params["jitter_ms"] * float(self.rngs(f).random())
                delay += 1e-3 * (f.params["delay_ms"] + jitter)
            else:
                msg = self._corrupt(msg, f)
        if delay > 0.0:
            self.delayed += 1
            heapq.heappush(self._pending, (now + delay, next(self._seq), msg))
            return True
        return self.inner.send(msg)

    def _corrupt(self, msg: can.Message, f: FaultInstance) -> can.Message:
        data = bytearray(msg.data)
        if f.spec.name == "frozen_counter":
            # E2E profile 2: the counter in the low nibble of byte 1, the CRC over the rest,
            # recomputed so that only the counter is wrong
            frozen = self.frozen.setdefault(f.index, data[1] & 0x0F)
            data[1] = (data[1] & 0xF0) | frozen
            data[0] = profile2_crc(data, self.codec.by_id[msg.arbitration_id].data_id(data))
        elif f.spec.name == "wrong_crc":
            data[0] ^= 0xFF
        elif f.spec.name == "wrong_length":
            data = data[:-1]
        return _message(msg, data, msg.timestamp)

    def _release(self, now: float) -> None:
        while self._pending and self._pending[0][0] <= now + 1e-12:
            due, _, msg = heapq.heappop(self._pending)
            # on the bus when it is released: a new message (a sent one is never changed)
            self.inner.send(_message(msg, bytes(msg.data), due))

    @property
    def batched(self) -> bool:
        return False  # each frame with its own faults

    def send_all(self, msgs: Sequence[can.Message]) -> Sequence[can.Message]:
        return [m for m in msgs if self.send(m)]

    def poll(self) -> can.Message | None:
        return self.inner.poll()

    def drain(self) -> list[can.Message]:
        return self.inner.drain()

    def shutdown(self) -> None:
        self.inner.shutdown()


def _message(msg: can.Message, data: bytes | bytearray, timestamp: float) -> can.Message:
    """The frame with this payload and time, the rest as it was."""
    return can.Message(
        arbitration_id=msg.arbitration_id,
        data=data,
        is_extended_id=msg.is_extended_id,
        timestamp=timestamp,
        is_rx=msg.is_rx,
    )
