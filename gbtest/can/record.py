"""Recording the harness's side of the bus: every frame it puts on the bus and every frame it
reads back, as python-can messages, for the run's CAN log (BLF, read by python-can and the
usual bus tools)."""

from __future__ import annotations

from pathlib import Path

import can

from gbtest.can.bus import BusPort


class RecordingPort:
    """Same interface as the port it wraps (send, poll, shutdown, threaded)."""

    def __init__(self, inner: BusPort) -> None:
        self.inner = inner
        self.messages: list[can.Message] = []

    @property
    def threaded(self) -> bool:
        return self.inner.threaded

    def send(self, msg: can.Message) -> bool:
        if not self.inner.send(msg):
            return False  # the log shows what was on the bus, not what was meant for it
        msg.is_rx = False  # sent by the harness (python-can marks new messages received)
        self.messages.append(msg)
        return True

    def poll(self) -> can.Message | None:
        msg = self.inner.poll()
        if msg is not None:
            msg.is_rx = True
            self.messages.append(msg)
        return msg

    def shutdown(self) -> None:
        self.inner.shutdown()


def write_log(path: Path, messages: list[can.Message]) -> Path:
    """The messages as a BLF file, in time order."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with can.BLFWriter(str(path)) as log:
        for msg in sorted(messages, key=lambda m: m.timestamp):
            log.on_message_received(msg)
    return path
