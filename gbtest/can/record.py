"""Recording the harness's side of the bus: every frame it puts on the bus and every frame it
reads back, as python-can messages, for the run's CAN log (BLF, read by python-can and the
usual bus tools)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import can

from gbtest.can.bus import BusPort


class RecordingPort:
    """Same interface as the port it wraps (send, poll, shutdown, threaded).

    A message is recorded as it is, not copied, when its ``is_rx`` already says which way it
    went (the I/O unit makes its frames with ``is_rx=False``, a python-can message is
    received by default); else the record is a copy that says it. The message itself is never
    changed: on the lock-step bus it is the sender's and the receiver's too."""

    def __init__(self, inner: BusPort) -> None:
        self.inner = inner
        self.messages: list[can.Message] = []

    @property
    def threaded(self) -> bool:
        return self.inner.threaded

    def send(self, msg: can.Message) -> bool:
        if not self.inner.send(msg):
            return False  # the log shows what was on the bus, not what was meant for it
        self.messages.append(msg if not msg.is_rx else with_direction(msg, rx=False))
        return True

    @property
    def batched(self) -> bool:
        return self.inner.batched

    def send_all(self, msgs: Sequence[can.Message]) -> Sequence[can.Message]:
        if not self.inner.batched:  # one by one: a send that fails leaves those before logged
            return [m for m in msgs if self.send(m)]
        taken = self.inner.send_all(msgs)
        record = self.messages.append
        for msg in taken:
            record(msg if not msg.is_rx else with_direction(msg, rx=False))
        return taken

    def poll(self) -> can.Message | None:
        msg = self.inner.poll()
        if msg is not None:
            self.messages.append(msg if msg.is_rx else with_direction(msg, rx=True))
        return msg

    def drain(self) -> list[can.Message]:
        msgs = self.inner.drain()
        record = self.messages.append
        for msg in msgs:
            record(msg if msg.is_rx else with_direction(msg, rx=True))
        return msgs

    def shutdown(self) -> None:
        self.inner.shutdown()


def copied(msg: can.Message, **changed: Any) -> can.Message:
    """A new message with the fields of ``msg`` but those ``changed``: frames are shared
    between the sender, the bus and the log, and none of them may change another's."""
    fields: dict[str, Any] = {
        "timestamp": msg.timestamp, "arbitration_id": msg.arbitration_id,
        "data": bytes(msg.data), "is_extended_id": msg.is_extended_id,
        "is_remote_frame": msg.is_remote_frame, "is_error_frame": msg.is_error_frame,
        "channel": msg.channel, "dlc": msg.dlc, "is_fd": msg.is_fd, "is_rx": msg.is_rx,
        "bitrate_switch": msg.bitrate_switch,
        "error_state_indicator": msg.error_state_indicator,
    }  # fmt: skip
    return can.Message(**(fields | changed))


def with_direction(msg: can.Message, rx: bool) -> can.Message:
    """A copy of the message, received (``rx``) or sent."""
    return copied(msg, is_rx=rx)


# A log's formats by the name --can-log takes
CAN_LOG_FORMATS: dict[str, tuple[str, ...]] = {"blf": ("blf",), "asc": ("asc",),
                                               "mf4": ("mf4",), "both": ("blf", "asc"),
                                               "all": ("blf", "asc", "mf4")}  # fmt: skip
# python-can's writers (its MF4 writer is asammdf's: a bus log as an MDF 4 measurement)
WRITERS = {"blf": can.BLFWriter, "asc": can.ASCWriter, "mf4": can.MF4Writer}
ABSOLUTE_AFTER = 1e8  # s: a timestamp past this (1973) is already an epoch time


def on_one_bus(messages: list[can.Message], start: float) -> list[can.Message]:
    """The messages as the bus tools show one bus: every frame on the bus's one channel
    (the log's first), whichever side of the harness sent it, and at absolute times. The
    loop stamps frames with simulated time, which ``start`` (the epoch time of t = 0)
    makes absolute; a frame a real interface stamped keeps its epoch time. In time order."""
    out = []
    for msg in sorted(messages, key=lambda m: m.timestamp):
        ts = msg.timestamp if msg.timestamp > ABSOLUTE_AFTER else start + msg.timestamp
        out.append(copied(msg, timestamp=ts, channel=0))
    return out


def write_logs(
    stem: Path, messages: list[can.Message], start: float, formats: tuple[str, ...] = ("blf",)
) -> dict[str, Path]:
    """The messages as a CAN log in each format (``stem`` with its suffix), one bus at
    absolute times (``on_one_bus``); {format: path}."""
    stem.parent.mkdir(parents=True, exist_ok=True)
    frames = on_one_bus(messages, start)
    out = {}
    for fmt in formats:
        path = stem.with_suffix(f".{fmt}")
        with WRITERS[fmt](str(path)) as log:
            for msg in frames:
                log.on_message_received(msg)
        out[fmt] = path
    return out
