"""The CAN codec per frame: `python benchmarks/can_codec.py` (ENG_1, 8 bytes, 5 signals).

cantools' encode/decode beside three ways of doing the same from a shift/mask table: a
Python loop over the table on ``int.from_bytes``, numpy over arrays of the table, and the
straight-line functions ``gbtest.can.layout`` compiles from it (what the loop uses). The E2E
CRC is left out of all of them but the last line (the compiled pack, as the loop calls it).
"""

from __future__ import annotations

import timeit
from pathlib import Path

import numpy as np

from gbtest.can.dbc import Codec

ROOT = Path(__file__).resolve().parent.parent


def main() -> None:
    codec = Codec(ROOT / "reference" / "gearbox.dbc")
    fr = codec.frame("ENG_1")
    lay, msg = fr.layout, fr.message
    values = {"TorqueInterventionAck": 1.0, "EngineSpeed": 2512.25, "EngineTorqueActual": -37.5,
              "DriverDemandTorque": 120.0, "PedalPosition": 31.2}  # fmt: skip
    seq = tuple(values[n] for n in lay.names)
    with_e2e = {**values, "CRC": 0, "AliveCounter": 3}
    payload = lay.pack(seq, 3)
    fields = [lay.fields[n] for n in lay.names]
    table = [(b.shift, b.mask, 1 << (b.length - 1) if b.signed else 0, b.scale, b.offset)
             for b in fields]  # fmt: skip
    enc_table = [(b.lo, b.hi, b.offset, b.scale, b.shift, b.mask) for b in fields]

    def loop_decode(p: bytes) -> list[float]:
        v = int.from_bytes(p, "little")
        return [float(((((v >> s) & m) ^ g) - g) * k + o) for s, m, g, k, o in table]

    def loop_encode(vals: tuple[float, ...], counter: int) -> bytes:
        acc = (counter & 15) << 8
        for x, (lo, hi, o, k, s, m) in zip(vals, enc_table, strict=True):
            x = min(max(x, lo), hi)
            acc |= (round((x - o) / k) & m) << s
        return acc.to_bytes(8, "little")

    shifts = np.array([t[0] for t in table], np.uint64)
    masks = np.array([t[1] for t in table], np.uint64)
    signs = np.array([t[2] for t in table], np.int64)
    scales = np.array([t[3] for t in table], float)
    offsets = np.array([t[4] for t in table], float)
    los = np.array([b.lo for b in fields])
    his = np.array([b.hi for b in fields])
    ishifts, imasks = shifts.astype(np.int64), masks.astype(np.int64)

    def np_decode(p: bytes) -> np.ndarray:
        v = np.frombuffer(p, "<u8")[0]
        raw = ((v >> shifts) & masks).astype(np.int64)
        return ((raw ^ signs) - signs) * scales + offsets

    def np_encode(vals: tuple[float, ...], counter: int) -> bytes:
        raw = np.rint((np.clip(vals, los, his) - offsets) / scales).astype(np.int64)
        acc = int(np.bitwise_or.reduce((raw & imasks) << ishifts)) | ((counter & 15) << 8)
        return acc.to_bytes(8, "little")

    cases = {
        "decode  cantools": lambda: msg.decode(payload, decode_choices=False),
        "decode  numpy over the table": lambda: np_decode(payload),
        "decode  loop over the table": lambda: loop_decode(payload),
        "decode  compiled (unpack)": lambda: lay.unpack(payload),
        "decode  compiled, dict (Codec.decode)": lambda: codec.decode(0x100, payload),
        "encode  cantools": lambda: msg.encode(with_e2e, strict=False, padding=False),
        "encode  numpy over the table": lambda: np_encode(seq, 3),
        "encode  loop over the table": lambda: loop_encode(seq, 3),
        "encode  compiled (pack, with E2E CRC)": lambda: lay.pack(seq, 3),
        "encode  compiled, dict (Codec.encode)": lambda: codec.encode("ENG_1", values, 3),
    }
    for name, fn in cases.items():
        n = 20000
        t = min(timeit.repeat(fn, number=n, repeat=5)) / n
        print(f"{name:40s} {1e6 * t:6.2f} µs")


if __name__ == "__main__":
    main()
