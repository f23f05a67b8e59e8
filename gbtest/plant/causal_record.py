"""What a causal trace derives from the kernel's record, compiled: gear/actual per row.

``base.gear_numbers`` compares every recorded mode and picks columns per gear with numpy,
a tenth of the causal run; here one pass over the recorded modes gives the same codes (the
rule is ``base.gear_order``'s; tests/unit/plant/test_causal_record.py holds the two equal).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from gbtest.mechanics.friction import STUCK
from gbtest.mechanics.gearbox import Gearbox
from gbtest.mechanics.network import Network
from gbtest.plant.base import NO_GEAR, gear_order


@njit(cache=True, error_model="numpy")
def _gears(modes: np.ndarray, start: np.ndarray, cols: np.ndarray, codes: np.ndarray,
           none: float, out: np.ndarray) -> None:  # fmt: skip
    """out[r]: the code of the first gear g whose elements cols[start[g]:start[g+1]] are all
    stuck in row r, else none."""
    for r in range(modes.shape[0]):
        out[r] = none
        for g in range(codes.shape[0]):
            held = True
            for i in range(start[g], start[g + 1]):
                if modes[r, cols[i]] != STUCK:
                    held = False
                    break
            if held:
                out[r] = codes[g]
                break


def gear_column(modes: np.ndarray, net: Network, gb: Gearbox) -> np.ndarray:
    """gear_numbers(modes, net, gb), from the recorded modes (floats, any strides)."""
    order = gear_order(net, gb)
    start = np.cumsum([0] + [len(c) for c, _ in order]).astype(np.int64)
    cols = np.array([k for c, _ in order for k in c], dtype=np.int64)
    codes = np.array([code for _, code in order], dtype=float)
    out = np.empty(modes.shape[0])
    _gears(modes, start, cols, codes, NO_GEAR, out)
    return out
