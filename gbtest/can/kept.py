"""Frames made and read once per what they are made from.

A frame's payload is a pure function of its values and alive counter, and what a reader
makes of a payload (whole and E2E-intact or not, its signals) a pure function of its bytes.
Between shifts a controller's commands stand still: most cycles find their payload packed,
or read, already. A ``Kept`` is a dict that makes what it lacks (``kept[key]``): a dict's own
lookup costs a tenth of a packing, where a call of a Python method around it cost a third.
It holds at most ``KEPT`` (then begins afresh), so a run whose values never repeat holds no
more than that.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable
from typing import TypeVar

K = TypeVar("K", bound=Hashable)
V = TypeVar("V")

KEPT = 1024  # per frame: 16 counters of a few dozen commands between shifts


class Kept(dict[K, V]):
    """``make(key)``, made once per key: ``kept[key]``."""

    __slots__ = ("make",)

    def __init__(self, make: Callable[[K], V]) -> None:
        super().__init__()
        self.make = make

    def __missing__(self, key: K) -> V:
        if len(self) >= KEPT:
            self.clear()
        got = self[key] = self.make(key)
        return got
