"""The causal plant's fixed step: chunked runs bit-identical to one run, steps that must divide the
run, MV switching instants."""

from __future__ import annotations

import numpy as np
import pytest
from support import ROOT

from gbtest.errors import InputError, SimulationError
from gbtest.hydraulics.actuation import MvTrajectory
from gbtest.hydraulics.circuit import Mv
from gbtest.plant.causal import CausalPlant
from gbtest.scenario.load import load_scenario
from gbtest.signals import Ramp

PAPER_FILE = ROOT / "scenarios" / "paper_n12.toml"


PAPER = load_scenario(PAPER_FILE)


def test_chunked_causal_run_is_bit_identical_to_one_run() -> None:
    whole = CausalPlant(PAPER.network, PAPER.inputs).run(PAPER.duration)
    plant = CausalPlant(PAPER.network, PAPER.inputs)
    parts = [plant.run(t) for t in (1.0, 2.5, 3.001, PAPER.duration)]
    for key in ("t", "p/A", "p/E", "w/IN", "mode/E", "x/E"):
        joined = np.concatenate([p[key] for p in parts])
        assert np.array_equal(joined, whole[key]), key


def test_causal_step_must_divide_the_run() -> None:
    plant = CausalPlant(PAPER.network, PAPER.inputs, step=3e-4, source="x.toml")
    with pytest.raises(InputError, match=r"x\.toml: plant\.step: the step 0\.0003 s must divide"):
        plant.run(0.5)


def test_an_advance_off_the_step_grid_is_refused() -> None:
    plant = CausalPlant(PAPER.network, PAPER.inputs, closed_loop=True, source="x.toml")
    plant.advance(0.01, {})
    with pytest.raises(InputError, match=r"x\.toml: plant\.step: the step 0\.001 s must divide"):
        plant.advance(0.0105, {})
    assert plant.time == pytest.approx(0.01)  # nothing stepped


@pytest.mark.parametrize("closed_loop", [False, True])
def test_a_plant_whose_state_is_no_longer_finite_stops_with_the_time(closed_loop: bool) -> None:
    plant = CausalPlant(PAPER.network, PAPER.inputs, closed_loop=closed_loop, source="x.toml")
    plant.xcyl[0] = np.inf  # as a piston far outside the parameters' range would be
    with pytest.raises(
        SimulationError, match=r"x\.toml: the causal plant diverged by t = 0\.010 s"
    ):
        if closed_loop:
            plant.advance(0.01, {})
        else:
            plant.run(0.01)


def test_mv_switches_where_a_sloped_command_crosses_one_half() -> None:
    traj = MvTrajectory(Mv("MV1", 0.005, 0.010, 0.004), Ramp(height=1.0, duration=1.0))
    # crosses 0.5 at 0.5 s; then 5 ms dead time and 4 ms travel
    assert traj.position(0.504) == 0.0
    assert traj.position(0.507) == pytest.approx(0.5)
    assert traj.position(0.51) == 1.0
