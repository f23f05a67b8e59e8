"""The analytic Jacobians of the acausal reference against finite differences."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from support import ROOT

from gbtest.mechanics.loader import load_network
from gbtest.mechanics.simulate import Simulator
from gbtest.plant.acausal import AcausalPlant
from gbtest.scenario.load import load_scenario

PAPER_FILE = ROOT / "scenarios" / "paper_n12.toml"


PAPER = load_scenario(PAPER_FILE)


def _fd_jacobian(sim: Simulator, t: float, y: np.ndarray) -> np.ndarray:
    Jn = np.zeros((len(y), len(y)))
    for j in range(len(y)):
        h = max(abs(y[j]) * 1e-7, 1e-9)
        yp, ym = y.copy(), y.copy()
        yp[j] += h
        ym[j] -= h
        Jn[:, j] = (sim._rhs(t, yp) - sim._rhs(t, ym)) / (2 * h)
    return Jn


def _assert_jacobian_matches(sim: Simulator) -> None:
    t, y = sim.t, sim.y.copy()
    J, Jn = sim._jac(t, y), _fd_jacobian(sim, t, y)
    scale = np.abs(Jn).max(axis=1, keepdims=True) + 1e-12
    # The work rows of a drivetrain run are left 0 on purpose (nothing reads them), and so
    # is the oil temperature's row but for its cooler term: the heat depends on every state,
    # but the temperature moves by millikelvin per step, so Newton converges without it.
    rows = np.arange(2 * sim.n) if sim.coupling is None else np.arange(len(y))
    it = getattr(sim.coupling, "it", None)
    if it is not None:
        rows = rows[rows != sim.ih + it]
        th = sim.coupling.thermal  # type: ignore[union-attr]
        diag = J[sim.ih + it, sim.ih + it]
        assert diag == -th.cooler_conductance / th.heat_capacity
    err = np.abs(J - Jn)[rows] / scale[rows]
    # relative to each row's largest entry; a wrong term is O(1), central differences 1e-4
    assert err.max() < 2e-3, np.unravel_index(np.argmax(err), err.shape)


@pytest.mark.parametrize("t_end", [0.6, 1.3, 3.1, 3.3])
def test_acausal_jacobian_against_finite_differences(t_end: float) -> None:
    plant = AcausalPlant(PAPER.network, PAPER.inputs)
    plant.sim.run(t_end, dt_out=0.01)
    _assert_jacobian_matches(plant.sim)


def test_mechanics_jacobian_with_slip_dependent_mu(tmp_path: Path) -> None:
    (tmp_path / "n.toml").write_text(
        '[[shaft]]\nname = "J1"\nJ = 1.0\nw0 = 10.0\n[[shaft]]\nname = "J2"\nJ = 2.0\n'
        '[[spring_damper]]\nname = "sd"\na = "housing"\nb = "J2"\nc = 50.0\nd = 2.0\n'
        '[[clutch]]\nname = "c"\na = "J1"\nb = "J2"\nfn_max = 10.0\n'
        "mu = [[0.0, 0.3], [5.0, 0.5], [20.0, 0.4]]\nf_normalized = 1.0\n"
    )
    sim = Simulator(load_network(tmp_path / "n.toml"))
    sim.run(0.3)
    assert sim.modes[0] != 0  # still sliding: the slip slope is in play
    _assert_jacobian_matches(sim)
