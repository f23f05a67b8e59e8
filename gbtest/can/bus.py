"""Bus profiles: ``INTERFACE:CHANNEL`` (``virtual:gbtest``, ``socketcan:vcan0``,
``serial:/dev/pts/3``, ``pcan:PCAN_USBBUS1``, ...), opened with python-can.

gbtest passes the interface and channel explicitly (``ignore_config``) when they are given,
so that a run does not depend on a user's ``~/.canrc``; with ``--bus config`` python-can's own
configuration (files, ``CAN_INTERFACE``/``CAN_CHANNEL``) decides.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import can

from gbtest.errors import GbtestError, InputError
from gbtest.schema import read_toml

DEFAULT_BUS = "virtual:gbtest"


class BusUnavailable(GbtestError):
    """The bus cannot be opened or has gone (exit code 3: infrastructure)."""

    exit_code = 3


@dataclass(frozen=True)
class BusSpec:
    interface: str  # python-can interface name, or "config"
    channel: str
    bitrate: int | None = None

    def __str__(self) -> str:
        return f"{self.interface}:{self.channel}" if self.channel else self.interface

    @property
    def lock_step(self) -> bool:
        """Only the in-process virtual bus can run on simulated time."""
        return self.interface == "virtual"


def parse_bus(text: str, bitrate: int | None = None, where: str = "--bus") -> BusSpec:
    if text == "config":
        return BusSpec("config", "", bitrate)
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

    kwargs: dict[str, Any] = dict(extra)  # options of the interface's own, passed through
    if spec.bitrate is not None:
        kwargs["bitrate"] = spec.bitrate
    if spec.interface == "virtual":
        kwargs.setdefault("preserve_timestamps", True)
    try:
        if spec.interface == "config":
            return can.Bus(**kwargs)
        return can.Bus(interface=spec.interface, channel=spec.channel, ignore_config=True, **kwargs)
    except (OSError, ValueError, ImportError, NotImplementedError, can.CanError) as exc:
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise BusUnavailable(f"bus {spec}: cannot be opened: {reason}") from None


class Port:
    """A bus with a receive that never blocks: read directly on the in-process virtual bus,
    through python-can's reader thread (Notifier) on every other interface, whose own receive
    may wait for its channel timeout (the serial interface does)."""

    def __init__(self, bus: can.BusABC, threaded: bool) -> None:

        self.bus = bus
        self.reader: can.BufferedReader | None = None
        self.notifier: can.Notifier | None = None
        if threaded:
            self.reader = can.BufferedReader()
            self.notifier = can.Notifier(bus, [self.reader], timeout=0.05)

    def send(self, msg: can.Message) -> None:

        try:
            self.bus.send(msg)
        except (OSError, can.CanError) as exc:
            raise BusUnavailable(f"bus: cannot send: {exc}") from None

    def poll(self) -> can.Message | None:
        if self.reader is not None:
            return self.reader.get_message(0.0)
        return self.bus.recv(0.0)

    def shutdown(self) -> None:
        if self.notifier is not None:
            self.notifier.stop()
        self.bus.shutdown()


class BusPort(Protocol):
    """A ``Port`` or a wrapper around one (``RecordingPort``, ``FaultBus``)."""

    @property
    def reader(self) -> can.BufferedReader | None: ...  # None: polled in place

    def send(self, msg: can.Message) -> None: ...

    def poll(self) -> can.Message | None: ...

    def shutdown(self) -> None: ...


def open_port(spec: BusSpec) -> Port:
    return Port(open_bus(spec), threaded=not spec.lock_step)


def bus_from_config(path: str) -> BusSpec:
    """The ``[bus]`` table of a gbtest config file: interface, channel, bitrate."""

    data = read_toml(Path(path), None)
    table = data.get("bus")
    if not isinstance(table, dict):
        raise InputError(path, "bus", "expected a [bus] table with interface and channel")
    extra = set(table) - {"interface", "channel", "bitrate"}
    if extra:
        raise InputError(
            path, f"bus.{sorted(extra)[0]}", "unknown field; expected interface, channel, bitrate"
        )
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
    return BusSpec(interface, channel or "", bitrate)
