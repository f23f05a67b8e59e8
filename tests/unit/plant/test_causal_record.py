"""gear/actual from the causal record, compiled (causal_record.gear_column), against
base.gear_numbers on modes where every gear, ties between gears and none occur."""

from __future__ import annotations

import numpy as np
from support import REFERENCE

from gbtest.mechanics.friction import BACKWARD, FORWARD, FREE, STUCK
from gbtest.mechanics.gearbox import gearbox_of
from gbtest.mechanics.loader import load_network
from gbtest.plant.base import gear_numbers
from gbtest.plant.causal_record import gear_column


def test_the_compiled_gear_column_is_gear_numbers() -> None:
    net = load_network(REFERENCE / "powertrain" / "e39_540i.toml")
    gb = gearbox_of(net)
    rng = np.random.default_rng(3)
    nf = len(net.friction)
    # mostly stuck, so that rows hold one gear, two at once (a tie-up) or every element
    modes = rng.choice([STUCK, FORWARD, BACKWARD, FREE], p=[0.6, 0.2, 0.1, 0.1], size=(4000, nf))
    record = np.zeros((4000, 2 * nf))  # as the kernel records them: floats, every other column
    record[:, ::2] = modes
    got = gear_column(record[:, ::2], net, gb)
    want = gear_numbers(modes, net, gb)
    assert np.array_equal(got, want, equal_nan=True)
    assert len(set(want[np.isfinite(want)].tolist())) >= 5 and np.isnan(want).any()
