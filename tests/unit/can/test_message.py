"""The loop's message constructor makes what python-can's own makes, field for field."""

from __future__ import annotations

import can
import pytest

from gbtest.can import message
from gbtest.can.message import data_frame

FIELDS = [s for s in can.Message.__slots__ if s != "__weakref__"]


def _fields(msg: can.Message) -> dict[str, object]:
    return {name: getattr(msg, name) for name in FIELDS}


@pytest.mark.parametrize("data", [b"\x01\x02\x03", bytearray(b"\xff" * 8), b""])
@pytest.mark.parametrize("is_rx", [True, False])
def test_a_data_frame_is_pythons_cans_message(data: bytes | bytearray, is_rx: bool) -> None:
    # made field by field (with another python-can's fields, data_frame calls its constructor)
    assert message._DIRECT, "python-can's Message has other fields than data_frame sets"
    made = data_frame(0x1A5, data, 12.345, is_rx)
    ref = can.Message(arbitration_id=0x1A5, data=data, is_extended_id=False, timestamp=12.345,
                      is_rx=is_rx)  # fmt: skip
    assert _fields(made) == _fields(ref)
    assert type(made.data) is bytearray
    assert made.equals(ref)
    # a bytearray is taken as the constructor takes it, not copied; bytes are
    assert (made.data is data) == isinstance(data, bytearray)
