"""Bus profiles: ``INTERFACE:CHANNEL`` (``virtual:gbtest``, ``socketcan:vcan0``,
``serial:/dev/pts/3``, ``pcan:PCAN_USBBUS1``, ...), opened with python-can; and
``lockstep:CHANNEL``, gbtest's in-process bus that passes messages without copying them
(``gbtest.can.lockstep``), which the lock-step loop runs on.

gbtest passes the interface and channel explicitly (``ignore_config``) when they are given,
so that a run does not depend on a user's ``~/.canrc``; with ``--bus config`` python-can's own
configuration (files, ``CAN_INTERFACE``/``CAN_CHANNEL``) decides, with ``config:SECTION``
that section of its configuration file. A ``[bus]`` table's keys other than interface,
channel and bitrate go to ``can.Bus`` as they are: the options an interface has of its own
(Vector's ``app_name``, CAN FD's ``fd`` and ``data_bitrate``, ...).
"""

from __future__ import annotations

import collections
import difflib
import struct
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, cast

import can

from gbtest.can.lockstep import LockStepBus
from gbtest.errors import GbtestError, InputError
from gbtest.schema import read_toml

DEFAULT_BUS = "virtual:gbtest"
LOCK_STEP = "lockstep"  # the interface name of gbtest's own in-process bus
IN_PROCESS = ("virtual", LOCK_STEP)  # the buses that can run on simulated time


class BusUnavailable(GbtestError):
    """The bus cannot be opened or has gone (exit code 3: infrastructure)."""

    exit_code = 3


Option = str | int | float | bool  # what a [bus] table may pass to can.Bus


@dataclass(frozen=True)
class BusSpec:
    interface: str  # python-can interface name, or "config"
    channel: str  # with "config": the section of python-can's configuration ("" default)
    bitrate: int | None = None
    options: tuple[tuple[str, Option], ...] = ()  # passed to can.Bus as they are

    def __str__(self) -> str:
        return f"{self.interface}:{self.channel}" if self.channel else self.interface

    @property
    def lock_step(self) -> bool:
        """Only an in-process bus (python-can's virtual, gbtest's lockstep) can run on
        simulated time."""
        return self.interface in IN_PROCESS


def parse_bus(text: str, bitrate: int | None = None, where: str = "--bus") -> BusSpec:
    if text == "config":
        return BusSpec("config", "", bitrate)
    if text.startswith("config:"):  # a section of python-can's configuration file
        return BusSpec("config", text.partition(":")[2], bitrate)
    interface, sep, channel = text.partition(":")
    if not sep or not interface or not channel:
        raise InputError(
            "",
            where,
            f"expected INTERFACE:CHANNEL (e.g. virtual:gbtest, socketcan:vcan0), got {text!r}",
        )
    if bitrate is not None and bitrate <= 0:
        raise InputError("", "--bitrate", f"expected a bit rate > 0, got {bitrate}")
    return BusSpec(interface, channel, bitrate)


def open_bus(spec: BusSpec, **extra: Any) -> can.BusABC:
    """A python-can bus for the profile; a one-line BusUnavailable if it cannot be opened."""

    # options of the interface's own, passed through
    kwargs: dict[str, Any] = {**dict(spec.options), **extra}
    if spec.bitrate is not None:
        kwargs["bitrate"] = spec.bitrate
    if spec.interface == "virtual":
        kwargs.setdefault("preserve_timestamps", True)
    try:
        if spec.interface == LOCK_STEP:  # gbtest's own: python-can does not know its name
            return LockStepBus(channel=spec.channel, **kwargs)
        if spec.interface == "config":
            return can.Bus(config_context=spec.channel or None, **kwargs)
        return can.Bus(interface=spec.interface, channel=spec.channel, ignore_config=True, **kwargs)
    except (OSError, ValueError, ImportError, NotImplementedError, can.CanError) as exc:
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise BusUnavailable(f"bus {spec}: cannot be opened: {reason}") from None


