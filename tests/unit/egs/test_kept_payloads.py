"""The EGS's payloads packed once per values and counter (frames._Kept): the very payload
a fresh packing makes, whatever came before, and never more than KEPT of them."""

from __future__ import annotations

from gbtest.egs import frames


def test_a_kept_payload_is_the_packing_of_its_values_and_counter() -> None:
    calls: list[tuple[tuple[float, ...], int]] = []

    def pack(values: tuple[float, ...], counter: int) -> bytes:
        calls.append((values, counter))
        return bytes([counter, *(int(v) for v in values)])

    kept = frames._Kept(pack)
    assert kept((1.0, 2.0), 3) == bytes([3, 1, 2]) and len(calls) == 1
    assert kept((1.0, 2.0), 3) == bytes([3, 1, 2]) and len(calls) == 1  # kept
    assert kept((1.0, 2.0), 4) == bytes([4, 1, 2]) and len(calls) == 2  # another counter
    assert kept((2.0, 1.0), 3) == bytes([3, 2, 1]) and len(calls) == 3  # other values
    for i in range(frames.KEPT + 5):
        kept((float(i % 256), 0.0), i % 16)
    assert len(kept._kept) <= frames.KEPT
    assert kept((1.0, 2.0), 3) == bytes([3, 1, 2])
