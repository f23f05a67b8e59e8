"""The causal step's profiled build (causal_profile): the kernel's own code with a clock, so
it steps the plant exactly as the production kernel does, and its clock accounts for every
part of every step."""

from __future__ import annotations

import numpy as np
from support import ROOT

from gbtest.plant import causal_layout as L
from gbtest.plant.causal import CausalPlant
from gbtest.plant.causal_profile import clocked_rows, profile_run
from gbtest.scenario.load import load_scenario

PAPER = load_scenario(ROOT / "scenarios" / "paper_n12.toml")
T = 1.5  # the garage shift: fills, engagement, lock-up


def test_the_clocked_build_steps_the_plant_as_the_kernel_does() -> None:
    out, clock = clocked_rows(CausalPlant(PAPER.network, PAPER.inputs), T)
    tr = CausalPlant(PAPER.network, PAPER.inputs).run(T)
    nsteps = round(T / 1e-3)
    assert out.shape[0] == nsteps == len(tr["t"])
    for name in ("p/line", "p/A", "x/A", "w/turbine", "T/oil"):
        col = CausalPlant(PAPER.network, PAPER.inputs).out_col[name]
        assert np.array_equal(out[:, col], tr[name]), name
    ticks = clock[2, : L.PART_LAST]
    # every part but the mode iteration's ticks once a step; that one at least once
    once = [L.PART_OIL, L.PART_VALVES, L.PART_ROUTING, L.PART_CYLINDERS, L.PART_NORMAL,
            L.PART_LOADS, L.PART_ENGAGE, L.PART_STEP, L.PART_RECORD]  # fmt: skip
    assert (ticks[once] == nsteps).all()
    iterated = [L.PART_SLIP, L.PART_MESH, L.PART_SOLVE, L.PART_STICK]
    assert (ticks[iterated] >= nsteps).all() and (ticks[iterated] > nsteps).any()
    assert (clock[0, : L.PART_LAST] > 0).all() and (clock[1] <= clock[2]).all()
    # a disturbed interval (the process switched out) is rare: most ticks are counted
    assert clock[1, : L.PART_LAST].sum() >= 0.9 * ticks.sum()


def test_the_profile_gives_each_part_its_share() -> None:
    us = profile_run(CausalPlant(PAPER.network, PAPER.inputs), T)
    assert set(us) == {*L.PART_NAMES, "clocked_total", "tick", "disturbed_share"}
    parts = sum(us[name] for name in L.PART_NAMES)
    assert 0.0 < parts <= us["clocked_total"] and us["tick"] > 0.0
    assert us["cylinders"] > 0.0 and us["mode_solve"] > 0.0
