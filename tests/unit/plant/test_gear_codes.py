"""gear/actual as the causal kernel records it (causal_pack.gear_codes, a code per set of
stuck elements) against gearbox.gear_numbers on the modes: where every gear, ties between
gears and none occur, and in a run with its shifts."""

from __future__ import annotations

import numpy as np
from support import REFERENCE, ROOT

from gbtest.mechanics.friction import BACKWARD, FORWARD, FREE, STUCK
from gbtest.mechanics.gearbox import gear_numbers, gearbox_of
from gbtest.mechanics.loader import load_network
from gbtest.plant.causal import CausalPlant
from gbtest.plant.causal_pack import gear_codes
from gbtest.scenario.load import load_scenario


def test_the_code_of_each_set_of_stuck_elements_is_gear_numbers() -> None:
    net = load_network(REFERENCE / "powertrain" / "e39_540i.toml")
    rng = np.random.default_rng(3)
    nf = len(net.friction)
    # mostly stuck, so that rows hold one gear, two at once (a tie-up) or every element
    modes = rng.choice([STUCK, FORWARD, BACKWARD, FREE], p=[0.6, 0.2, 0.1, 0.1], size=(4000, nf))
    masks = ((modes == STUCK) * (1 << np.arange(nf))).sum(axis=1)
    got = gear_codes(net)[masks]
    want = gear_numbers(modes, net, gearbox_of(net))
    assert np.array_equal(got, want, equal_nan=True)
    assert len(set(want[np.isfinite(want)].tolist())) >= 5 and np.isnan(want).any()


def test_the_kernel_records_the_gear_of_its_modes() -> None:
    sc = load_scenario(ROOT / "scenarios" / "paper_n12.toml")
    plant = CausalPlant(sc.network, sc.inputs)
    tr, net = plant.run(sc.duration), plant.net
    modes = np.column_stack([tr[f"mode/{e.name}"] for e in net.friction])
    want = gear_numbers(modes, net, gearbox_of(net))
    assert np.array_equal(tr["gear/actual"], want, equal_nan=True)
    assert {1.0, 2.0} <= set(want[np.isfinite(want)].tolist())  # it shifts on the way
