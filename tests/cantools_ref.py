"""What cantools alone makes of a frame of the project's DBC, the reference the compiled
codec and the nodes that use it are held to (imported by test modules; pytest puts tests/
on the path)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import cantools
from cantools.autosar.end_to_end import compute_profile2_crc
from cantools.database.can.formats.arxml import AutosarEnd2EndProperties, AutosarMessageSpecifics


def cantools_payload(
    msg: cantools.database.can.Message,
    data_ids: Sequence[int],
    limits: Mapping[str, tuple[float, float]],
    values: Mapping[str, float],
    counter: int,
) -> bytes:
    """cantools' encode (values clamped to the DBC range, as the loop clamps them) and its
    profile-2 CRC of the message's DataIDList."""
    e2e = AutosarEnd2EndProperties()
    e2e.category, e2e.data_ids, e2e.payload_length = "Profile2", list(data_ids), msg.length
    msg.autosar = AutosarMessageSpecifics()
    msg.autosar._e2e = e2e  # cantools reads it from ARXML only; set as its parser does
    data: dict[str, float] = {}
    for key, v in values.items():
        lo, hi = limits.get(key, (-math.inf, math.inf))
        data[key] = min(max(v, lo), hi)
    raw = bytearray(msg.encode({**data, "AliveCounter": counter, "CRC": 0}, strict=False,
                               padding=False))  # fmt: skip
    crc = compute_profile2_crc(bytes(raw), msg)
    assert crc is not None
    raw[0] = crc
    return bytes(raw)
