"""The DBC contract (``reference/gearbox.dbc``) and a fast codec with E2E protection.

Every frame carries an AUTOSAR E2E profile-2 header: the CRC in byte 0 and a 4-bit alive
counter in the low nibble of byte 1. As profile 2 specifies, the CRC (CRC8-AUTOSAR over
bytes 1.. and a data ID) takes its data ID from the frame's 16-entry DataIDList, indexed by
the counter: the DBC attribute ``GbtestE2EDataIDList``, 16 comma-separated numbers 0-255.
Signal values are checked against the DBC ranges when a frame is built at a boundary
(``strict``); in the loop they are clamped to the range. cantools parses the DBC; each frame
is compiled from its objects once (``gbtest.can.layout``) and encoded and decoded by that,
bit-equal to cantools and without its per-call overhead.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import cantools

from gbtest.can.layout import CRC8, E2E_SIGNALS, Layout
from gbtest.errors import InputError
from gbtest.memo import Memo, depends_on, memo
from gbtest.paths import shown

DATA_ID_LIST = "GbtestE2EDataIDList"  # the DBC attribute of a frame's DataIDList


def profile2_crc(payload: bytes | bytearray, data_id: int) -> int:
    """AUTOSAR E2E profile 2: CRC-8/AUTOSAR (poly 0x2F) over bytes 1.. and the data ID.

    The same as ``cantools.autosar.end_to_end.compute_profile2_crc`` (a test holds them
    equal), table-driven; a frame's ``Layout`` has it unrolled for the loop."""
    crc = 0xFF
    for byte in payload[1:]:
        crc = CRC8[crc ^ byte]
    crc = CRC8[crc ^ data_id]
    return crc ^ 0xFF


@dataclass
class Frame:
    """One message of the DBC, compiled to encode and decode (``layout``: ``pack``,
    ``unpack``, ``crc``, and ``packer``/``unpacker`` for a caller's own order)."""

    name: str
    frame_id: int
    length: int
    cycle_s: float  # from GenMsgCycleTime
    data_ids: tuple[int, ...]  # the DataIDList: the data ID of each alive-counter value
    senders: list[str]
    message: cantools.database.can.Message
    limits: dict[str, tuple[float, float]] = field(default_factory=dict)
    layout: Layout = field(init=False, repr=False)

    zeros: dict[str, float] = field(init=False, repr=False)  # each signal 0 (Codec.zeros)

    def __post_init__(self) -> None:
        self.layout = Layout(self.message, self.data_ids, self.limits)
        self.zeros = dict.fromkeys(self.layout.names, 0.0)

    def data_id(self, payload: bytes | bytearray) -> int:
        """The data ID a payload's CRC covers: its counter's entry of the DataIDList."""
        return self.data_ids[payload[1] & 0x0F]

    @property
    def signals(self) -> list[str]:
        return list(self.layout.names)


@dataclass(slots=True)
class Decoded:
    name: str
    signals: dict[str, float]
    counter: int
    crc_ok: bool


