"""Frames made and read once per what they are made from.

A frame's payload is a pure function of its values and alive counter, and what a reader
makes of a payload (whole and E2E-intact or not, its signals) a pure function of its bytes.
Between shifts a controller's commands stand still: most cycles find their payload packed,
or read, already, and a lookup costs a fifth of a packing. A ``Kept`` holds at most ``KEPT``
(then begins afresh), so a run whose values never repeat holds no more than that.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable
from typing import Generic, TypeVar

K = TypeVar("K", bound=Hashable)
V = TypeVar("V")

KEPT = 1024  # per frame: 16 counters of a few dozen commands between shifts
_ABSENT = object()


class Kept(Generic[K, V]):
    """``make(key)``, made once per key."""

    __slots__ = ("_kept", "make")

    def __init__(self, make: Callable[[K], V]) -> None:
        self.make = make
        self._kept: dict[K, V] = {}

    def __call__(self, key: K) -> V:
        got = self._kept.get(key, _ABSENT)
        if got is _ABSENT:
            if len(self._kept) >= KEPT:
                self._kept.clear()
            got = self._kept[key] = self.make(key)
        return got  # type: ignore[return-value]

    def __len__(self) -> int:
        return len(self._kept)
