"""Frames made and read once per what they are made from (gbtest.can.kept): the very value a
fresh making gives, whatever came before, None kept as a value, never more than KEPT."""

from __future__ import annotations

from gbtest.can import kept


def test_a_kept_value_is_the_making_of_its_key() -> None:
    calls: list[tuple[int, ...]] = []

    def make(key: tuple[int, ...]) -> bytes | None:
        calls.append(key)
        return None if key[0] < 0 else bytes(key)

    k = kept.Kept(make)
    assert k[(1, 2, 3)] == bytes([1, 2, 3]) and len(calls) == 1
    assert k[(1, 2, 3)] == bytes([1, 2, 3]) and len(calls) == 1  # kept
    assert k[(1, 2, 4)] == bytes([1, 2, 4]) and len(calls) == 2  # another key
    assert k[(-1, 0)] is None and k[(-1, 0)] is None and len(calls) == 3  # None is kept too
    for i in range(kept.KEPT + 5):
        k[(i % 256, i // 256)]
    assert 0 < len(k) <= kept.KEPT
    assert k[(1, 2, 3)] == bytes([1, 2, 3])
