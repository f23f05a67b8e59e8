"""gear/actual by the set of stuck elements (gearbox.gear_codes, the table the causal kernel
records from; gearbox.gear_numbers reads it for recorded modes): against the rule written out
row by row over the gearbox's own gear table, on modes where every gear, ties between gears
and none occur, and in a causal run with its shifts."""

from __future__ import annotations

import math

import numpy as np
from support import REFERENCE, ROOT

from gbtest.mechanics.friction import BACKWARD, FORWARD, FREE, STUCK
from gbtest.mechanics.gearbox import gear_numbers, gearbox_of
from gbtest.mechanics.loader import load_network
from gbtest.plant.causal import CausalPlant
from gbtest.scenario.load import load_scenario

NET = REFERENCE / "powertrain" / "e39_540i.toml"


def _by_hand(row: np.ndarray, net, gb) -> float:  # type: ignore[no-untyped-def]
    """The first driving gear (more elements first), then neutral, whose elements all hold."""
    gears = sorted(gb.gears.values(), key=lambda g: (g.neutral, -len(g.elements)))
    for g in gears:
        if all(row[net.element_index(e)] == STUCK for e in g.elements):
            return -1.0 if g.name == "R" else 0.0 if g.neutral else float(g.name)
    return math.nan


def test_each_set_of_stuck_elements_gives_the_gear_the_table_names() -> None:
    net = load_network(NET)
    gb = gearbox_of(net)
    rng = np.random.default_rng(3)
    nf = len(net.friction)
    # mostly stuck, so that rows hold one gear, two at once (a tie-up) or every element
    modes = rng.choice([STUCK, FORWARD, BACKWARD, FREE], p=[0.6, 0.2, 0.1, 0.1], size=(4000, nf))
    for g in gb.gears.values():  # and each gear alone
        row = np.full(nf, FREE)
        row[[net.element_index(e) for e in g.elements]] = STUCK
        modes = np.vstack([modes, row])
    want = np.array([_by_hand(row, net, gb) for row in modes])
    got = gear_numbers(modes.astype(float), net, gb)  # as recorded: floats
    assert np.array_equal(got, want, equal_nan=True)
    assert len(set(want[np.isfinite(want)].tolist())) >= 5 and np.isnan(want).any()


def test_the_kernel_records_the_gear_of_its_modes() -> None:
    sc = load_scenario(ROOT / "scenarios" / "paper_n12.toml")
    plant = CausalPlant(sc.network, sc.inputs)
    tr, net = plant.run(sc.duration), plant.net
    modes = np.column_stack([tr[f"mode/{e.name}"] for e in net.friction])
    want = np.array([_by_hand(row, net, gearbox_of(net)) for row in modes])
    assert np.array_equal(tr["gear/actual"], want, equal_nan=True)
    assert {1.0, 2.0} <= set(want[np.isfinite(want)].tolist())  # it shifts on the way
