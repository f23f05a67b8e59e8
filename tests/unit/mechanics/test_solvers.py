"""BDF with its LU calls made straight to LAPACK is scipy's BDF bit for bit: the same steps,
the same counts, the same numbers, on a drivetrain and on a plant; and it fails as scipy's
does on a non-finite matrix."""

from __future__ import annotations

import numpy as np
import pytest
import scipy
from support import ROOT

from gbtest.mechanics import solvers
from gbtest.mechanics.loader import load_network
from gbtest.mechanics.simulate import Result, simulate
from gbtest.plant.models import make_plant
from gbtest.scenario.load import load_scenario
from gbtest.trace import Trace

MSL = ROOT / "reference" / "networks" / "msl" / "coupled_clutches.toml"
PAPER = load_scenario(ROOT / "scenarios" / "paper_n12.toml")


def drivetrain() -> Result:
    return simulate(load_network(MSL), 1.5, method="BDF", rtol=1e-7, atol=1e-7)


def plant() -> tuple[Trace, dict[str, float]]:
    p = make_plant("acausal", PAPER.network, PAPER.inputs)
    tr = p.run(1.6)
    return tr, dict(p.stats)


@pytest.mark.parametrize("run", [drivetrain, plant], ids=["drivetrain", "plant"])
def test_lapack_bdf_is_scipys_bdf_bit_for_bit(run: object, monkeypatch: pytest.MonkeyPatch) -> None:
    assert callable(run)
    ours = run()
    monkeypatch.setattr(solvers, "SOLVERS", {})  # scipy's own BDF
    theirs = run()
    if isinstance(ours, Result):
        assert isinstance(theirs, Result)
        assert ours.stats == theirs.stats and ours.stats["steps"] > 100
        for key in ("t", "w", "phi", "a", "tau", "constraint_torques"):
            assert np.array_equal(getattr(ours, key), getattr(theirs, key)), key
    else:
        (tr_a, st_a), (tr_b, st_b) = ours, theirs  # type: ignore[misc]
        for key in ("steps", "nfev", "njev", "segments"):
            assert st_a[key] == st_b[key], key
        for key in tr_a:
            assert np.array_equal(tr_a[key], tr_b[key], equal_nan=True), key


def test_a_non_finite_matrix_fails_as_in_scipy() -> None:
    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        return -y

    def bad_jac(t: float, y: np.ndarray) -> np.ndarray:
        return np.full((2, 2), np.nan)

    for method in ("BDF", solvers.lapack_bdf()):
        with pytest.raises(ValueError, match="infs or NaNs"):
            scipy.integrate.solve_ivp(rhs, (0.0, 1.0), np.ones(2), method=method, jac=bad_jac)