class Codec:
    """Encode and decode the frames of a DBC, with alive counter and CRC."""

    def __init__(self, path: str | Path) -> None:
        path = Path(path)
        self.file = str(shown(path))
        try:
            db = cantools.database.load_file(str(path), strict=True)
        except FileNotFoundError:
            raise InputError(self.file, "", "no such DBC file") from None
        except Exception as exc:  # cantools raises parser errors of several kinds
            raise InputError(self.file, "", f"not a valid DBC: {exc}") from None
        if not isinstance(db, cantools.database.can.Database):
            raise InputError(self.file, "", "expected a CAN database (DBC)")
        self.by_name: dict[str, Frame] = {}
        self.by_id: dict[int, Frame] = {}
        for msg in db.messages:
            names = {s.name for s in msg.signals}
            if not set(E2E_SIGNALS) <= names:
                raise InputError(
                    self.file, msg.name, "every frame needs the signals CRC and AliveCounter"
                )
            crc, counter = msg.get_signal_by_name("CRC"), msg.get_signal_by_name("AliveCounter")
            if (crc.start, crc.length, counter.start, counter.length) != (0, 8, 8, 4):
                raise InputError(
                    self.file, msg.name, "E2E profile 2 needs CRC at bits 0-7, AliveCounter at 8-11"
                )
            if not msg.cycle_time:
                raise InputError(self.file, msg.name, "missing GenMsgCycleTime")
            attr = msg.dbc.attributes.get(DATA_ID_LIST) if msg.dbc else None
            frame = Frame(
                msg.name,
                msg.frame_id,
                msg.length,
                msg.cycle_time / 1000.0,
                self._data_ids(msg.name, attr.value if attr is not None else None),
                list(msg.senders),
                msg,
                {s.name: (float(s.minimum), float(s.maximum)) for s in msg.signals
                 if s.minimum is not None and s.maximum is not None},
            )  # fmt: skip
            self.by_name[msg.name] = frame
            self.by_id[msg.frame_id] = frame

    def _data_ids(self, frame: str, value: object) -> tuple[int, ...]:
        """A frame's DataIDList from its DBC attribute: 16 numbers 0-255."""
        try:
            ids = tuple(int(v) for v in str(value).split(",")) if value else ()
        except ValueError:
            ids = ()
        if len(ids) != 16 or not all(0 <= i <= 255 for i in ids):
            raise InputError(self.file, f"{frame}.{DATA_ID_LIST}", "expected the E2E profile 2 "
                             "DataIDList: 16 comma-separated data IDs 0-255")  # fmt: skip
        return ids

    def frame(self, name: str) -> Frame:
        try:
            return self.by_name[name]
        except KeyError:
            raise InputError(self.file, name, "no such frame in the DBC") from None

    def zeros(self, name: str) -> dict[str, float]:
        """A new dict of the frame's signals, each 0 (from one made once)."""
        return self.frame(name).zeros.copy()

    def sent_by(self, node: str) -> list[Frame]:
        return [f for f in self.by_name.values() if node in f.senders]

    def encode(
        self, name: str, values: Mapping[str, float], counter: int, strict: bool = False
    ) -> bytes:
        """The frame's payload with the alive counter and its CRC; the values clamped to
        their DBC ranges, or with ``strict`` refused outside them (and, as cantools refuses
        them, signals the frame does not have)."""
        fr = self.by_name[name]
        if strict:
            for key, v in values.items():
                lo, hi = fr.limits.get(key, (-float("inf"), float("inf")))
                if not lo <= v <= hi:
                    raise InputError(
                        self.file, f"{name}.{key}", f"{v:g} is outside [{lo:g}, {hi:g}]"
                    )
            fr.message.assert_signals_encodable({**values, "CRC": 0, "AliveCounter": 0}, True)
        return fr.layout.pack_map(values, counter)

    def decode(self, frame_id: int, payload: bytes | bytearray) -> Decoded | None:
        """None for a frame the DBC does not know."""
        fr = self.by_id.get(frame_id)
        if fr is None:
            return None
        if len(payload) != fr.length:
            return Decoded(fr.name, {}, -1, False)
        lay = fr.layout
        return Decoded(fr.name, lay.unpack_map(payload), payload[1] & 0x0F,
                       lay.crc(payload) == payload[0])  # fmt: skip


_CODECS: Memo[Codec] = memo("codec")


def load_codec(path: str | Path) -> Codec:
    """The codec of a DBC file, parsed and compiled once per content (``gbtest.memo``: a
    sweep's variants share their gearbox's DBC) and shared: nothing writes into a codec."""
    path = Path(path)
    return _CODECS.get((str(path.resolve()), str(shown(path))), lambda: _codec(path))


def _codec(path: Path) -> Codec:
    depends_on(path)
    return Codec(path)


@dataclass
class E2EReceiver:
    """Receive side of one frame: counter continuity and CRC, with error counts."""

    max_delta: int = 1  # counter increments accepted (1: no frame may be lost)
    last: int | None = None
    crc_errors: int = 0
    counter_errors: int = 0
    consecutive_errors: int = 0

    def check(self, d: Decoded) -> bool:
        return self.check_frame(d.crc_ok, d.counter)

    def check_frame(self, crc_ok: bool, counter: int) -> bool:
        """``check`` of a frame whose CRC was checked and counter read by the caller."""
        ok = crc_ok
        if not ok:
            self.crc_errors += 1
        elif self.last is not None:
            delta = (counter - self.last) % 16
            if not 1 <= delta <= self.max_delta:
                ok = False
                self.counter_errors += 1
        if crc_ok:
            self.last = counter
        self.consecutive_errors = 0 if ok else self.consecutive_errors + 1
        return ok


# EGS_STATUS gear codes: a forward gear is its number, N and R have codes of their own
GEAR_CODES = {"N": 0, "R": 14}
UNKNOWN_GEAR = 15


def gear_code(gear: str) -> int:
    """A gear's code on EGS_STATUS (15: none the codes know)."""
    if gear.isdigit() and 0 < int(gear) < GEAR_CODES["R"]:
        return int(gear)
    return GEAR_CODES.get(gear, UNKNOWN_GEAR)


_GEAR_OF_CODE = {c: g for g, c in GEAR_CODES.items()}


def gear_of_code(code: int) -> str:
    """The gear an EGS_STATUS code stands for ("?" for none)."""
    if code in _GEAR_OF_CODE:
        return _GEAR_OF_CODE[code]
    return str(code) if 0 < code < GEAR_CODES["R"] else "?"
