"""The oil's temperature and what it changes: the viscosity curve against its data sheet,
the laminar passage's limits, the sump's energy balance at converter stall (all the engine's
power goes into the oil), the two formulations against each other, and cold fills against
the EGS52 high-fill table (docs/hydraulics.md §1.13)."""

from __future__ import annotations

import itertools
import math

import pytest
from support import REFERENCE

from gbtest.bench import oil as experiments
from gbtest.hydraulics.circuit import load_circuit
from gbtest.hydraulics.oil import orifice_flow, passage_flow
from gbtest.plant.base import Plant
from gbtest.trace import Trace

CIRCUIT = REFERENCE / "hydraulics" / "zf5hp24.toml"


def test_the_viscosity_line_runs_through_the_data_sheet() -> None:
    oil = load_circuit(CIRCUIT).oil
    assert oil.nu(40.0) == pytest.approx(34.5e-6, rel=1e-9)
    assert oil.nu(100.0) == pytest.approx(7.4e-6, rel=1e-9)
    assert oil.viscosity_ratio(oil.reference_c) == pytest.approx(1.0, abs=1e-12)
    temps = [-40.0, -20.0, 0.0, 20.0, 40.0, 60.0, 80.0, 100.0, 120.0]
    nus = [oil.nu(t) for t in temps]
    assert all(a > b for a, b in itertools.pairwise(nus))
    # the "about fivefold from 40 to 100 °C" is the data sheet's 4.7
    assert oil.nu(40.0) / oil.nu(100.0) == pytest.approx(4.66, abs=0.01)


@pytest.mark.parametrize("dp", [-3e5, -50.0, 0.0, 20.0, 1e4, 2e5])
def test_a_passage_without_resistance_is_the_orifice(dp: float) -> None:
    k, pl2 = 1e-4, 1e6
    q, dq = passage_flow(k, pl2, 0.0, dp)
    q0, dq0 = orifice_flow(k, pl2, dp)
    assert q == pytest.approx(q0, rel=1e-12, abs=1e-18)
    assert dq == pytest.approx(dq0, rel=1e-12)


@pytest.mark.parametrize("r_lam", [1e7, 1e9, 3e10])
def test_a_passage_solves_its_series_law_and_has_its_slope(r_lam: float) -> None:
    k, dp = 1e-4, 2e5
    q, dq = passage_flow(k, 0.0, r_lam, dp)
    assert r_lam * q + q * q / (k * k) == pytest.approx(dp, rel=1e-10)
    h = 1.0
    fd = (passage_flow(k, 0.0, r_lam, dp + h)[0] - passage_flow(k, 0.0, r_lam, dp - h)[0]) / 2
    assert dq == pytest.approx(fd, rel=1e-6)
    # a long cold passage: laminar, q -> dp / R
    q_lam = passage_flow(k, 0.0, 1e14, dp)[0]
    assert q_lam == pytest.approx(dp / 1e14, rel=1e-3)


def _stall(model: str, temp_c: float = 80.0, t_end: float = 3.0) -> tuple[Trace, Plant]:
    return experiments.first_gear_stall(model, str(CIRCUIT), temp_c, t_end)


@pytest.mark.parametrize("model", ["acausal", "causal"])
def test_at_stall_the_oil_takes_the_engines_power(model: str) -> None:
    """Car held by the brakes, full pedal in 1st: the engine's power goes into the converter
    and the pump, all of it into the oil. Over the last second, once the stall speed and
    the driveline's wind-up have settled, the heat the sump took equals the engine's work
    (less the little kinetic energy the shafts still gain)."""
    tr, plant = _stall(model)
    work, heat = experiments.stall_balance(tr, plant, 2.0, 3.0)
    assert work > 5e4  # a real stall: tens of kW
    assert heat == pytest.approx(work, rel=1e-4)
    # 2-3 K/s at stall [E]: why stall tests are kept to a few seconds
    rise = tr["T/oil"][-1] - tr["T/oil"][1000]
    assert 3.0 < rise < 8.0


def test_both_formulations_warm_the_oil_alike() -> None:
    rises = {m: _stall(m, -20.0, 2.0)[0]["T/oil"] for m in ("acausal", "causal")}
    a, c = rises["acausal"], rises["causal"]
    assert a[0] == -20.0 and abs(c[0] + 20.0) < 0.01  # (the causal trace starts a step in)
    assert c[-1] - c[0] == pytest.approx(a[-1] - a[0], rel=0.03)


@pytest.mark.parametrize("cylinder,egs52", [("A", "K1"), ("E", "B2")])
def test_cold_fills_take_at_least_three_times_as_long(cylinder: str, egs52: str) -> None:
    circuit = load_circuit(CIRCUIT)
    for model in ("causal", "acausal"):
        cold = experiments.fill_time(model, str(CIRCUIT), circuit, cylinder, -20.0, 1.8)
        warm = experiments.fill_time(model, str(CIRCUIT), circuit, cylinder, 80.0, 1.0)
        assert not math.isnan(cold) and not math.isnan(warm), (model, cold, warm)
        assert cold >= 3.0 * warm, (model, cold, warm)
        # within the EGS52 elements' spread (K1 0.6 s ... K2 1.62 s cold; 0.12-0.18 s warm)
        table = experiments.EGS52_HIGH_FILL_MS[egs52]
        assert 0.5 * table[-20.0] / 1e3 < cold < 1.7
        assert 0.1 < warm < 2.0 * table[60.0] / 1e3