SEND_TIMEOUT_S = 0.002  # the longest a send may hold the loop up (the serial interface's write)
READ_TIMEOUT_S = 0.05  # the reader thread's wait for a frame: how soon it sees a stop
# Unparseable frames in a row that a reader passes over: a node that dies in the middle of a
# write leaves a torn frame on a serial line (then silence, for the watchdog), and the reader
# may take a frame or two more to find the start of the next; a link that only ever delivers
# garbage fails the reader at the next.
GARBLED_PASSED = 3


class Port:
    """A bus whose send and receive never block the loop.

    Receive: read directly on an in-process bus (virtual, lockstep); on every other interface
    through a reader thread of its own, whose receive may wait for its channel timeout (the
    serial interface does). A reader that fails (the port gone, bytes python-can cannot parse
    frame after frame) stops and says why at the next ``poll``: an infrastructure error, not a
    silent controller. On a serial line a torn frame (``GARBLED_PASSED`` in a row at most)
    is counted in ``garbled`` and passed over.

    Send: a frame that cannot go out within SEND_TIMEOUT_S (a node that stopped reading its
    serial port, a full socketcan queue) is counted in ``unsent`` and dropped, so that the
    loop goes on and its watchdog can end the run."""

    def __init__(self, bus: can.BusABC, threaded: bool, name: str = "") -> None:
        self.bus = bus
        self.name = name or str(bus.channel_info)
        self.threaded = threaded
        self.unsent = 0
        self.unsent_since: float | None = None  # perf_counter of the first of the unsent in a row
        self.garbled = 0  # frames the reader could not parse and passed over
        self._frames: collections.deque[can.Message] = collections.deque()
        self._stop = threading.Event()
        self.failure: str | None = None  # why the reader stopped
        self._thread: threading.Thread | None = None
        ser = getattr(bus, "_ser", None)  # python-can's serial interface: pyserial's port
        self._serial = ser is not None  # a line that a dying node can leave a torn frame on
        if ser is not None:
            # python-can's serial send ignores its timeout and pyserial's write blocks
            # without one: a node that stops reading would hold the loop forever
            ser.write_timeout = SEND_TIMEOUT_S
            # a node already sending when the port opens has left the tail of a frame in
            # the line's buffer: read from the next frame on, not from the middle of one
            ser.reset_input_buffer()
        if threaded:
            self._thread = threading.Thread(target=self._read, name=f"gbtest-rx {self.name}")
            self._thread.daemon = True
            self._thread.start()

    def _read(self) -> None:
        in_a_row = 0  # unparseable frames since the last good one
        while not self._stop.is_set():
            try:
                msg = self.bus.recv(READ_TIMEOUT_S)
            except Exception as exc:  # whatever the interface raises, the reader is gone
                if self._serial and _garbled(exc) and in_a_row < GARBLED_PASSED:
                    in_a_row += 1
                    self.garbled += 1
                    continue
                reason = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
                self.failure = f"{type(exc).__name__}: {reason}" if reason else type(exc).__name__
                return
            if msg is not None:
                in_a_row = 0
                self._frames.append(msg)

    @property
    def batched(self) -> bool:
        """``send_all`` hands the frames over in one call (gbtest's lock-step bus, polled in
        place): all of them go out, or none."""
        return not self.threaded and isinstance(self.bus, LockStepBus)

    def send(self, msg: can.Message) -> bool:
        """Put the frame on the bus; False if the bus did not take it in time."""
        try:
            if self.threaded:
                self.bus.send(msg, timeout=SEND_TIMEOUT_S)
            else:  # an in-process bus: a queue that takes every frame at once
                self.bus.send(msg)
        except (can.CanTimeoutError, can.CanOperationError) as exc:
            if not _not_drained(exc):
                raise BusUnavailable(f"bus {self.name}: cannot send: {exc}") from None
            self.unsent += 1  # not drained: the watchdog decides whether the node is gone
            if self.unsent_since is None:
                self.unsent_since = time.perf_counter()
            return False
        except (OSError, can.CanError) as exc:
            raise BusUnavailable(f"bus {self.name}: cannot send: {exc}") from None
        self.unsent_since = None
        return True

    def send_all(self, msgs: Sequence[can.Message]) -> Sequence[can.Message]:
        """``send`` of each, in order; those the bus took (gbtest's lock-step bus takes
        them all in one call, or none when it is closed; every other bus one by one)."""
        if not self.batched:
            return [m for m in msgs if self.send(m)]
        try:
            cast(LockStepBus, self.bus).send_all(msgs)
        except can.CanError:  # it takes none of them: each fails as its send would
            return [m for m in msgs if self.send(m)]
        self.unsent_since = None
        return msgs

    def poll(self) -> can.Message | None:
        if not self.threaded:
            return self.bus.recv(0.0)
        if self._frames:
            return self._frames.popleft()
        if self.failure is not None:
            raise BusUnavailable(f"bus {self.name}: the receive thread stopped: {self.failure}")
        return None

    def drain(self) -> list[can.Message]:
        """Every frame waiting now, in order: what ``poll`` returns until it returns None."""
        if isinstance(self.bus, LockStepBus):
            return self.bus.drain()  # the lock-step bus hands its queue over in one call
        out = []
        while (msg := self.poll()) is not None:
            out.append(msg)
        return out

    def shutdown(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(2 * READ_TIMEOUT_S + 1.0)
        self.bus.shutdown()


def _garbled(exc: Exception) -> bool:
    """A frame the interface read but could not parse (python-can's serial interface: a wrong
    delimiter, a DLC over 8, a frame cut short), as against a port that is gone."""
    if isinstance(exc, can.CanOperationError):
        return "invalid delimiter" in str(exc)
    return isinstance(exc, (ValueError, TypeError, struct.error))


def _not_drained(exc: Exception) -> bool:
    """A send that failed because nobody drains the bus (a write timeout, socketcan's full
    transmit queue), as against a port or interface that is gone (closed, network down)."""
    return isinstance(exc, can.CanTimeoutError) or "buffer full" in str(exc).lower()


class BusPort(Protocol):
    """A ``Port`` or a wrapper around one (``RecordingPort``, ``FaultBus``)."""

    @property
    def threaded(self) -> bool: ...  # read by a thread (False: polled in place)

    def send(self, msg: can.Message) -> bool: ...  # False: the bus did not take it

    def send_all(self, msgs: Sequence[can.Message]) -> Sequence[can.Message]: ...  # those taken

    @property
    def batched(self) -> bool: ...  # send_all takes all or none (else: one by one)

    def poll(self) -> can.Message | None: ...

    def drain(self) -> list[can.Message]: ...  # every frame waiting now, in order

    def shutdown(self) -> None: ...


def open_port(spec: BusSpec) -> Port:
    return Port(open_bus(spec), threaded=not spec.lock_step, name=str(spec))


OWN = ("interface", "channel", "bitrate")  # what gbtest reads of a [bus] table itself


def bus_from_config(path: str) -> BusSpec:
    """The ``[bus]`` table of a gbtest config file: interface, channel, bitrate, and any
    other key for ``can.Bus`` (a near miss of the three is a typo, not an option)."""

    data = read_toml(Path(path), None)
    table = data.get("bus")
    if not isinstance(table, dict):
        raise InputError(path, "bus", "expected a [bus] table with interface and channel")
    options: list[tuple[str, Option]] = []
    for key in sorted(set(table) - set(OWN)):
        near = difflib.get_close_matches(key, OWN, n=1, cutoff=0.8)
        if near:
            raise InputError(path, f"bus.{key}", f"unknown field; did you mean {near[0]}?")
        value = table[key]
        if not isinstance(value, str | int | float | bool):
            raise InputError(path, f"bus.{key}", "expected a string, number or true/false "
                             "(passed to python-can's can.Bus)")  # fmt: skip
        options.append((key, value))
    interface, channel = table.get("interface"), table.get("channel")
    if not isinstance(interface, str) or not interface:
        raise InputError(path, "bus.interface", "expected a python-can interface name")
    if interface != "config" and (not isinstance(channel, str) or not channel):
        raise InputError(path, "bus.channel", "expected the channel (e.g. can0, vcan0)")
    bitrate = table.get("bitrate")
    if bitrate is not None and (
        isinstance(bitrate, bool) or not isinstance(bitrate, int) or bitrate <= 0
    ):
        raise InputError(path, "bus.bitrate", "expected a bit rate > 0 (bit/s)")
    return BusSpec(interface, channel or "", bitrate, tuple(options))
