"""An in-process bus for the lock-step loop (``lockstep:CHANNEL``): python-can's ``BusABC``
whose send hands the very message to every other bus on its channel.

python-can's ``virtual`` interface deep-copies each message for each receiver (and restamps
its channel and direction), which cost the lock-step loop more than its plant. Here nothing
is copied, so a message is shared by its sender and its receivers: gbtest treats a message
as immutable once it is sent (``RecordingPort`` makes a copy where it marks a frame's
direction, ``FaultBus`` makes a new message where it changes one) and so must any other
node on this bus. Timestamps are the sender's (the loop's simulated time), as the virtual
bus keeps them with ``preserve_timestamps``. The ``virtual`` interface stays for whoever
wants python-can's own.
"""

from __future__ import annotations

import collections
import threading
import time
from collections.abc import Sequence
from typing import Any

import can

_channels: dict[str, list[LockStepBus]] = {}
_channels_lock = threading.Lock()


class LockStepBus(can.BusABC):
    """One node's connection to an in-process channel: an unbounded receive queue."""

    def __init__(
        self,
        channel: str = "gbtest",
        receive_own_messages: bool = False,
        can_filters: can.typechecking.CanFilters | None = None,
        **kwargs: Any,
    ) -> None:
        super().__init__(channel=channel, can_filters=can_filters, **kwargs)
        self.channel_id = channel
        self.channel_info = f"lock-step bus channel {channel}"
        self.receive_own_messages = receive_own_messages
        self._queue: collections.deque[can.Message] = collections.deque()
        self._arrived = threading.Condition()  # only a receive that waits needs it
        self._waiting = 0
        self._open = True
        with _channels_lock:
            self._peers = _channels.setdefault(channel, [])
            self._peers.append(self)

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        """Onto every other bus's queue (this one's too with ``receive_own_messages``):
        unbounded, so it never waits and ``timeout`` has nothing to do."""
        self.send_all((msg,))

    def send_all(self, msgs: Sequence[can.Message]) -> None:
        """``send`` of each, in order, in one call: a lock-step cycle's frames go out
        together, and a call per frame through the ports cost more than the queueing."""
        if not self._open:
            raise can.CanOperationError("Cannot operate on a closed bus")
        for bus in self._peers:
            if bus is not self or self.receive_own_messages:
                bus._queue.extend(msgs)
                if bus._waiting:
                    with bus._arrived:
                        bus._arrived.notify_all()

    def recv(self, timeout: float | None = None) -> can.Message | None:
        # the loop polls with timeout 0 and no filters: a pop, or none; the rest as BusABC
        if self._filters is None and self._open:
            if self._queue:
                return self._queue.popleft()
            if timeout is not None and timeout <= 0.0:
                return None
        return super().recv(timeout)

    def drain(self) -> list[can.Message]:
        """Every message queued now, in order (what receives with timeout 0 would return
        until the first None), taken in one call: the loop reads its frames so."""
        if self._filters is not None or not self._open:
            out = []
            while (msg := self.recv(0.0)) is not None:
                out.append(msg)
            return out
        q = self._queue
        # as many as are queued now: a sender on another thread only appends at the right
        return [q.popleft() for _ in range(len(q))]

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        """The next message the filters pass (those they do not are dropped, however many
        are queued before it, even with timeout 0), waiting up to ``timeout`` for one."""
        if not self._open:
            raise can.CanOperationError("Cannot operate on a closed bus")
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            while self._queue:
                msg = self._queue.popleft()
                if self._filters is None or self._matches_filters(msg):
                    return msg, True
            left = None if deadline is None else deadline - time.monotonic()
            if left is not None and left <= 0.0:
                return None, True
            with self._arrived:
                self._waiting += 1
                try:
                    self._arrived.wait_for(lambda: bool(self._queue), left)
                finally:
                    self._waiting -= 1

    def shutdown(self) -> None:
        super().shutdown()
        if self._open:
            self._open = False
            with _channels_lock:
                self._peers.remove(self)
                if not self._peers:
                    del _channels[self.channel_id]
