"""A DBC frame compiled once into straight-line pack and unpack functions.

cantools parses the DBC; this module reads its database objects (each signal's bit position,
byte order, length, signedness, scale and offset, the frame's E2E data IDs) into a table, and
turns the table into Python source per frame: the shifts, masks and scales as constants, no
loop, no per-call dispatch. Encoding and decoding an 8-byte frame costs about a quarter of
cantools' ``encode``/``decode`` that way (a loop over a shift/mask table costs about half,
numpy's per-call overhead makes it slower than cantools: ``benchmarks/can_codec.py``). A test
holds the results bit-equal to cantools over every frame of the project's DBC.

The arithmetic is cantools' own, written out per conversion: ``round((v - offset) / scale)``
to a raw value, ``raw * scale + offset`` back, with the very scale and offset objects
cantools holds (an int stays an int), so the floats agree to the bit. A frame cantools would
encode through a multiplexer or as a container is not compiled: it keeps cantools' encode
and decode (``compiled`` is False).

Every frame carries the AUTOSAR E2E profile-2 header (``gbtest.can.dbc``): the CRC in byte 0,
the alive counter in the low nibble of byte 1; pack sets both, ``crc`` computes what byte 0
should hold.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any, cast

import cantools
from cantools.database.conversion import (
    IdentityConversion,
    LinearConversion,
    LinearIntegerConversion,
    NamedSignalConversion,
)

E2E_SIGNALS = ("CRC", "AliveCounter")

PackFn = Callable[[Sequence[float], int], bytes]  # (values in an order, counter) -> payload
PackMapFn = Callable[[Mapping[str, float], int], bytes]
UnpackFn = Callable[[bytes | bytearray], tuple[float, ...]]  # payload -> values in an order
UnpackMapFn = Callable[[bytes | bytearray], dict[str, float]]
CrcFn = Callable[[bytes | bytearray], int]  # payload -> the CRC its byte 0 should hold


def crc8_table() -> tuple[int, ...]:
    """CRC-8/AUTOSAR (poly 0x2F) one byte at a time."""
    table = []
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = ((crc << 1) ^ 0x2F) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
        table.append(crc)
    return tuple(table)


CRC8 = crc8_table()


@dataclass(frozen=True)
class Bits:
    """Where one signal sits in a frame and how its raw value maps to physical units."""

    name: str
    shift: int  # its least significant bit in the payload read as one integer: little-endian
    # bytes for an Intel signal, big-endian bytes for a Motorola one
    length: int  # bits
    big_endian: bool
    signed: bool  # two's complement
    is_float: bool  # an IEEE 754 float of 32 or 64 bits
    scale: int | float  # cantools' own objects: its arithmetic, to the bit
    offset: int | float
    to_raw: str  # how cantools makes the raw value of the physical one: "identity", "int"
    # (integer scale 1), "linear"; "call": its own method, called
    lo: float  # physical range the loop clamps to (-inf, inf: none)
    hi: float
    checked: bool  # a clamped value can still overflow the bits: check the raw value

    @property
    def mask(self) -> int:
        return (1 << self.length) - 1

    def raw_range(self) -> tuple[int, int]:
        if self.signed:
            return -(1 << (self.length - 1)), (1 << (self.length - 1)) - 1
        return 0, self.mask


def bits_of(sig: cantools.database.can.Signal, length: int, lo: float, hi: float) -> Bits:
    """A signal of a frame of ``length`` bytes, from cantools' object."""
    if sig.byte_order == "big_endian":
        # cantools' start of a Motorola signal is the DBC's: its most significant bit,
        # counted 7..0 in byte 0, 15..8 in byte 1, ...; in the big-endian integer of the
        # payload that bit sits at 8 * (length - 1 - byte) + bit
        msb = 8 * (length - 1 - sig.start // 8) + sig.start % 8
        shift = msb - sig.length + 1
    else:
        shift = sig.start
    if shift < 0 or shift + sig.length > 8 * length:
        raise ValueError(f"signal {sig.name} does not fit in {length} bytes")
    conv = sig.conversion
    if isinstance(conv, NamedSignalConversion):  # choices: the numbers are its inner one's
        conv = getattr(conv, "_conversion", conv)
    if isinstance(conv, IdentityConversion):
        to_raw = "identity"
    elif isinstance(conv, LinearIntegerConversion) and conv.scale == 1:
        to_raw = "int"  # its divmod comes to round(v - offset) when the scale is 1
    elif isinstance(conv, LinearConversion):
        to_raw = "linear"
    else:
        to_raw = "call"
    scale, offset = getattr(conv, "scale", sig.scale), getattr(conv, "offset", sig.offset)
    bits = Bits(sig.name, shift, sig.length, sig.byte_order == "big_endian", sig.is_signed,
                sig.is_float, scale, offset, to_raw, lo, hi, True)  # fmt: skip
    if sig.is_float or not (math.isfinite(lo) and math.isfinite(hi)):
        return bits
    # rounding and scaling are monotonic: a value clamped to [lo, hi] has a raw value between
    # theirs, and no check is needed when both fit in the bits
    rmin, rmax = bits.raw_range()
    ends = [sig.conversion.numeric_scaled_to_raw(v) for v in (lo, hi)]
    fits = all(isinstance(r, int) and rmin <= r <= rmax for r in ends)
    return replace(bits, checked=not fits)


def _overflow(name: str, raw: object, length: int) -> None:
    raise OverflowError(f"{name}: raw value {raw} does not fit in {length} bits")


def _f32_bits(x: float) -> int:
    return cast(int, struct.unpack("<I", struct.pack("<f", x))[0])


def _f64_bits(x: float) -> int:
    return cast(int, struct.unpack("<Q", struct.pack("<d", x))[0])


def _bits_f32(b: int) -> float:
    return cast(float, struct.unpack("<f", struct.pack("<I", b))[0])


def _bits_f64(b: int) -> float:
    return cast(float, struct.unpack("<d", struct.pack("<Q", b))[0])


def _int_zero(x: object) -> bool:
    """The int 0 (not 0.0, not False): an offset whose sum and difference change nothing."""
    return type(x) is int and x == 0


def _const(x: object) -> str:
    """A constant as source: its repr (which reads back as the same int or float)."""
    text = repr(x)
    return f"({text})" if text.startswith("-") else text


class _Source:
    """The source of one frame's functions, and the objects it names."""

    def __init__(self, name: str, length: int, data_ids: Sequence[int]) -> None:
        self.name, self.length = name, length
        self.env: dict[str, Any] = {
            "_T": CRC8, "_ids": tuple(data_ids), "_from": int.from_bytes, "_ovf": _overflow,
            "_f32": _f32_bits, "_f64": _f64_bits, "_b32": _bits_f32, "_b64": _bits_f64,
        }  # fmt: skip

    def pack(
        self, fields: Sequence[Bits], access: Sequence[str], calls: Mapping[str, Any]
    ) -> list[str]:
        """Lines that leave the payload (counter set, CRC 0) in ``acc``; ``access`` reads
        each field's physical value, ``calls`` has cantools' method of a "call" field."""
        lines = ["acc = (counter & 15) << 8"]
        if any(b.big_endian for b in fields):
            lines.append("be = 0")
        for i, (b, get) in enumerate(zip(fields, access, strict=True)):
            lines.append(f"x = {get}")
            if math.isfinite(b.lo):
                lines.append(f"if x < {_const(b.lo)}: x = {_const(b.lo)}")
            if math.isfinite(b.hi):
                lines.append(f"if x > {_const(b.hi)}: x = {_const(b.hi)}")
            off, scale = _const(b.offset), _const(b.scale)
            # x - 0 is x itself, to the bit (-0.0 and NaN too): left out
            shifted = "x" if _int_zero(b.offset) else f"(x - {off})"
            if b.to_raw == "call":
                self.env[f"_raw{i}"] = calls[b.name]
                raw = f"_raw{i}(x)"
            elif b.is_float:
                raw = "x" if b.to_raw == "identity" else f"{shifted} / {scale}"
            elif b.to_raw == "identity":
                raw = "round(x)"
            elif b.to_raw == "int":
                raw = f"round({shifted})"
            else:
                raw = f"round({shifted} / {scale})"
            if b.is_float:
                lines.append(f"r = _f{b.length}({raw})")
            else:
                lines.append(f"r = {raw}")
                if b.checked:
                    rmin, rmax = b.raw_range()
                    lines.append(f"if not {rmin} <= r <= {rmax}: "
                                 f"_ovf({f'{self.name}.{b.name}'!r}, r, {b.length})")  # fmt: skip
            target = "be" if b.big_endian else "acc"
            # in range (clamped, checked or a float's bits): only a negative one needs its mask
            raw = f"(r & {b.mask})" if b.signed and not b.is_float else "r"
            lines.append(f"{target} |= {raw} << {b.shift}")
        n = self.length
        if any(b.big_endian for b in fields):
            lines.append(f"acc |= _from(be.to_bytes({n}, 'big'), 'little')")
        return lines

    def crc(self, payload: str, counter: str) -> list[str]:
        """Lines that leave in ``c`` the profile-2 CRC of ``payload`` (bytes 1.. then the
        data ID of the counter), unrolled over the frame's length."""
        lines = [f"c = _T[255 ^ {payload}[1]]"]
        lines += [f"c = _T[c ^ {payload}[{j}]]" for j in range(2, self.length)]
        lines.append(f"c = _T[c ^ _ids[{counter}]] ^ 255")
        return lines

    def unpack(self, fields: Sequence[Bits]) -> tuple[list[str], list[str]]:
        """Lines that read the payload ``p``, and the expression of each field's value."""
        lines = ["v = _from(p, 'little')"]
        if any(b.big_endian for b in fields):
            lines.append("w = _from(p, 'big')")
        exprs = []
        for b in fields:
            raw = f"(({'w' if b.big_endian else 'v'} >> {b.shift}) & {b.mask})"
            if b.is_float:
                raw = f"_b{b.length}{raw}"
            elif b.signed:
                sign = 1 << (b.length - 1)
                raw = f"(({raw} ^ {sign}) - {sign})"
            if b.to_raw == "identity":
                exprs.append(f"float({raw})")
            elif (not b.is_float and isinstance(b.scale, float) and b.scale > 0.0
                  and _int_zero(b.offset)):  # fmt: skip
                # an integer times a positive float is a float, and + 0 changes no such
                # float (no -0.0 among them; an IEEE signal's may be): both left out
                exprs.append(f"{raw} * {_const(b.scale)}")
            else:  # cantools' raw_to_scaled of every linear conversion
                exprs.append(f"float({raw} * {_const(b.scale)} + {_const(b.offset)})")
        return lines, exprs

    def function(self, name: str, args: str, body: list[str]) -> Any:
        return define(name, args, body, f"<gbtest.can.layout {self.name}.{name}>", self.env)


def define(name: str, args: str, body: Sequence[str], where: str, env: dict[str, Any]) -> Any:
    """The function ``def name(args):`` with these lines, compiled with ``env`` as its
    globals; ``where`` names it in tracebacks (the frame codec's, the EGS's and the I/O
    unit's code written out per frame)."""
    text = f"def {name}({args}):\n" + "".join(f"    {line}\n" for line in body)
    scope: dict[str, Any] = {}
    exec(compile(text, where, "exec"), env, scope)
    return scope[name]


class Layout:
    """One frame's data signals (the E2E header aside) compiled to functions.

    ``pack(values, counter)``: the payload, values in ``names`` order, clamped to each
    signal's range, with the alive counter and its CRC. ``pack_map``: the same from a
    mapping (signals it lacks: KeyError, as cantools; others are ignored). ``unpack``,
    ``unpack_map``: the values back (floats), without looking at the E2E header; ``crc``:
    what byte 0 of a payload should hold. ``packer(order)``, ``unpacker(order)``: the same for
    another order of the signals (``unpacker``: of any subset), compiled for a caller that
    keeps its values in that order."""

    def __init__(
        self,
        message: cantools.database.can.Message,
        data_ids: Sequence[int],
        limits: Mapping[str, tuple[float, float]],
    ) -> None:
        self.message = message
        self.name, self.length = message.name, message.length
        self.names = tuple(s.name for s in message.signals if s.name not in E2E_SIGNALS)
        self.compiled = not (message.is_multiplexed() or message.is_container)
        self._src = _Source(self.name, self.length, data_ids)
        self.crc: CrcFn = self._src.function("crc", "p", [*self._src.crc("p", "p[1] & 15"),
                                                          "return c"])  # fmt: skip
        if not self.compiled:
            self._limits = dict(limits)
            self.pack_map: PackMapFn = self._cantools_pack
            self.unpack_map: UnpackMapFn = self._cantools_unpack
            self.pack = self.packer(self.names)
            self.unpack = self.unpacker(self.names)
            return
        inf = math.inf
        self.fields: dict[str, Bits] = {}
        for s in message.signals:
            if s.name in E2E_SIGNALS:
                continue
            lo, hi = limits.get(s.name, (-inf, inf))
            self.fields[s.name] = bits_of(s, self.length, lo, hi)
        self._calls = {n: message.get_signal_by_name(n).conversion.numeric_scaled_to_raw
                       for n, b in self.fields.items() if b.to_raw == "call"}  # fmt: skip
        self.pack = self.packer(self.names)
        self.pack_map = self._compile_pack([f"values[{n!r}]" for n in self.names], self.names,
                                           "values")  # fmt: skip
        self.unpack = self.unpacker(self.names)
        lines, exprs = self._src.unpack([self.fields[n] for n in self.names])
        pairs = ", ".join(f"{n!r}: {e}" for n, e in zip(self.names, exprs, strict=True))
        self.unpack_map = self._src.function("unpack_map", "p", [*lines, f"return {{{pairs}}}"])

    def _compile_pack(self, access: Sequence[str], order: Sequence[str], arg: str) -> Any:
        body = self._src.pack([self.fields[n] for n in order], access, self._calls)
        n = self.length
        body += [f"b = acc.to_bytes({n}, 'little')", *self._src.crc("b", "counter & 15"),
                 f"return (acc | c).to_bytes({n}, 'little')"]  # fmt: skip
        return self._src.function("pack", f"{arg}, counter", body)

    def packer(self, order: Sequence[str]) -> PackFn:
        """``pack`` for values in this order (every data signal once)."""
        if sorted(order) != sorted(self.names):
            raise ValueError(f"{self.name}: a packer needs each of {', '.join(self.names)} once")
        if not self.compiled:
            return lambda values, counter: self.pack_map(dict(zip(order, values, strict=True)),
                                                         counter)  # fmt: skip
        return cast(PackFn, self._compile_pack([f"v[{i}]" for i in range(len(order))], order, "v"))

    def unpacker(self, order: Sequence[str]) -> UnpackFn:
        """``unpack`` of these signals, in this order."""
        unknown = [n for n in order if n not in self.names]
        if unknown:
            raise ValueError(f"{self.name}: no signal {unknown[0]}")
        if not self.compiled:
            return lambda p: tuple(self.unpack_map(p)[n] for n in order)
        lines, exprs = self._src.unpack([self.fields[n] for n in order])
        tail = ", ".join(exprs) + ("," if len(exprs) == 1 else "")
        return cast(UnpackFn, self._src.function("unpack", "p", [*lines, f"return ({tail})"]))

    # -- what is not compiled: cantools' own encode and decode -----------------------------------
    def _cantools_pack(self, values: Mapping[str, float], counter: int) -> bytes:
        data: dict[str, float] = {}
        for key, v in values.items():
            lo, hi = self._limits.get(key, (-math.inf, math.inf))
            data[key] = min(max(v, lo), hi)
        data["AliveCounter"], data["CRC"] = counter & 0x0F, 0
        raw = bytearray(self.message.encode(data, strict=False, padding=False))
        raw[0] = self.crc(raw)
        return bytes(raw)

    def _cantools_unpack(self, payload: bytes | bytearray) -> dict[str, float]:
        values = cast(dict[str, float], self.message.decode(bytes(payload), decode_choices=False))
        return {k: float(v) for k, v in values.items() if k not in E2E_SIGNALS}
