"""A classic CAN data frame as a python-can message, made at the lock-step loop's rate.

``can.Message(...)`` parses a dozen keyword arguments on every call: about 1.2 µs, eight
frames every 10 ms controller cycle, a few per cent of the whole loop. ``data_frame`` sets
the same fields directly (about 0.7 µs). It does so only while python-can's ``Message`` has
exactly the fields it sets; a version with another field gets its own constructor.
"""

from __future__ import annotations

import can

# what the constructor sets, for a classic frame with 11-bit identifier and its data
_FIELDS = frozenset({"timestamp", "arbitration_id", "is_extended_id", "is_remote_frame",
                     "is_error_frame", "channel", "is_fd", "is_rx", "bitrate_switch",
                     "error_state_indicator", "data", "dlc"})  # fmt: skip
_DIRECT = set(getattr(can.Message, "__slots__", ())) - {"__weakref__"} == _FIELDS
_new = object.__new__


def data_frame(
    frame_id: int, data: bytes | bytearray, timestamp: float, is_rx: bool
) -> can.Message:
    """``can.Message(arbitration_id=frame_id, data=data, is_extended_id=False,
    timestamp=timestamp, is_rx=is_rx)``, field for field."""
    if not _DIRECT:
        return can.Message(arbitration_id=frame_id, data=data, is_extended_id=False,
                           timestamp=timestamp, is_rx=is_rx)  # fmt: skip
    msg: can.Message = _new(can.Message)
    msg.timestamp = timestamp
    msg.arbitration_id = frame_id
    msg.is_extended_id = False
    msg.is_remote_frame = False
    msg.is_error_frame = False
    msg.channel = None
    msg.is_fd = False
    msg.is_rx = is_rx
    msg.bitrate_switch = False
    msg.error_state_indicator = False
    msg.data = data if isinstance(data, bytearray) else bytearray(data)
    msg.dlc = len(msg.data)
    return msg
